"""SAP markers: one self-describing text per state-action pair, and numeric codes for it.

The marker grammar (version 1)
------------------------------
Every action of the agent shown to an observer (a :class:`games.sap.SAP`) is marked by one
line of printable ASCII text, the same in an LSL string stream, in file annotations (FIF,
EDF+/BDF+, BrainVision) and in the database::

    sap/v1 game=maze ep=0 step=3 s=1:1 a=1 s2=1:2 o=correct

- the literal prefix ``sap/v1`` (grammar name and version), then single-space separated
  ``key=value`` fields, all required, each once, in any order (we write them in the order
  above): ``game`` (``wobble`` | ``catch`` | ``maze``), ``ep`` (episode, integer), ``step``
  (step in the episode, integer), ``s`` (state before the action), ``a`` (action index),
  ``s2`` (state after the action), ``o`` (oracle outcome: ``correct`` | ``commission`` |
  ``omission`` | ``unknown``);
- a state is its integer components joined by ``:`` (``s=3:5:4``); an empty state is an
  empty value (``s=``); integers may be negative (``-1``);
- the onset is *not* in the text: it is the time of the annotation / LSL sample.

Why this alphabet: no commas (BrainVision ``.vmrk`` lines are comma separated; MNE reads
``\\1`` as an escaped comma, and this grammar never needs one), no control characters (EDF+
TALs use ``0x14``/``0x15``/``0x00``), no ``;`` or quotes (TSV/CSV side-cars), and at most
about 70 characters (EDF+ annotation signals are sized per record; edfio sizes them). A
BrainVision reader prepends the marker type (``Comment/sap/v1 ...``); :func:`parse_marker`
accepts and strips one such ``<type>/`` prefix.

Texts that do not start with ``sap/`` are other annotations (``BAD_...``, ``New Segment``,
``code/32769``) and are kept as they are; :func:`is_sap_marker` tells them apart. A text
that starts with ``sap/`` but does not parse is an error (:class:`MarkerError`), never
skipped.

Numeric codes
-------------
Channels that carry only numbers (BrainFlow's marker row, OpenViBE stimulations / TCP
tagging) carry a positive integer code per SAP. Two schemes:

- **table** (default, lossless): :class:`MarkerTable` assigns codes ``1, 2, 3, ...`` to
  marker texts and is written as a side-car next to the recording (``<name>.markers.json``
  or ``.tsv``); readers map codes back and fail on a code that is not in the table.
- **packed** (the authors' idea of packing the SAP into the event code bytes; lossy):
  :func:`pack_sap_code` packs game, outcome, action and both states into one uint64
  (bits from the least significant: game 2, outcome 2, action 3, number of state values 3,
  then 6 bits per value of ``state`` followed by ``next_state``). Episode and step are not in
  the code; :func:`unpack_sap_code` takes them from the caller. Values must lie in 0..63 and
  state + next state must hold at most 8 values (all three games fit). Packed codes set
  bit 63, so they are for uint64 channels (OpenViBE), not BrainFlow's float64 marker row.

OpenViBE TCP tagging frames (port 15361) are three little-endian uint64: reserved 0, event
code, timestamp (0 = stamp on arrival): :func:`tcp_tag_frame` / :func:`parse_tcp_tag_frame`.
"""

from __future__ import annotations

import csv
import io
import json
import re
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from games.sap import GAMES, OUTCOMES, SAP

__all__ = [
    "FIRST_MARKER_CODE",
    "MARKER_PREFIX",
    "MAX_MARKER_CODE",
    "MarkerError",
    "MarkerTable",
    "format_marker",
    "is_sap_marker",
    "pack_sap_code",
    "parse_marker",
    "parse_tcp_tag_frame",
    "tcp_tag_frame",
    "unpack_sap_code",
]

MARKER_PREFIX = "sap/v1"
"""Grammar name and version, the first token of every SAP marker."""
FIRST_MARKER_CODE = 1
"""The code of a session's first distinct marker text; the next texts count up from it
(:meth:`MarkerTable.from_texts`, the rig's ``rig.markers_out.MarkerCodebook``)."""
MAX_MARKER_CODE = 2**53 - 1
"""The largest event code: exact in BrainFlow's float64 marker row and OpenViBE's uint64."""

_KEYS = ("game", "ep", "step", "s", "a", "s2", "o")
_INT_RE = re.compile(r"^-?\d+$")
_STATE_RE = re.compile(r"^(-?\d+(:-?\d+)*)?$")
# "<type>/" prefix a BrainVision reader may prepend (e.g. "Comment/", "Stimulus/")
_BV_TYPE_RE = re.compile(r"^[A-Za-z][A-Za-z ]*/(?=sap/)")


