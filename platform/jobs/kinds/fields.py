"""Validation helpers shared by the kinds' ``validate`` functions, and the description of
each kind's settings that the start form shows (:class:`Setting`)."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import json
import math
import re
import textwrap
import types
import typing

from errp.subcommands import plain_text
from jobs.kinds.base import Setting, SettingsError


def reject_unknown(settings: dict, allowed: set[str] | frozenset[str]) -> None:
    """Raise :class:`SettingsError` naming any field of ``settings`` not in ``allowed``."""
    unknown = set(settings) - set(allowed)
    if unknown:
        raise SettingsError(f"unknown settings field(s): {', '.join(sorted(unknown))}")


def int_field(settings: dict, name: str, default: int, low: int, high: int) -> int:
    """``settings[name]`` (or ``default``) as an integer in ``[low, high]``."""
    value = settings.get(name, default)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise SettingsError(f"settings.{name} must be an integer in [{low}, {high}], got {value!r}")
    return value


def float_field(settings: dict, name: str, default: float, low: float, high: float) -> float:
    """``settings[name]`` (or ``default``) as a number in ``[low, high]``."""
    value = settings.get(name, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not low <= value <= high:
        raise SettingsError(f"settings.{name} must be a number in [{low}, {high}], got {value!r}")
    return float(value)


def pair_field(
    settings: dict, name: str, default, low: float, high: float, *, nullable: bool = False
) -> list[float] | None:
    """``settings[name]`` (or ``default``) as ``[start, end]`` with ``low <= start < end <=
    high`` (a band, a window); ``None`` too when ``nullable``."""
    value = settings.get(name, default)
    if value is None and nullable:
        return None
    ok = (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        and all(math.isfinite(v) and low <= v <= high for v in value)
        and value[0] < value[1]
    )
    if not ok:
        shown = "or null " if nullable else ""
        raise SettingsError(
            f"settings.{name} must be [start, end] {shown}with {low:g} <= start < end <= "
            f"{high:g}, got {value!r:.60}",
        )
    return [float(value[0]), float(value[1])]


def number_list_field(
    settings: dict, name: str, default: list, low: float, high: float, *, longest: int
) -> list[float]:
    """``settings[name]`` (or ``default``) as a list of at most ``longest`` numbers in
    ``[low, high]`` (possibly empty), sorted, each once (a regularisation grid)."""
    value = settings.get(name, default)
    ok = (
        isinstance(value, list)
        and len(value) <= longest
        and all(
            isinstance(v, int | float) and not isinstance(v, bool) and low <= v <= high
            for v in value
        )
    )
    if not ok:
        raise SettingsError(
            f"settings.{name} must be a list of at most {longest} numbers in [{low:g}, {high:g}] "
            f"(empty: the fixed strength), got {value!r:.60}",
        )
    return sorted({float(v) for v in value})


def choice_field(settings: dict, name: str, default: str, choices: tuple[str, ...]) -> str:
    """``settings[name]`` (or ``default``), one of ``choices``."""
    value = settings.get(name, default)
    if not isinstance(value, str) or value not in choices:
        raise SettingsError(
            f"settings.{name} must be one of {', '.join(choices)}, got {value!r:.60}"
        )
    return value


def bool_field(settings: dict, name: str, default: bool) -> bool:
    value = settings.get(name, default)
    if not isinstance(value, bool):
        raise SettingsError(f"settings.{name} must be true or false, got {value!r}")
    return value


MAX_RECORDINGS = 500
"""Most recordings one decoding job analyses."""


def recording_ids(settings: dict) -> list[int]:
    """``settings.recordings``: a non-empty list of ids of stored recordings, sorted."""
    from recordings.selectors import recording_list

    ids = settings.get("recordings")
    if (
        not isinstance(ids, list)
        or not ids
        or not all(isinstance(i, int) and not isinstance(i, bool) for i in ids)
    ):
        raise SettingsError("settings.recordings must be a non-empty list of recording ids")
    if len(ids) > MAX_RECORDINGS:
        raise SettingsError(f"settings.recordings: at most {MAX_RECORDINGS} recordings per job")
    found = set(recording_list().filter(pk__in=ids).values_list("pk", flat=True))
    missing = sorted(set(ids) - found)
    if missing:
        raise SettingsError(f"settings.recordings: no recording {', '.join(map(str, missing))}")
    return sorted(set(ids))


def dataclass_settings(cls: type) -> tuple[Setting, ...]:
    """A typed settings dataclass's fields as :class:`Setting` s: each field's default and
    the docstring written under it (the one place they are described)."""
    source = textwrap.dedent(inspect.getsource(cls))
    body = ast.parse(source).body[0].body
    docs: dict[str, str] = {}
    for node, following in zip(body, body[1:], strict=False):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(following, ast.Expr)
            and isinstance(following.value, ast.Constant)
            and isinstance(following.value.value, str)
        ):
            docs[node.target.id] = plain_text(" ".join(following.value.value.split()))
    found = []
    for item in dataclasses.fields(cls):
        if item.default is not dataclasses.MISSING:
            default = item.default
        elif item.default_factory is not dataclasses.MISSING:
            default = item.default_factory()
        else:
            default = None
        if dataclasses.is_dataclass(default):
            default = dataclasses.asdict(default)
        if isinstance(default, tuple):
            default = list(default)
        found.append(Setting(item.name, docs.get(item.name, ""), default=default))
    return tuple(found)


# --------------------------------------------------------------------------- bounds
MAX_DEPTH = 6
"""Deepest nesting of lists and objects in any job's settings."""
MAX_ITEMS = 1000
"""Most items of one list or object in any job's settings."""
MAX_TEXT = 200
"""Longest text value in any job's settings (names, kinds, subject ids)."""
_SCHEME = re.compile(r"^[a-z][a-z0-9+.\-]*:", re.IGNORECASE)


