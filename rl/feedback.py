"""Sources of human feedback: who labels the agent's state-action pairs (SAPs).

Every source implements :class:`FeedbackSource`: ``label(saps) -> errp`` returns one label
per SAP (``1`` = the observer saw an error, ``0`` = correct, the project's convention) and
counts each SAP as one **query** in ``n_queries``. Sources:

- :class:`NoFeedback` -- no observer (the paper's "No ErrP" baseline); asking it is an error.
- :class:`FlipOracle` -- the game's oracle with each label flipped with probability
  ``1 - accuracy``. A calibration device for comparison with the authors' earlier
  simulated-accuracy runs; **not** decoded EEG and never reported as such.
- :class:`SimulatedSubjectFeedback` -- the faithful stand-in for a person on a rig: for each
  queried SAP the simulated subject (:mod:`eeg.simulate`) produces its EEG epoch, and an
  ErrP decoder (:mod:`eeg.decoding`, Algorithm 1) trained zero-shot on another game's
  labelled session (Catch by default) decodes it. This class is the only place where the RL
  package touches the EEG package's API.
- :class:`StoredSessionFeedback` -- decoded labels of a session recorded earlier (on a real
  rig, or a simulated one), as a SAP -> label table; for the trajectory methods it also
  provides the session's trajectories, so the agent learns from what the person watched.
- A live rig source (the rig issue) implements the same two members: ``label(saps)`` shows
  the SAPs, waits for the decoded labels and returns them; ``n_queries`` counts.
"""

from __future__ import annotations

import json
import logging
from abc import ABC, abstractmethod
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from games.sap import SAP
from rl.settings import FeedbackSettings

logger = logging.getLogger(__name__)

LABELS_FORMAT = "errp-decoded-labels/v1"


def oracle_labels(saps: Sequence[SAP]) -> np.ndarray:
    """Ground truth from the game's oracle: 1 for commission/omission, 0 for correct."""
    out = np.empty(len(saps), dtype=np.int64)
    for i, sap in enumerate(saps):
        if sap.outcome == "unknown":
            raise ValueError(f"SAP without the oracle's outcome: {sap}")
        out[i] = int(sap.is_error)
    return out


class FeedbackSource(ABC):
    """An observer that labels SAPs; each labelled SAP is one query.

    Attributes
    ----------
    name : str
        What the source is, for reports (``"none"``, ``"flip oracle p=0.80"``, ``"S02"``).
    n_queries : int
        SAPs labelled so far.
    """

    name: str = "feedback"

    def __init__(self) -> None:
        self.n_queries = 0

    def label(self, saps: Sequence[SAP]) -> np.ndarray:
        """Labels of ``saps``: ndarray of int64, shape (len(saps),), 1 = ErrP (error seen)."""
        saps = list(saps)
        if not saps:
            return np.zeros(0, dtype=np.int64)
        labels = np.asarray(self._label(saps), dtype=np.int64)
        if labels.shape != (len(saps),):
            raise RuntimeError(f"{self.name} returned {labels.shape} labels for {len(saps)} SAPs")
        self.n_queries += len(saps)
        return labels

    @abstractmethod
    def _label(self, saps: list[SAP]) -> np.ndarray: ...

    def session_trajectories(self) -> list[list[SAP]] | None:
        """The trajectories a stored session showed, when the source has them."""
        return None


class NoFeedback(FeedbackSource):
    """No observer at all (the "No ErrP" baseline)."""

    name = "none"

    def _label(self, saps: list[SAP]) -> np.ndarray:
        raise RuntimeError("no observer: the no-feedback baseline cannot be queried")


class FlipOracle(FeedbackSource):
    """The game's oracle, each label flipped with probability ``1 - accuracy``.

    Parameters
    ----------
    accuracy : float
        Probability that a label equals the truth (p in the authors' earlier runs).
    rng : numpy.random.Generator
    """

    def __init__(self, accuracy: float, rng: np.random.Generator, per_pair: bool = False) -> None:
        super().__init__()
        if not 0.0 <= accuracy <= 1.0:
            raise ValueError(f"accuracy must be in [0, 1], got {accuracy}")
        self.accuracy = float(accuracy)
        self.rng = rng
        self.per_pair = per_pair
        """True: a pair's flip is drawn at its first query and repeated after (errors fixed
        per state-action pair, ``FeedbackSettings.flip_errors = "per_pair"``)."""
        self._flips: dict[tuple, bool] = {}
        self.name = f"flip oracle p={accuracy:.2f}" + (" per pair" if per_pair else "")

    def _label(self, saps: list[SAP]) -> np.ndarray:
        truth = oracle_labels(saps)
        flip = self.rng.random(len(saps)) >= self.accuracy
        if self.per_pair:
            flip = np.asarray(
                [
                    self._flips.setdefault(_shown_pair(s), bool(f))
                    for s, f in zip(saps, flip, strict=True)
                ]
            )
        return np.where(flip, 1 - truth, truth)


