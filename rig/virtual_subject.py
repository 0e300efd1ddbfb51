"""A virtual subject: live EEG over LSL from a simulated observer that reacts to the markers.

``errp rig virtual-subject --subject S01`` stands in for a person wearing a cap: it publishes
an LSL ``EEG`` stream (the montage's channels and rate, microvolts) and listens to the rig's
marker stream (``sap/v1`` texts, :mod:`rig.markers_out`). Every marker it receives is a SAP
the observer sees at the marker's timestamp: it decides, with the simulated observer of
:mod:`eeg.simulate` (:meth:`eeg.simulate.SimulatedSubject.perceive`: lapses, false alarms,
graded salience), whether the action is perceived as an error, and adds that trial's evoked
response (visual response, P3, and the ErrP on a perceived error) to the EEG from the sample
of the onset on. Rig + virtual subject is the end-to-end bench on machines with no
amplifier; labels downstream come only from decoding this EEG.

How it runs in real time:

- the background (1/f activity, alpha, blinks, mains, drift, amplifier noise: the model's
  :meth:`eeg.simulate._Generator.background`) is drawn in blocks of ``block`` seconds joined
  by an equal-power cross-fade, so the stream has no seams;
- sample *k* carries the timestamp ``t0 + k / sfreq`` (its "acquisition" time) and is pushed
  ``latency`` seconds later, like an amplifier whose samples reach the PC after a transport
  delay; a marker that arrives within that delay (on loopback LSL it takes ~1 ms) gets its
  evoked response from the exact onset sample; a later one only from the first sample not
  yet pushed (counted as ``late_samples`` in the truth log);
- ``truth`` (JSON lines) logs each marker: its text, onset, the stream sample where the
  response starts, whether an ErrP was generated. That is the hidden truth for tests; it is
  never used to label anything.

Randomness: one seed drives the background, the session effects and every trial (a
:class:`numpy.random.Generator`); the same seed and the same marker sequence give the same
EEG (``VirtualSubject.generate`` is the pure core, tested for determinism).
"""

from __future__ import annotations

import json
import logging
import math
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import rig.lsl  # noqa: F401  (LSLAPICFG before pylsl)
from eeg.markers import MarkerError, is_sap_marker, parse_marker
from eeg.simulate import SessionEffects, SimulatedSubject, cohort, cohort12
from games.sap import SAP
from rig.errors import RigError

__all__ = ["TruthRecord", "VirtualSubject", "find_subject"]

logger = logging.getLogger(__name__)

UV = 1e-6


def find_subject(subject: str) -> SimulatedSubject:
    """A simulated subject by id (``S01``..``S05`` of the default cohort, then the 12-subject
    cohort's ids) or from a JSON file written by :meth:`SimulatedSubject.write_json`."""
    path = Path(subject)
    if path.suffix == ".json":
        if not path.is_file():
            raise RigError(f"subject file {path} does not exist")
        return SimulatedSubject.from_dict(json.loads(path.read_text(encoding="utf-8")))
    for group in (cohort(), cohort12()):
        for s in group:
            if s.subject_id == subject:
                return s
    ids = sorted({s.subject_id for s in cohort()} | {s.subject_id for s in cohort12()})
    raise RigError(
        f"unknown simulated subject {subject!r} (known: {', '.join(ids)}, or a .json file)"
    )


@dataclass(frozen=True)
class TruthRecord:
    """What the virtual subject did with one marker (hidden truth, for tests)."""

    text: str
    onset: float
    """Marker timestamp, local clock s."""
    sample: int
    """Index (in the published stream, from 0) of the first sample at or after the onset."""
    errp: bool
    amplitude_factor: float
    late_samples: int
    """Samples of the response that had already been pushed when the marker arrived."""

    def to_json(self) -> str:
        return json.dumps(self.__dict__)