def _path_reason(text: str) -> str | None:
    """Why ``text`` reads as a file or folder (None: it does not)."""
    if "\x00" in text:
        return "holds a NUL character"
    if "/" in text or "\\" in text:
        return "holds a path separator"
    if text.startswith("~"):
        return "starts with ~ (a home folder)"
    if text in (".", ".."):
        return "is a folder"
    if _SCHEME.match(text) and text.split(":", 1)[0].lower() in ("file", "http", "https", "ftp"):
        return "is a URL"
    return None


def check_shape(value, where: str = "settings", depth: int = 0) -> None:
    """Refuse settings no job needs, whatever the kind: nesting deeper than
    :data:`MAX_DEPTH`, lists or objects over :data:`MAX_ITEMS`, texts over
    :data:`MAX_TEXT`, numbers that are not finite, and any text that names a file, folder or
    URL (a job reads only what the platform stores; a setting never points at the server's
    files). Raises :class:`SettingsError` naming the field."""
    if depth > MAX_DEPTH:
        raise SettingsError(f"{where}: nested deeper than {MAX_DEPTH} levels", field=where)
    if isinstance(value, dict):
        if len(value) > MAX_ITEMS:
            raise SettingsError(f"{where}: more than {MAX_ITEMS} fields", field=where)
        for key, item in value.items():
            name = f"{where}.{key}" if str(key).isidentifier() else f"{where}[{key!r:.40}]"
            if not isinstance(key, str) or len(key) > MAX_TEXT or _path_reason(key):
                raise SettingsError(
                    f"{where}: a field name {key!r:.60} is not allowed", field=where
                )
            check_shape(item, name, depth + 1)
    elif isinstance(value, list | tuple):
        if len(value) > MAX_ITEMS:
            raise SettingsError(f"{where}: more than {MAX_ITEMS} items", field=where)
        for index, item in enumerate(value):
            check_shape(item, f"{where}[{index}]", depth + 1)
    elif isinstance(value, str):
        if len(value) > MAX_TEXT:
            raise SettingsError(f"{where}: longer than {MAX_TEXT} characters", field=where)
        reason = _path_reason(value)
        if reason:
            raise SettingsError(
                f"{where}: a job setting never names a file, folder or URL on the server "
                f"(this value {reason})",
                field=where,
            )
    elif isinstance(value, float) and not math.isfinite(value):
        raise SettingsError(f"{where}: must be a finite number", field=where)
    elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > 2**63:
        raise SettingsError(f"{where}: the number is out of any range", field=where)


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def check_typed(
    cls: type,
    data,
    where: str,
    *,
    bounds: dict[str, tuple[float, float]],
    lengths: dict[str, int],
    prefix: str = "",
) -> None:
    """Check ``data`` (a typed settings dataclass ``cls`` as JSON) against the types of its
    fields and the platform's ``bounds`` before the dataclass sees it: an integer field takes
    an integer (not "12", 12.0 or [12]) in ``bounds[name]``, a number field a finite number
    (in ``bounds[name]`` if given, else within 1e6), a list field at most ``lengths[name]``
    items, each checked the same way, a nested settings object the same rules. Names are
    dotted from ``cls`` (``bdqn.hidden``). Fields ``data`` leaves out take their defaults;
    unknown fields are the dataclass's to refuse. Every integer field must have its bound:
    one without is a programming error (a test holds the tables to the dataclasses)."""
    if not isinstance(data, dict):
        raise SettingsError(f"{where} must be an object of {cls.__name__} fields", field=where)
    hints = typing.get_type_hints(cls)
    for item in dataclasses.fields(cls):
        if item.name not in data:
            continue
        name = f"{prefix}{item.name}"
        _check_value(
            hints[item.name], data[item.name], f"{where}.{item.name}", name,
            bounds=bounds, lengths=lengths,
        )  # fmt: skip