def _shown_pair(sap: SAP) -> tuple:
    """Everything the observer sees of a SAP (game, state, action, next state, outcome): two
    SAPs with the same key are the same stimulus and share their fresh EEG epochs."""
    return (sap.game, sap.state, sap.action, sap.next_state, sap.outcome)


class SimulatedSubjectFeedback(FeedbackSource):
    """A simulated subject watches each queried SAP; a decoder labels its EEG epoch.

    Parameters
    ----------
    subject : eeg.simulate.SimulatedSubject
    decoder : fitted eeg.decoding.ErrPDecoder (or any classifier of epochs with ``predict``)
    rng : numpy.random.Generator
        The EEG randomness of this run (background, trial variability, perception).
    fresh_epochs_per_pair : int or None
        None: a new epoch is synthesised and decoded for every query. An int M: the first
        query of a distinct SAP synthesises M epochs at once (decoded in one batch); queries
        1..M of that SAP use them in order, later ones draw one of those M decoded labels
        uniformly. Full access asks thousands of queries of a few dozen pairs, and one epoch
        costs ~15 ms to synthesise; M i.i.d. epochs per pair keep each pair's own label
        distribution (the subject's salience of that pair included) at a bounded cost.
    montage : str
        EEG montage of the simulated recording.
    """

    def __init__(
        self,
        subject: Any,
        decoder: Any,
        rng: np.random.Generator,
        *,
        fresh_epochs_per_pair: int | None = None,
        montage: str = "cyton_daisy",
    ) -> None:
        super().__init__()
        self.subject = subject
        self.decoder = decoder
        self.rng = rng
        self.fresh_epochs_per_pair = fresh_epochs_per_pair
        self.montage = montage
        self.name = str(getattr(subject, "subject_id", "subject"))
        self._bank: dict[tuple, tuple[np.ndarray, int]] = {}
        self.n_epochs = 0
        """Epochs synthesised so far (<= n_queries when a bank is used)."""

    def _epochs(self, saps: list[SAP]) -> np.ndarray:
        self.n_epochs += len(saps)
        return np.stack([self.subject.epoch_for(s, self.rng, montage=self.montage) for s in saps])

    def _decode(self, epochs: np.ndarray) -> np.ndarray:
        return np.asarray(self.decoder.predict(epochs), dtype=np.int64)

    def _label(self, saps: list[SAP]) -> np.ndarray:
        for sap in saps:
            if sap.outcome == "unknown":
                raise ValueError("the simulated subject judges by the oracle: SAP outcome unknown")
        m = self.fresh_epochs_per_pair
        if m is None:
            return self._decode(self._epochs(saps))
        out = np.empty(len(saps), dtype=np.int64)
        for i, sap in enumerate(saps):
            key = _shown_pair(sap)
            entry = self._bank.get(key)
            if entry is None:
                entry = (self._decode(self._epochs([sap] * m)), 0)
            labels, used = entry
            if used < m:
                out[i] = labels[used]
            else:
                out[i] = labels[int(self.rng.integers(m))]
            self._bank[key] = (labels, used + 1)
        return out


