"""Validation of study configurations and of everything a browser sends.

Nothing a participant's browser sends is trusted: :func:`parse_batch` checks types, ranges and
sizes of every field and raises :class:`PayloadError` naming the first bad field (the API turns
it into a 400 JSON answer). Ground truth (which move, whether it was correct) never comes from
the browser: the server looks it up in the session's plan.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import Any

MAX_RECORDS_PER_BATCH = 200
MAX_SEQ = 1_000_000
MAX_TIMESTAMP_MS = 1e10
"""``performance.now()`` values are ms since the page loaded; 1e10 ms is over 100 days."""
MAX_LATENCY_MS = 60_000.0
MAX_TEXT = {"user_agent": 400, "browser": 60, "os": 60}
KEY_PATTERN = re.compile(r"^[a-z0-9]$")
SURVEY_TYPES = ("likert", "yesno", "choice", "text")


class PayloadError(ValueError):
    """A field of a browser's payload is missing, of the wrong type or out of range."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


# ------------------------------------------------------------------ the body itself
MAX_JSON_DEPTH = 8
"""Nesting a batch may have (a record's survey answers are at depth 5)."""
MAX_JSON_NODES = 50_000
"""Values (objects, arrays, numbers, strings) a batch may hold: 200 records of 20-odd fields
need a tenth of it; a body of one huge array is refused before anything reads it."""
MAX_NUMBER_CHARS = 40
"""Digits a JSON number may have (a timestamp in ms has 16): a 100k-digit integer would cost
seconds to convert (and Python refuses past 4300 digits)."""


class _Refused:
    """A JSON number the parser read but the server refuses; reported with its path by
    :func:`_check_json_tree` (the parser's hooks do not know where they are)."""

    __slots__ = ("reason",)

    def __init__(self, reason: str) -> None:
        self.reason = reason


def _bounded_int(text: str) -> int | _Refused:
    if len(text) > MAX_NUMBER_CHARS:
        return _Refused(f"is a number longer than {MAX_NUMBER_CHARS} characters")
    return int(text)


def _bounded_float(text: str) -> float | _Refused:
    if len(text) > MAX_NUMBER_CHARS:
        return _Refused(f"is a number longer than {MAX_NUMBER_CHARS} characters")
    value = float(text)
    if not math.isfinite(value):
        return _Refused(f"must be a finite number, not {text}")  # 1e999 is infinity
    return value


def _no_constant(text: str) -> _Refused:
    return _Refused(f"must be a finite number, not {text}")


def parse_json_body(body: bytes) -> Any:
    """Decode a request body as the participant API's JSON, refusing what JSON parsers let
    through and the rest of the server cannot take.

    Refused, each as :class:`PayloadError` naming the field (``body`` or the value's path,
    e.g. ``records[0].onset``) and what is wrong: bytes that are not
    UTF-8 (or start with a byte-order mark), text that is not JSON, ``NaN`` / ``Infinity``,
    numbers of more than :data:`MAX_NUMBER_CHARS` characters, nesting deeper than
    :data:`MAX_JSON_DEPTH` (also the parser's own recursion limit), more than
    :data:`MAX_JSON_NODES` values, and strings or keys holding a lone UTF-16 surrogate
    (``"\\ud800"``: valid JSON, but no database can store it as text).

    Parameters
    ----------
    body : bytes

    Returns
    -------
    The decoded value (the caller checks its shape, e.g. :func:`parse_batch`).

    Raises
    ------
    PayloadError
    """
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise PayloadError("body", f"is not UTF-8 text (byte {exc.start} is invalid)") from None
    if text.startswith("\ufeff"):
        raise PayloadError("body", "starts with a byte-order mark; send plain UTF-8 JSON")
    try:
        value = json.loads(
            text,
            parse_int=_bounded_int,
            parse_float=_bounded_float,
            parse_constant=_no_constant,
        )
    except RecursionError:
        raise PayloadError("body", f"is nested deeper than {MAX_JSON_DEPTH} levels") from None
    except json.JSONDecodeError as exc:
        raise PayloadError("body", f"is not JSON: {exc.msg} at character {exc.pos}") from None
    _check_json_tree(value)
    return value


