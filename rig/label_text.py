"""The decoded label of one SAP (:class:`OnlineLabel`) and its text on an LSL marker stream
(:data:`LABEL_PREFIX`, :func:`format_label`, :func:`parse_label`)."""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass

from eeg.markers import format_marker, parse_marker
from games.sap import SAP

LABEL_PREFIX = "errp/v1"
"""First token of the text of a decoded label on the LSL label stream."""

_LABEL_RE = re.compile(
    r"^errp/v1 errp=(?P<errp>[01]) p=(?P<p>[0-9.eE+-]+) d=(?P<d>[0-9.eE+-]+|nan) "
    r"latency_ms=(?P<lat>[0-9.eE+-]+|nan) (?P<sap>sap/v1 .*)$"
)


@dataclass(frozen=True)
class OnlineLabel:
    """The decoded label of one SAP.

    Attributes
    ----------
    sap : SAP
        The SAP as given to :meth:`OnlineDecoder.push_marker`.
    ticket : int
        The number :meth:`OnlineDecoder.push_marker` returned for it (0, 1, ...).
    onset : float
        Stream-clock time the SAP was shown, s (the marker's; for a marker given by sample,
        that sample's timestamp).
    onset_sample : int
        Index of the onset sample in the stream (0 = the first sample pushed).
    errp : int
        1 = the decoder saw an ErrP (the observer saw an error), 0 = correct.
    decision : float
        The model's decision value (> 0 means ErrP).
    probability : float
        Platt-scaled probability of an ErrP.
    window_end : float
        Stream-clock timestamp of the last sample of the epoch (onset + tmax), s.
    published : float
        Clock time the label was published, s (same clock as the stream).
    decode_s : float
        Seconds (wall clock) spent filtering, epoching and decoding this SAP.
    decode_cpu_s : float
        CPU time of the decoding thread for it (the work itself, without the time the thread
        waited for a core).
    """

    sap: SAP
    ticket: int
    onset: float
    onset_sample: int
    errp: int
    decision: float
    probability: float
    window_end: float
    published: float
    decode_s: float
    decode_cpu_s: float = float("nan")

    @property
    def latency(self) -> float:
        """Seconds from the end of the epoch window (its last sample) to publication."""
        return self.published - self.window_end

    def to_dict(self) -> dict:
        data = asdict(self)
        data["sap"] = self.sap.to_dict()
        data["marker"] = format_marker(self.sap)
        data["latency"] = self.latency
        return data


def format_label(label: OnlineLabel) -> str:
    """The text of a label on the LSL stream.

    ``errp/v1 errp=<0|1> p=<probability> d=<decision> latency_ms=<ms> <SAP marker text>``,
    e.g. ``errp/v1 errp=1 p=0.8731 d=0.04121 latency_ms=3.2 sap/v1 game=maze ep=0 step=3
    s=1:1 a=1 s2=1:2 o=commission``. The LSL timestamp of the sample is the SAP's onset (the
    stream clock), so in a LabRecorder file the label lines up with the stimulus it labels.
    """
    return (
        f"{LABEL_PREFIX} errp={label.errp} p={label.probability:.4f} d={label.decision:.6g} "
        f"latency_ms={1000 * label.latency:.2f} {format_marker(label.sap)}"
    )


def parse_label(text: str) -> tuple[SAP, int, float]:
    """``(sap, errp, probability)`` from a label text of :func:`format_label`."""
    match = _LABEL_RE.match(text)
    if not match:
        raise ValueError(f"not an {LABEL_PREFIX} label: {text!r}")
    return parse_marker(match["sap"]), int(match["errp"]), float(match["p"])
