"""Validation helpers shared by the kinds' ``validate`` functions, and the description of
each kind's settings that the start form shows (:class:`Setting`)."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import textwrap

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


def bool_field(settings: dict, name: str, default: bool) -> bool:
    value = settings.get(name, default)
    if not isinstance(value, bool):
        raise SettingsError(f"settings.{name} must be true or false, got {value!r}")
    return value


def recording_ids(settings: dict) -> list[int]:
    """``settings.recordings``: a non-empty list of ids of stored recordings, sorted."""
    from recordings.models import Recording

    ids = settings.get("recordings")
    if (
        not isinstance(ids, list)
        or not ids
        or not all(isinstance(i, int) and not isinstance(i, bool) for i in ids)
    ):
        raise SettingsError("settings.recordings must be a non-empty list of recording ids")
    found = set(Recording.objects.filter(pk__in=ids).values_list("pk", flat=True))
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