def _check_json_tree(value: Any) -> None:
    """Depth, size and surrogates of a decoded body (see :func:`parse_json_body`)."""
    stack = [(value, "body", 1)]
    nodes = 0
    while stack:
        item, where, depth = stack.pop()
        nodes += 1
        if nodes > MAX_JSON_NODES:
            raise PayloadError("body", f"holds more than {MAX_JSON_NODES} values")
        if depth > MAX_JSON_DEPTH:
            raise PayloadError("body", f"is nested deeper than {MAX_JSON_DEPTH} levels ({where})")
        if isinstance(item, _Refused):
            raise PayloadError(_field(where), item.reason)
        if isinstance(item, str):
            _check_text(item, where)
        elif isinstance(item, dict):
            for key, child in item.items():
                _check_text(key, f"{where} (a key)")
                stack.append((child, f"{where}.{key[:40]}", depth + 1))
        elif isinstance(item, list):
            if len(item) + nodes > MAX_JSON_NODES:
                raise PayloadError("body", f"holds more than {MAX_JSON_NODES} values")
            stack.extend((child, f"{where}[{i}]", depth + 1) for i, child in enumerate(item))


def _field(where: str) -> str:
    """``body.records[0].onset`` -> ``records[0].onset`` (the API's field names)."""
    return where.removeprefix("body.") if where.startswith("body.") else where


def _check_text(text: str, where: str) -> None:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise PayloadError(
            _field(where),
            "holds a lone UTF-16 surrogate (an escape such as \\ud800 without its pair)",
        ) from None