def _check_value(kind, value, where: str, name: str, *, bounds, lengths) -> None:
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return
        kind = next(a for a in args if a is not type(None))
        origin, args = typing.get_origin(kind), typing.get_args(kind)
    if dataclasses.is_dataclass(kind):
        check_typed(kind, value, where, bounds=bounds, lengths=lengths, prefix=f"{name}.")
    elif origin is typing.Literal:
        if value not in args:
            choices = ", ".join(map(repr, args))
            raise SettingsError(f"{where} must be one of {choices}, got {value!r:.60}", field=where)
    elif kind is bool:
        if not isinstance(value, bool):
            raise SettingsError(f"{where} must be true or false, got {value!r:.60}", field=where)
    elif kind is int:
        low, high = bounds[name]
        if not _is_int(value) or not low <= value <= high:
            raise SettingsError(
                f"{where} must be an integer in [{low}, {high}], got {value!r:.60}", field=where
            )
    elif kind is float:
        low, high = bounds.get(name, (-1e6, 1e6))
        if not _is_number(value) or not low <= value <= high:
            raise SettingsError(
                f"{where} must be a number in [{low:g}, {high:g}], got {value!r:.60}", field=where
            )
    elif kind is str:
        if not isinstance(value, str):
            raise SettingsError(f"{where} must be a text, got {value!r:.60}", field=where)
    elif origin is tuple:
        longest = lengths.get(name, 100)
        if not isinstance(value, list | tuple) or not 1 <= len(value) <= longest:
            raise SettingsError(
                f"{where} must be a list of 1 to {longest} items, got {value!r:.60}", field=where
            )
        for index, element in enumerate(value):
            _check_value(
                args[0], element, f"{where}[{index}]", name, bounds=bounds, lengths=lengths
            )
    elif origin is dict:
        if not isinstance(value, dict):
            raise SettingsError(f"{where} must be an object, got {value!r:.60}", field=where)
        size = len(json.dumps(value))
        if size > lengths.get(name, 20_000):
            raise SettingsError(
                f"{where} is {size} characters of JSON, over {lengths.get(name, 20_000)}",
                field=where,
            )


def int_fields(cls: type, prefix: str = "") -> list[str]:
    """Dotted names of every integer field of a settings dataclass, nested ones included
    (what a bounds table must cover)."""
    names = []
    hints = typing.get_type_hints(cls)
    for item in dataclasses.fields(cls):
        kind = hints[item.name]
        if typing.get_origin(kind) in (typing.Union, types.UnionType):
            kind = next(a for a in typing.get_args(kind) if a is not type(None))
        if dataclasses.is_dataclass(kind):
            names += int_fields(kind, f"{prefix}{item.name}.")
        elif kind is int or (typing.get_origin(kind) is tuple and typing.get_args(kind)[0] is int):
            names.append(f"{prefix}{item.name}")
    return names