class VirtualSubject:
    """Generates a simulated observer's EEG sample by sample and reacts to SAPs.

    Parameters
    ----------
    subject : SimulatedSubject
    montage : str
        ``"cyton_daisy"`` (16 ch, 125 Hz) or ``"cyton"`` (8 ch, 250 Hz).
    seed : int or None
        Everything random.
    block : float
        Seconds of background drawn at a time.
    crossfade : float
        Seconds of overlap between two blocks.
    """

    def __init__(
        self,
        subject: SimulatedSubject,
        *,
        montage: str = "cyton_daisy",
        seed: int | None = None,
        block: float = 8.0,
        crossfade: float = 0.5,
    ) -> None:
        from eeg.montages import get_montage

        self.subject = subject
        self.montage = get_montage(montage)
        self.sfreq = float(self.montage.sfreq)
        self.ch_names = list(self.montage.ch_names)
        self.rng = np.random.default_rng(seed)
        self._gen = subject._gen(self.montage)  # the simulator's signal generator
        self.session = SessionEffects.draw(self.rng, self.montage.n_channels)
        self._block = int(round(block * self.sfreq))
        self._fade = int(round(crossfade * self.sfreq))
        self._evoked_len = int(math.ceil(1.2 * self.sfreq))
        self._buf = np.zeros((self.montage.n_channels, 0))  # generated, not yet taken
        self._tail = None  # last crossfade samples of the previous block
        self.taken = 0  # samples handed out so far (index of _buf[:, 0])
        self.truth: list[TruthRecord] = []

    # ---------------------------------------------------------------- generation
    def _extend(self, n: int) -> None:
        while self._buf.shape[1] < n:
            block = self._gen.background(self._block + self._fade, self.rng, self.session)
            if self._tail is not None and self._fade:
                x = (np.arange(self._fade) + 0.5) / self._fade
                head = block[:, : self._fade]
                block[:, : self._fade] = self._tail * np.cos(0.5 * np.pi * x) + head * np.sin(
                    0.5 * np.pi * x
                )
            self._tail = block[:, self._block :].copy()
            self._buf = np.concatenate([self._buf, block[:, : self._block]], axis=1)

    def react(self, sap: SAP, onset_sample: float) -> TruthRecord:
        """Add the response to ``sap`` seen at (fractional) sample ``onset_sample`` of the stream.

        Parameters
        ----------
        sap : SAP
            With a known outcome (the observer judges by the oracle).
        onset_sample : float
            Onset in samples from the start of the stream (``(t - t0) * sfreq``).
        """
        from eeg.markers import format_marker

        try:
            errp, amp = self.subject.perceive(sap, self.rng)
        except ValueError as error:
            logger.warning("%s: no ErrP possible (%s)", format_marker(sap), error)
            errp, amp = False, 1.0
        rel = onset_sample - self.taken  # in the buffer of samples not yet taken
        self._extend(int(math.ceil(max(rel, 0.0))) + self._evoked_len + 1)
        self._gen.evoked(
            self._buf,
            np.array([rel / self.sfreq]),
            [sap],
            np.array([float(errp)]),
            np.array([amp]),
            self.rng,
            self.session,
        )
        first = int(math.ceil(onset_sample - 1e-9))
        record = TruthRecord(
            format_marker(sap),
            float("nan"),
            first,
            bool(errp),
            float(amp),
            max(0, -int(math.ceil(rel - 1e-9))),
        )
        self.truth.append(record)
        return record

    def take(self, n: int) -> np.ndarray:
        """The next ``n`` samples, shape (n_channels, n), volts (channel gains applied)."""
        self._extend(n)
        out, self._buf = self._buf[:, :n], self._buf[:, n:]
        self.taken += n
        return self._gen.gain(out.copy(), self.session)

    def generate(self, n_samples: int, markers: list[tuple[float, SAP]]) -> np.ndarray:
        """Offline: the first ``n_samples`` of the stream for SAPs seen at the given
        (fractional) sample positions, all known in advance. Shape (n_channels, n_samples)."""
        for position, sap in sorted(markers, key=lambda m: m[0]):
            self.react(sap, position)
        return self.take(n_samples)

    # ---------------------------------------------------------------- live
    def run(
        self,
        *,
        name: str = "errp-virtual-eeg",
        source_id: str | None = None,
        marker_name: str = "errp-markers",
        marker_source_id: str | None = None,
        latency: float = 0.05,
        duration: float | None = None,
        stop: threading.Event | None = None,
        truth_path: str | Path | None = None,
        record_path: str | Path | None = None,
        ready: threading.Event | None = None,
    ) -> None:
        """Publish the EEG over LSL and react to the marker stream until ``stop`` is set or
        ``duration`` s have passed.

        Parameters
        ----------
        name, source_id : str
            The EEG stream's name and source id.
        marker_name, marker_source_id : str
            The marker stream to follow (found whenever it appears; followed again if a new
            session's outlet replaces it).
        latency : float
            Seconds between a sample's timestamp and its push.
        truth_path : path or None
            Append one JSON line per marker (:class:`TruthRecord`).
        record_path : path or None
            At the end, save everything pushed to this ``.npz`` (``data`` µV float32 as
            sent, ``t0``, ``sfreq``, ``ch_names``), for alignment checks.
        ready : threading.Event or None
            Set once the EEG outlet exists.
        """
        import pylsl

        from rig.lsl import create_eeg_outlet, local_clock, new_source_id

        stop = stop or threading.Event()
        outlet = create_eeg_outlet(
            name,
            self.ch_names,
            self.sfreq,
            source_id=source_id or new_source_id("errp-virtual-eeg"),
            unit="microvolts",
            manufacturer=f"ErrP Lab virtual subject {self.subject.subject_id}",
        )
        clauses = [f"name='{marker_name}'"] + (
            [f"source_id='{marker_source_id}'"] if marker_source_id else []
        )
        resolver = pylsl.ContinuousResolver(pred=" and ".join(clauses), forget_after=2.0)
        inlet, inlet_id = None, ""
        gone: set[str] = set()  # source ids of marker streams that went away
        truth_file = open(truth_path, "a", encoding="utf-8") if truth_path else None  # noqa: SIM115
        sent: list[np.ndarray] = []
        t0 = local_clock()
        end = t0 + duration if duration is not None else None
        next_resolve = 0.0
        if ready is not None:
            ready.set()
        logger.info(
            "virtual subject %s publishing %r (%d ch, %g Hz), following markers %r",
            self.subject.subject_id, name, len(self.ch_names), self.sfreq, marker_name,
        )  # fmt: skip
        try:
            while not stop.is_set() and (end is None or local_clock() < end):
                now = local_clock()
                if inlet is None and now >= next_resolve:
                    next_resolve = now + 0.2
                    found = [f for f in resolver.results() if f.source_id() not in gone]
                    if found:
                        try:
                            inlet = pylsl.StreamInlet(
                                found[0], recover=False, processing_flags=pylsl.proc_clocksync
                            )
                            inlet.open_stream(timeout=2.0)
                            inlet_id = found[0].source_id()
                            logger.info("following marker stream %s", found[0].source_id())
                        except (pylsl.util.LostError, TimeoutError):
                            gone.add(found[0].source_id())
                            inlet = None
                if inlet is not None:
                    try:
                        texts, stamps = inlet.pull_chunk(timeout=0.0)
                    except pylsl.util.LostError:
                        logger.info("marker stream gone; looking for the next one")
                        gone.add(inlet_id)
                        inlet, texts, stamps = None, [], []
                    for (text,), ts in zip(texts, stamps, strict=True):
                        if not is_sap_marker(text):
                            continue
                        try:
                            sap = parse_marker(text)
                        except MarkerError as error:
                            logger.warning("ignoring marker: %s", error)
                            continue
                        rec = self.react(sap, (ts - t0) * self.sfreq)
                        rec = TruthRecord(rec.text, float(ts), rec.sample, rec.errp,
                                          rec.amplitude_factor, rec.late_samples)  # fmt: skip
                        self.truth[-1] = rec
                        if rec.late_samples:
                            logger.warning("marker %d samples late: %s", rec.late_samples, text)
                        if truth_file:
                            truth_file.write(rec.to_json() + "\n")
                            truth_file.flush()
                due = int(math.floor((now - latency - t0) * self.sfreq)) + 1
                n = due - self.taken
                if n > 0:
                    chunk = (self.take(n) / UV).astype(np.float32)
                    last_ts = t0 + (self.taken - 1) / self.sfreq
                    outlet.push_chunk(np.ascontiguousarray(chunk.T), last_ts)
                    if record_path:
                        sent.append(chunk)
                stop.wait(0.004)
        finally:
            if truth_file:
                truth_file.close()
            if record_path:
                data = np.concatenate(sent, axis=1) if sent else np.zeros((len(self.ch_names), 0))
                np.savez(
                    record_path,
                    data=data,
                    t0=t0,
                    sfreq=self.sfreq,
                    ch_names=np.array(self.ch_names),
                )
            del outlet