class MarkerError(ValueError):
    """A marker text or code that cannot be turned into a SAP (the message says why)."""


def _format_state(state: tuple[int, ...]) -> str:
    return ":".join(str(int(v)) for v in state)


def format_marker(sap: SAP) -> str:
    """Return the ``sap/v1`` marker text of a SAP.

    Parameters
    ----------
    sap : games.sap.SAP
        The state-action pair. Its ``onset`` is not part of the text.

    Returns
    -------
    text : str
        E.g. ``"sap/v1 game=maze ep=0 step=3 s=1:1 a=1 s2=1:2 o=correct"``.
    """
    return (
        f"{MARKER_PREFIX} game={sap.game} ep={int(sap.episode)} step={int(sap.step)} "
        f"s={_format_state(sap.state)} a={int(sap.action)} s2={_format_state(sap.next_state)} "
        f"o={sap.outcome}"
    )


def is_sap_marker(text: str) -> bool:
    """True when ``text`` claims to be a SAP marker (starts with ``sap/``, after an optional
    BrainVision ``<type>/`` prefix); it may still fail to parse."""
    return _BV_TYPE_RE.sub("", text.strip(), count=1).startswith("sap/")


def parse_marker(text: str, *, onset: float | None = None) -> SAP:
    """Parse a ``sap/v1`` marker text back into a SAP.

    Parameters
    ----------
    text : str
        The marker text; surrounding whitespace and one BrainVision ``<type>/`` prefix are
        ignored.
    onset : float or None
        Stored as the SAP's ``onset`` (seconds from the start of the recording).

    Returns
    -------
    sap : games.sap.SAP

    Raises
    ------
    MarkerError
        With a message naming the text and the problem (wrong version, missing, duplicate
        or unknown field, malformed integer or state, unknown game or outcome).
    """
    if not isinstance(text, str):
        raise MarkerError(f"marker must be a str, got {type(text).__name__}")
    raw = _BV_TYPE_RE.sub("", text.strip(), count=1)
    tokens = raw.split(" ")
    if not tokens or not tokens[0].startswith("sap/"):
        raise MarkerError(f"not a SAP marker (no 'sap/' prefix): {text!r}")
    if tokens[0] != MARKER_PREFIX:
        raise MarkerError(
            f"unsupported marker version {tokens[0]!r} (expected {MARKER_PREFIX!r}) in {text!r}"
        )
    fields: dict[str, str] = {}
    for tok in tokens[1:]:
        if tok == "":
            raise MarkerError(f"empty field (double space?) in {text!r}")
        key, sep, value = tok.partition("=")
        if not sep:
            raise MarkerError(f"field {tok!r} is not key=value in {text!r}")
        if key not in _KEYS:
            raise MarkerError(f"unknown field {key!r} in {text!r} (fields: {', '.join(_KEYS)})")
        if key in fields:
            raise MarkerError(f"duplicate field {key!r} in {text!r}")
        fields[key] = value
    missing = [k for k in _KEYS if k not in fields]
    if missing:
        raise MarkerError(f"missing field(s) {', '.join(missing)} in {text!r}")
    for key in ("ep", "step", "a"):
        if not _INT_RE.match(fields[key]):
            raise MarkerError(f"field {key}={fields[key]!r} is not an integer in {text!r}")
    for key in ("s", "s2"):
        if not _STATE_RE.match(fields[key]):
            raise MarkerError(f"field {key}={fields[key]!r} is not a ':'-joined state in {text!r}")
    if fields["game"] not in GAMES:
        raise MarkerError(
            f"unknown game {fields['game']!r} in {text!r} (games: {', '.join(GAMES)})"
        )
    if fields["o"] not in OUTCOMES:
        raise MarkerError(
            f"unknown outcome {fields['o']!r} in {text!r} (outcomes: {', '.join(OUTCOMES)})"
        )

    def state(value: str) -> tuple[int, ...]:
        return tuple(int(v) for v in value.split(":")) if value else ()

    return SAP(
        game=fields["game"],
        episode=int(fields["ep"]),
        step=int(fields["step"]),
        state=state(fields["s"]),
        action=int(fields["a"]),
        next_state=state(fields["s2"]),
        outcome=fields["o"],
        onset=onset,
    )