class StoredSessionFeedback(FeedbackSource):
    """Decoded labels of a stored session: SAP -> label.

    Parameters
    ----------
    records : sequence of (SAP, int)
        The session's SAPs in presentation order with their decoded labels.
    name : str

    Notes
    -----
    A SAP is looked up by ``(game, state, action)``. A pair shown several times gives its
    labels in presentation order, cycling when asked more often than it was shown. A pair the
    session never showed raises ``KeyError``: a stored session cannot answer new queries.
    """

    def __init__(self, records: Sequence[tuple[SAP, int]], name: str = "stored session") -> None:
        super().__init__()
        self.records = [(sap, int(label)) for sap, label in records]
        self.name = name
        self._table: dict[tuple, list[int]] = {}
        for sap, label in self.records:
            if label not in (0, 1):
                raise ValueError(f"labels must be 0 or 1, got {label}")
            self._table.setdefault((sap.game, sap.state, sap.action), []).append(label)
        self._next: dict[tuple, int] = {}

    def _label(self, saps: list[SAP]) -> np.ndarray:
        out = np.empty(len(saps), dtype=np.int64)
        for i, sap in enumerate(saps):
            key = (sap.game, sap.state, sap.action)
            labels = self._table.get(key)
            if labels is None:
                raise KeyError(f"the stored session has no label for {key}")
            j = self._next.get(key, 0)
            out[i] = labels[j % len(labels)]
            self._next[key] = j + 1
        return out

    def session_trajectories(self) -> list[list[SAP]]:
        """The session's SAPs grouped by ``SAP.episode``, in presentation order."""
        groups: dict[int, list[SAP]] = {}
        for sap, _ in self.records:
            groups.setdefault(sap.episode, []).append(sap)
        return [groups[k] for k in sorted(groups)]

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": LABELS_FORMAT,
            "name": self.name,
            "labels": [{"sap": sap.to_dict(), "errp": label} for sap, label in self.records],
        }

    def write_json(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(json.dumps(self.to_dict()), encoding="utf-8")
        return path

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> StoredSessionFeedback:
        if data.get("format") != LABELS_FORMAT:
            raise ValueError(f"not a decoded-labels file (format={data.get('format')!r})")
        records = [(SAP.from_dict(item["sap"]), int(item["errp"])) for item in data["labels"]]
        return cls(records, name=str(data.get("name", "stored session")))

    @classmethod
    def from_json(cls, path: str | Path) -> StoredSessionFeedback:
        path = Path(path)
        source = cls.from_dict(json.loads(path.read_text(encoding="utf-8")))
        source.name = source.name if source.name != "stored session" else path.name
        return source


# --------------------------------------------------------------------------- EEG adapter
@lru_cache(maxsize=4)
def _cohort(size: int, seed: int | None) -> tuple:
    from eeg.simulate import cohort

    return tuple(cohort(size) if seed is None else cohort(size, seed))


def simulated_subject(settings: FeedbackSettings) -> Any:
    """The :class:`eeg.simulate.SimulatedSubject` named by ``settings``."""
    for subject in _cohort(settings.cohort_size, settings.cohort_seed):
        if subject.subject_id == settings.subject:
            return subject
    raise ValueError(f"no subject {settings.subject!r} in the simulated cohort")


_DECODER_FIELDS = (
    "subject",
    "cohort_size",
    "cohort_seed",
    "decoder_game",
    "decoder_actions",
    "decoder_seed",
)


@lru_cache(maxsize=16)
def _decoder(key_json: str) -> Any:
    from eeg.decoding import ErrPDecoder
    from eeg.preprocessing import epochs_from_raw
    from eeg.simulate import simulate_session

    settings = FeedbackSettings(kind="simulated_subject", **json.loads(key_json))
    subject = simulated_subject(settings)
    raw = simulate_session(
        subject,
        settings.decoder_game,
        n_actions=settings.decoder_actions,
        seed=settings.decoder_seed,
    )
    epochs = epochs_from_raw(raw)
    keep = epochs.y >= 0
    logger.info(
        "decoder of %s trained on %d %s epochs (%.0f %% errors)",
        settings.subject,
        int(keep.sum()),
        settings.decoder_game,
        100 * epochs.y[keep].mean(),
    )
    # Catch is simple enough that its optimal actions are known: the oracle labels train it.
    return ErrPDecoder().fit(epochs.X[keep], epochs.y[keep])


def zero_shot_decoder(settings: FeedbackSettings) -> Any:
    """The subject's decoder, trained on a simulated open-loop session of
    ``settings.decoder_game`` with the oracle's labels (cached per process)."""
    data = settings.to_dict()
    return _decoder(json.dumps({k: data[k] for k in _DECODER_FIELDS}, sort_keys=True))


def make_feedback(
    settings: FeedbackSettings,
    rng: np.random.Generator,
    *,
    fresh_epochs_per_pair: int | None = None,
) -> FeedbackSource:
    """The feedback source of ``settings`` with this run's generator."""
    if settings.kind == "none":
        return NoFeedback()
    if settings.kind == "flip_oracle":
        return FlipOracle(settings.accuracy, rng, per_pair=settings.flip_errors == "per_pair")
    if settings.kind == "live":
        raise ValueError(
            "live feedback comes from a rig: pass the observer as train(settings, feedback=...)"
        )
    if settings.kind == "stored_session":
        return StoredSessionFeedback.from_json(settings.session_path)  # type: ignore[arg-type]
    subject = simulated_subject(settings)
    decoder = zero_shot_decoder(settings)
    return SimulatedSubjectFeedback(
        subject, decoder, rng, fresh_epochs_per_pair=fresh_epochs_per_pair
    )