# ------------------------------------------------------------------ primitive checks
def _int(value: Any, field: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise PayloadError(field, "must be an integer")
    if not lo <= value <= hi:
        raise PayloadError(field, f"must be between {lo} and {hi}")
    return value


def _number(value: Any, field: str, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise PayloadError(field, "must be a number")
    value = float(value)
    if not math.isfinite(value) or not lo <= value <= hi:
        raise PayloadError(field, f"must be a finite number between {lo:g} and {hi:g}")
    return value


def _optional_number(value: Any, field: str, lo: float, hi: float) -> float | None:
    return None if value is None else _number(value, field, lo, hi)


def _bool(value: Any, field: str) -> bool:
    if not isinstance(value, bool):
        raise PayloadError(field, "must be true or false")
    return value


def _text(value: Any, field: str, max_length: int) -> str:
    if not isinstance(value, str):
        raise PayloadError(field, "must be a string")
    if len(value) > max_length:
        raise PayloadError(field, f"must be at most {max_length} characters")
    return value


def _choice(value: Any, field: str, options: tuple) -> Any:
    if value not in options or isinstance(value, bool) != isinstance(options[0], bool):
        raise PayloadError(field, f"must be one of {list(options)}")
    return value


def _object(value: Any, field: str) -> dict:
    if not isinstance(value, dict):
        raise PayloadError(field, "must be an object")
    return value


# ------------------------------------------------------------------ records
@dataclass(frozen=True)
class MoveRecord:
    seq: int
    phase: str
    instance: int
    trial: int
    move: int
    onset: float
    scheduled: float | None
    origin: float | None
    response: str | None
    response_ts: float | None
    extra_presses: int
    interrupted: bool


@dataclass(frozen=True)
class SurveyRecord:
    seq: int
    instance: int
    answers: dict


@dataclass(frozen=True)
class TimingRecord:
    seq: int
    kind: str
    data: dict


Record = MoveRecord | SurveyRecord | TimingRecord


def _move(raw: dict, f: str, seq: int) -> MoveRecord:
    phase = _choice(raw.get("phase"), f"{f}.phase", ("practice", "main"))
    onset = _number(raw.get("onset"), f"{f}.onset", 0.0, MAX_TIMESTAMP_MS)
    response = raw.get("response")
    if response is not None:
        _choice(response, f"{f}.response", ("correct", "wrong"))
    response_ts = _optional_number(raw.get("response_ts"), f"{f}.response_ts", 0, MAX_TIMESTAMP_MS)
    if (response is None) != (response_ts is None):
        raise PayloadError(f"{f}.response_ts", "must be given exactly when response is")
    if response_ts is not None and not 0.0 <= response_ts - onset <= MAX_LATENCY_MS:
        raise PayloadError(
            f"{f}.response_ts", f"must lie between onset and onset + {MAX_LATENCY_MS:g} ms"
        )
    return MoveRecord(
        seq=seq,
        phase=phase,
        instance=_int(raw.get("instance"), f"{f}.instance", 0, 50),
        trial=_int(raw.get("trial"), f"{f}.trial", 0, 100),
        move=_int(raw.get("move"), f"{f}.move", 0, 10_000),
        onset=onset,
        scheduled=_optional_number(raw.get("scheduled"), f"{f}.scheduled", 0, MAX_TIMESTAMP_MS),
        origin=_optional_number(raw.get("origin"), f"{f}.origin", 0, 1e14),
        response=response,
        response_ts=response_ts,
        extra_presses=_int(raw.get("extra_presses", 0), f"{f}.extra_presses", 0, 1000),
        interrupted=_bool(raw.get("interrupted", False), f"{f}.interrupted"),
    )


def _survey(raw: dict, f: str, seq: int) -> SurveyRecord:
    answers = _object(raw.get("answers"), f"{f}.answers")
    if len(answers) > 50:
        raise PayloadError(f"{f}.answers", "has too many items")
    return SurveyRecord(
        seq=seq, instance=_int(raw.get("instance"), f"{f}.instance", 0, 50), answers=answers
    )


def _env(raw: dict, f: str, seq: int) -> TimingRecord:
    data = {
        "user_agent": _text(raw.get("user_agent", ""), f"{f}.user_agent", MAX_TEXT["user_agent"]),
        "browser": _text(raw.get("browser", ""), f"{f}.browser", MAX_TEXT["browser"]),
        "os": _text(raw.get("os", ""), f"{f}.os", MAX_TEXT["os"]),
        "coi": _bool(raw.get("coi"), f"{f}.coi"),
        "timer_res_ms": _number(raw.get("timer_res_ms"), f"{f}.timer_res_ms", 0.0, 1000.0),
        "refresh_hz": _optional_number(raw.get("refresh_hz"), f"{f}.refresh_hz", 1.0, 1000.0),
        "screen_w": _int(raw.get("screen_w", 0), f"{f}.screen_w", 0, 100_000),
        "screen_h": _int(raw.get("screen_h", 0), f"{f}.screen_h", 0, 100_000),
        "dpr": _number(raw.get("dpr", 1), f"{f}.dpr", 0.0, 20.0),
    }
    return TimingRecord(seq=seq, kind="env", data=data)


def _frames(raw: dict, f: str, seq: int) -> TimingRecord:
    data = {
        "scope": _choice(raw.get("scope"), f"{f}.scope", ("practice", "instance")),
        "instance": _int(raw.get("instance", 0), f"{f}.instance", 0, 50),
        "trial": _int(raw.get("trial", 0), f"{f}.trial", 0, 100),
        "frames": _int(raw.get("frames"), f"{f}.frames", 0, 10_000_000),
        "mean": _number(raw.get("mean"), f"{f}.mean", 0.0, 60_000.0),
        "sd": _number(raw.get("sd"), f"{f}.sd", 0.0, 60_000.0),
        "median": _number(raw.get("median"), f"{f}.median", 0.0, 60_000.0),
        "p95": _number(raw.get("p95"), f"{f}.p95", 0.0, 60_000.0),
        "max": _number(raw.get("max"), f"{f}.max", 0.0, 3_600_000.0),
        "dropped": _int(raw.get("dropped"), f"{f}.dropped", 0, 10_000_000),
        "late_onsets": _int(raw.get("late_onsets", 0), f"{f}.late_onsets", 0, 100_000),
        "hidden": _int(raw.get("hidden", 0), f"{f}.hidden", 0, 100_000),
    }
    return TimingRecord(seq=seq, kind="frames", data=data)


_PARSERS = {"move": _move, "survey": _survey, "env": _env, "frames": _frames}


def parse_batch(payload: Any, *, max_records: int = MAX_RECORDS_PER_BATCH) -> tuple[int, list]:
    """Validate a batch ``{"batch": n, "records": [...]}`` from a participant's browser.

    Returns
    -------
    batch : int
        The batch's sequence number (from 1).
    records : list of MoveRecord, SurveyRecord or TimingRecord

    Raises
    ------
    PayloadError
        Naming the first bad field, e.g. ``records[3].onset``.
    """
    payload = _object(payload, "body")
    batch = _int(payload.get("batch"), "batch", 1, MAX_SEQ)
    raw_records = payload.get("records")
    if not isinstance(raw_records, list):
        raise PayloadError("records", "must be a list")
    if not 1 <= len(raw_records) <= max_records:
        raise PayloadError("records", f"must hold 1 to {max_records} records")
    records, seen = [], set()
    for index, raw in enumerate(raw_records):
        f = f"records[{index}]"
        raw = _object(raw, f)
        kind = _choice(raw.get("type"), f"{f}.type", tuple(_PARSERS))
        seq = _int(raw.get("seq"), f"{f}.seq", 1, MAX_SEQ)
        if seq in seen:
            raise PayloadError(f"{f}.seq", "appears twice in this batch")
        seen.add(seq)
        records.append(_PARSERS[kind](raw, f, seq))
    return batch, records


def check_survey_answers(answers: dict, items: list[dict], field: str) -> dict:
    """Check answers against the study's survey items; every item except ``text`` is required.

    Returns
    -------
    answers : dict
        Only the study's items, values as validated.
    """
    by_key = {item["key"]: item for item in items}
    unknown = sorted(set(answers) - set(by_key))
    if unknown:
        raise PayloadError(f"{field}.{unknown[0]}", "is not an item of this study's survey")
    clean = {}
    for key, item in by_key.items():
        f = f"{field}.{key}"
        value = answers.get(key)
        if value is None:
            if item["type"] == "text":
                continue
            raise PayloadError(f, "is required")
        if item["type"] == "likert":
            clean[key] = _int(value, f, int(item["min"]), int(item["max"]))
        elif item["type"] == "yesno":
            clean[key] = _bool(value, f)
        elif item["type"] == "choice":
            clean[key] = _choice(value, f, tuple(item["options"]))
        else:
            clean[key] = _text(value, f, 2000)
    return clean


# ------------------------------------------------------------------ study configuration
def validate_survey_items(items: Any) -> list[str]:
    """Problems of a survey definition, as messages (empty when it is fine)."""
    if not isinstance(items, list) or not items:
        return ["survey items must be a non-empty list"]
    problems, keys = [], set()
    for index, item in enumerate(items):
        where = f"survey item {index + 1}"
        if not isinstance(item, dict):
            problems.append(f"{where} must be an object")
            continue
        key, kind = item.get("key"), item.get("type")
        if not isinstance(key, str) or not re.fullmatch(r"[a-z][a-z0-9_]{0,39}", key):
            problems.append(f"{where}: key must be a short snake_case name")
        elif key in keys:
            problems.append(f"{where}: key {key!r} is used twice")
        keys.add(key)
        if kind not in SURVEY_TYPES:
            problems.append(f"{where}: type must be one of {list(SURVEY_TYPES)}")
        if not isinstance(item.get("text"), str) or not item["text"].strip():
            problems.append(f"{where}: text is required")
        if kind == "likert":
            lo, hi = item.get("min"), item.get("max")
            if not (isinstance(lo, int) and isinstance(hi, int) and 0 <= lo < hi <= 11):
                problems.append(f"{where}: likert needs integer min < max within 0..11")
            labels = item.get("labels", [])
            if not isinstance(labels, list) or not all(isinstance(x, str) for x in labels):
                problems.append(f"{where}: labels must be a list of strings")
        if kind == "choice":
            options = item.get("options")
            if not (
                isinstance(options, list)
                and len(options) >= 2
                and all(isinstance(o, str) and o for o in options)
                and len(set(options)) == len(options)
            ):
                problems.append(f"{where}: choice needs at least two distinct options")
    return problems


def validate_study_config(
    *,
    intervals_s: Any,
    trials_per_instance: Any,
    p_correct: Any,
    max_moves_per_trial: Any,
    lead_in_s: Any,
    practice_moves: Any,
    practice_interval_s: Any,
    key_correct: Any,
    key_wrong: Any,
    maze: Any,
    survey_items: Any,
) -> dict[str, list[str]]:
    """Problems of a study's configuration, by field name (empty when it is fine)."""
    from studies.move_plans import validate_maze

    errors: dict[str, list[str]] = {}

    def bad(field: str, message: str) -> None:
        errors.setdefault(field, []).append(message)

    if (
        not isinstance(intervals_s, list)
        or not 1 <= len(intervals_s) <= 6
        or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and 0.2 <= v <= 10
            for v in intervals_s
        )
    ):
        bad("intervals_s", "give 1 to 6 intervals in seconds, each between 0.2 and 10")
    if not 1 <= int(trials_per_instance or 0) <= 20:
        bad("trials_per_instance", "must be between 1 and 20")
    if not isinstance(p_correct, int | float) or not 0.0 <= float(p_correct) <= 1.0:
        bad("p_correct", "must be a probability between 0 and 1")
    if not 1 <= int(max_moves_per_trial or 0) <= 1000:
        bad("max_moves_per_trial", "must be between 1 and 1000")
    if not isinstance(lead_in_s, int | float) or not 0.0 <= float(lead_in_s) <= 30.0:
        bad("lead_in_s", "must be between 0 and 30 seconds")
    if not 0 <= int(practice_moves if practice_moves is not None else -1) <= 100:
        bad("practice_moves", "must be between 0 and 100")
    if not isinstance(practice_interval_s, int | float) or not 0.2 <= practice_interval_s <= 10:
        bad("practice_interval_s", "must be between 0.2 and 10 seconds")
    for name, key in (("key_correct", key_correct), ("key_wrong", key_wrong)):
        if not isinstance(key, str) or not KEY_PATTERN.match(key):
            bad(name, "must be one lower-case letter or digit")
    if key_correct == key_wrong:
        bad("key_wrong", "must differ from the correct-move key")
    try:
        validate_maze(maze)
    except (ValueError, TypeError) as error:
        bad("maze", str(error))
    for problem in validate_survey_items(survey_items):
        bad("survey_items", problem)
    return errors


SOURCES = ("prolific", "mturk", "anonymous")
"""The crowd sources a study admits from (``studies.models.Participant.Source``)."""


def validate_quotas(quotas) -> dict:
    """A study's ``quotas``: ``{source: non-negative int}`` for known sources (ValueError)."""
    if not isinstance(quotas, dict):
        raise ValueError("quotas must be an object {source: number of participants}")
    for source, value in quotas.items():
        if source not in SOURCES:
            raise ValueError(f"quotas: unknown source {source!r}; use {', '.join(SOURCES)}")
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"quotas.{source} must be a whole number >= 0, got {value!r}")
    return dict(quotas)