# --------------------------------------------------------------------------- code table
@dataclass
class MarkerTable:
    """A side-car table mapping positive integer event codes to marker texts.

    Parameters
    ----------
    codes : dict of int to str
        ``code -> marker text``. Codes are positive integers below 2**53 (exactly
        representable in BrainFlow's float64 marker row and OpenViBE's uint64 codes); texts
        are unique.

    Notes
    -----
    Files: JSON ``{"format": "errp-marker-table/v1", "codes": {"1": "sap/v1 ...", ...}}`` or
    TSV with a ``code<TAB>marker`` header; :meth:`read` picks by extension.
    """

    codes: dict[int, str] = field(default_factory=dict)
    FORMAT = "errp-marker-table/v1"

    def __post_init__(self) -> None:
        seen: dict[str, int] = {}
        clean: dict[int, str] = {}
        for code, text in self.codes.items():
            c = int(code)
            if c < FIRST_MARKER_CODE or c > MAX_MARKER_CODE:
                raise MarkerError(
                    f"marker code {code!r} must be an integer in "
                    f"{FIRST_MARKER_CODE}..{MAX_MARKER_CODE}"
                )
            if text in seen:
                raise MarkerError(f"marker text {text!r} has two codes ({seen[text]} and {c})")
            seen[text] = c
            clean[c] = str(text)
        self.codes = clean
        self._by_text = seen

    def __len__(self) -> int:
        return len(self.codes)

    @classmethod
    def from_texts(cls, texts: Iterable[str], *, start: int = FIRST_MARKER_CODE) -> MarkerTable:
        """Number distinct texts ``start, start+1, ...`` in order of first appearance."""
        codes: dict[int, str] = {}
        seen: set[str] = set()
        for text in texts:
            if text not in seen:
                seen.add(text)
                codes[start + len(codes)] = text
        return cls(codes)

    @classmethod
    def from_saps(cls, saps: Iterable[SAP]) -> MarkerTable:
        """A table with one code per distinct SAP marker text."""
        return cls.from_texts(format_marker(s) for s in saps)

    def code_for(self, text: str) -> int:
        """The code of a marker text (:class:`MarkerError` if it has none)."""
        try:
            return self._by_text[text]
        except KeyError:
            raise MarkerError(f"marker {text!r} is not in the marker table") from None

    def text_for(self, code: int | float) -> str:
        """The marker text of a code (:class:`MarkerError` if the table lacks it)."""
        c = int(code)
        if c != code:
            raise MarkerError(f"marker code {code!r} is not an integer")
        try:
            return self.codes[c]
        except KeyError:
            raise MarkerError(f"marker code {c} is not in the marker table") from None

    def to_json(self) -> str:
        """The JSON side-car text."""
        return json.dumps(
            {"format": self.FORMAT, "codes": {str(k): v for k, v in sorted(self.codes.items())}},
            indent=1,
        )

    def to_tsv(self) -> str:
        """The TSV side-car text (``code<TAB>marker`` header)."""
        buf = io.StringIO()
        w = csv.writer(buf, delimiter="\t", lineterminator="\n")
        w.writerow(["code", "marker"])
        for k, v in sorted(self.codes.items()):
            w.writerow([k, v])
        return buf.getvalue()

    def write(self, path: str | Path) -> Path:
        """Write as JSON (``.json``) or TSV (``.tsv``); returns the path."""
        path = Path(path)
        if path.suffix == ".json":
            path.write_text(self.to_json(), encoding="utf-8")
        elif path.suffix == ".tsv":
            path.write_text(self.to_tsv(), encoding="utf-8")
        else:
            raise MarkerError(f"{path}: marker table must end in .json or .tsv")
        return path

    @classmethod
    def from_mapping(cls, data: Mapping) -> MarkerTable:
        """From the parsed JSON object (checks the ``format`` field)."""
        if data.get("format") != cls.FORMAT:
            raise MarkerError(f"not an {cls.FORMAT} table (format={data.get('format')!r})")
        codes = data.get("codes")
        if not isinstance(codes, Mapping):
            raise MarkerError("marker table has no 'codes' object")
        try:
            return cls({int(k): str(v) for k, v in codes.items()})
        except ValueError as exc:
            raise MarkerError(f"marker table has a non-integer code: {exc}") from None

    @classmethod
    def read(cls, path: str | Path) -> MarkerTable:
        """Read a JSON or TSV side-car; :class:`MarkerError` names the file and problem."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise MarkerError(f"{path}: cannot read marker table: {exc.strerror or exc}") from None
        try:
            if path.suffix == ".json":
                return cls.from_mapping(json.loads(text))
            if path.suffix == ".tsv":
                rows = list(csv.reader(io.StringIO(text), delimiter="\t"))
                if not rows or [c.strip() for c in rows[0][:2]] != ["code", "marker"]:
                    raise MarkerError("TSV header must be 'code<TAB>marker'")
                codes: dict[int, str] = {}
                for i, row in enumerate(rows[1:], start=2):
                    if not row:
                        continue
                    if len(row) != 2 or not _INT_RE.match(row[0].strip()):
                        raise MarkerError(f"line {i} is not '<int><TAB><marker>'")
                    if int(row[0]) in codes:
                        raise MarkerError(f"line {i}: duplicate code {row[0]}")
                    codes[int(row[0])] = row[1]
                return cls(codes)
        except json.JSONDecodeError as exc:
            raise MarkerError(f"{path}: invalid JSON marker table: {exc}") from None
        except MarkerError as exc:
            raise MarkerError(f"{path}: {exc}") from None
        raise MarkerError(f"{path}: marker table must end in .json or .tsv")


# --------------------------------------------------------------------------- packed codes
_GAME_BITS = {g: i for i, g in enumerate(GAMES)}
_OUTCOME_BITS = {o: i for i, o in enumerate(OUTCOMES)}


def pack_sap_code(sap: SAP) -> int:
    """Pack a SAP's game, outcome, action and states into one positive uint64 event code.

    Bit layout from the least significant bit: game (2), outcome (2), action (3), number of
    values in ``state`` (3), then 6 bits per value of ``state`` and then ``next_state``.
    A marker bit (bit 63) keeps the code non-zero and apart from OpenViBE's standard
    stimulation ids (which are below 2**32). Episode and step are *not* packed.

    Raises
    ------
    MarkerError
        If a value is outside 0..63, the action outside 0..7, or the states hold more than
        8 values together.
    """
    values = tuple(sap.state) + tuple(sap.next_state)
    if len(sap.state) > 7 or len(values) > 8:
        raise MarkerError(
            f"SAP states too long to pack ({len(sap.state)}+{len(sap.next_state)} values)"
        )
    if not 0 <= sap.action < 8:
        raise MarkerError(f"action {sap.action} does not fit in 3 bits")
    code = _GAME_BITS[sap.game] | (_OUTCOME_BITS[sap.outcome] << 2) | (sap.action << 4)
    code |= len(sap.state) << 7
    for i, v in enumerate(values):
        if not 0 <= v < 64:
            raise MarkerError(f"state value {v} does not fit in 6 bits")
        code |= int(v) << (10 + 6 * i)
    return code | (1 << 63)


def unpack_sap_code(
    code: int, *, episode: int = 0, step: int = 0, n_next: int | None = None
) -> SAP:
    """Inverse of :func:`pack_sap_code` (episode and step come from the caller).

    Parameters
    ----------
    code : int
        A code made by :func:`pack_sap_code`.
    episode, step : int
        Stored in the SAP (the code does not carry them).
    n_next : int or None
        Number of values in ``next_state``; default: the same as in ``state``.
    """
    code = int(code)
    if not (code >> 63) & 1 or code >= 2**64:
        raise MarkerError(f"code {code} is not a packed SAP code (bit 63 unset)")
    game = GAMES[code & 0b11] if (code & 0b11) < len(GAMES) else None
    outcome_i = (code >> 2) & 0b11
    if game is None:
        raise MarkerError(f"code {code}: invalid game bits")
    n_state = (code >> 7) & 0b111
    n2 = n_state if n_next is None else int(n_next)
    vals = [(code >> (10 + 6 * i)) & 0b111111 for i in range(n_state + n2)]
    return SAP(
        game=game,
        episode=episode,
        step=step,
        state=tuple(vals[:n_state]),
        action=(code >> 4) & 0b111,
        next_state=tuple(vals[n_state:]),
        outcome=OUTCOMES[outcome_i],
    )


# --------------------------------------------------------------------------- TCP tagging
_TCP_TAG = struct.Struct("<QQQ")


def tcp_tag_frame(code: int, timestamp: int = 0) -> bytes:
    """The 24-byte OpenViBE TCP tagging frame: uint64 LE reserved 0, event code, timestamp.

    ``timestamp=0`` asks the acquisition server to stamp the tag on arrival.
    """
    if not 0 <= int(code) < 2**64:
        raise MarkerError(f"event code {code} is not a uint64")
    return _TCP_TAG.pack(0, int(code), int(timestamp))


def parse_tcp_tag_frame(frame: bytes) -> tuple[int, int]:
    """Parse a TCP tagging frame; returns ``(code, timestamp)``."""
    if len(frame) != _TCP_TAG.size:
        raise MarkerError(f"TCP tag frame must be {_TCP_TAG.size} bytes, got {len(frame)}")
    reserved, code, timestamp = _TCP_TAG.unpack(frame)
    if reserved != 0:
        raise MarkerError(f"TCP tag frame reserved field is {reserved}, expected 0")
    return code, timestamp
