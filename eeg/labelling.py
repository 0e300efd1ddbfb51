"""Decoded labels measured like people's: TPR on correct and on wrong moves, and latency.

The manual-labelling study reports what people did with an agent's moves in three numbers:
the share of correct moves they left unflagged (TPR on correct moves), the share of wrong
moves they flagged (TPR on wrong moves) and how long after the move the label came. This
module measures a decoder's labels of the same moves in the same terms, so that one row of
the manual-vs-ErrP comparison holds either:

- :func:`decoded_rates` -- the two TPRs of one subject's decoded labels against the oracle;
- :func:`tally_states` -- per state of the game, how many moves were shown, wrong and
  decoded as errors;
- :func:`decode_time_ms` -- the measured time to decode one epoch;
- :func:`session_source` and :func:`pace_text` -- what a row says it is of;
- :func:`errp_figure` -- the row: the TPRs averaged over subjects and the latency until a
  label exists (the epoch's end after the move's onset plus the decoding time).

The labels are out-of-fold predictions (:func:`eeg.evaluation.cross_validate`); the
evaluations that make rows of them are :func:`eeg.evaluation.evaluate_decoders` and
:func:`eeg.evaluation.evaluate_subjectivity`. Label convention: 1 = error (ErrP), 0 = correct.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from eeg.stats import mean_of

__all__ = [
    "DECODE_TIMING_REPEATS",
    "decode_time_ms",
    "decoded_rates",
    "errp_figure",
    "pace_text",
    "session_source",
    "tally_states",
]

DECODE_TIMING_REPEATS = 25
"""Single-epoch decisions timed per model (the median is kept)."""


def decoded_rates(y: Sequence[int], predicted: Sequence[int]) -> tuple[float | None, float | None]:
    """The TPRs of decoded labels, as the study counts a person's.

    Parameters
    ----------
    y : array of int, shape (n_epochs,)
        Oracle labels, 1 = wrong move, 0 = correct move.
    predicted : array of int, shape (n_epochs,)
        Decoded labels of the same moves, 1 = "ErrP", 0 = "no ErrP".

    Returns
    -------
    tpr_correct : float or None
        Fraction of the correct moves decoded "no ErrP" (the specificity); None without a
        correct move.
    tpr_incorrect : float or None
        Fraction of the wrong moves decoded "ErrP" (the sensitivity); None without a wrong
        move.
    """
    y, predicted = np.asarray(y), np.asarray(predicted)
    tpr_correct = float((predicted[y == 0] == 0).mean()) if (y == 0).any() else None
    tpr_incorrect = float((predicted[y == 1] == 1).mean()) if (y == 1).any() else None
    return tpr_correct, tpr_incorrect


def tally_states(saps: Sequence, y: Sequence[int], predicted: Sequence[int], counts=None) -> dict:
    """Per state of the game, counts of the moves shown there and their labels.

    Parameters
    ----------
    saps : sequence of games.sap.SAP, length n_epochs
        The moves, each with the ``state`` it was made in and its oracle ``outcome``.
    y, predicted : array of int, shape (n_epochs,)
        Oracle and decoded labels of the moves (1 = error).
    counts : dict or None
        A previous result to add to (several subjects' moves counted together).

    Returns
    -------
    counts : dict
        ``{state tuple: {actions, wrong, decoded_error, commission, omission}}``: moves
        shown, wrong by the oracle, decoded as errors, and the wrong ones by kind.
    """
    counts = {} if counts is None else counts
    for sap, label, guess in zip(saps, y, predicted, strict=True):
        cell = counts.setdefault(
            tuple(int(v) for v in sap.state),
            {"actions": 0, "wrong": 0, "decoded_error": 0, "commission": 0, "omission": 0},
        )
        cell["actions"] += 1
        cell["wrong"] += int(label == 1)
        cell["decoded_error"] += int(guess == 1)
        if sap.outcome in ("commission", "omission"):
            cell[sap.outcome] += 1
    return counts


def decode_time_ms(model, X: np.ndarray) -> float:
    """Median wall time (ms) of one ``decision_function`` call on a single epoch.

    Parameters
    ----------
    model : fitted decoder
        Anything with ``decision_function(X)`` for X of shape (1, n_channels, n_times).
    X : ndarray, shape (n_epochs, n_channels, n_times)
        Epochs to time on (cycled through, one per call, :data:`DECODE_TIMING_REPEATS`
        calls).

    Returns
    -------
    ms : float
        The median of the calls' times, in milliseconds.
    """
    times = []
    for i in range(DECODE_TIMING_REPEATS):
        epoch = X[i % len(X)][None]
        started = time.perf_counter()
        model.decision_function(epoch)
        times.append((time.perf_counter() - started) * 1000)
    return float(statistics.median(times))


def session_source(recordings: Iterable[Mapping]) -> str:
    """``"simulated cohort"`` when every recording is simulated, else ``"lab sessions"``.

    ``recordings``: one mapping per decoded recording with its ``simulated`` flag (whether
    the recording says it was simulated, :func:`eeg.simulate.is_simulated`, or its lab
    does); none at all is ``"lab sessions"``.
    """
    recordings = list(recordings)
    if recordings and all(entry["simulated"] for entry in recordings):
        return "simulated cohort"
    return "lab sessions"


def pace_text(pace_s: float | None) -> str:
    """``"1.5 s pace"``, ``"0.75 s pace"``; ``"pace unknown"`` without one."""
    return "pace unknown" if pace_s is None else f"{pace_s:g} s pace"


def errp_figure(
    *,
    game: str,
    label: str,
    source: str,
    per_subject_rates: Sequence[tuple[float | None, float | None]],
    epoch_end_s: float,
    decode_ms: Sequence[float],
    pace_s: float | None = None,
    settings: Mapping | None = None,
) -> dict:
    """One comparison row: mean over subjects of the decoded TPRs and the label latency.

    Parameters
    ----------
    game : str
        The game the moves are of.
    label : str
        What the row is of (e.g. ``"decoder job, 10-fold CV, 12 subjects (simulated
        cohort)"``); the stored label is ``"<game>, <pace>, <label>"`` (no pace when
        ``pace_s`` is None).
    source : str
        :func:`session_source` of the decoded recordings.
    per_subject_rates : sequence of (tpr_correct, tpr_incorrect)
        Per subject the :func:`decoded_rates` of its out-of-fold labels (None left out of
        the means).
    epoch_end_s : float
        End of the decoded window after the move's onset (s): the label cannot exist earlier.
    decode_ms : sequence of float
        Measured single-epoch decoding times (ms, :func:`decode_time_ms`), one per fitted
        model; their median is the row's.
    pace_s : float or None
        Time between the actions of the decoded sessions (s,
        :func:`eeg.figures.median_pace_s`).
    settings : mapping or None
        What tells this evaluation apart from others of the same game and pace (the
        decoder's and the CV's settings), stored as given.

    Returns
    -------
    row : dict
        ``game``, ``source``, ``label``, ``pace_s``, ``settings``, ``n_subjects``,
        ``tpr_correct``, ``tpr_incorrect`` (means over subjects), ``epoch_end_ms``,
        ``decode_ms`` (None without a timing) and ``latency_ms`` = ``epoch_end_ms +
        decode_ms`` (None without a timing), times in ms.
    """
    decode = float(statistics.median(decode_ms)) if decode_ms else None
    epoch_end_ms = 1000.0 * float(epoch_end_s)
    return {
        "game": game,
        "source": source,
        "label": f"{game}, {pace_text(pace_s)}, {label}" if pace_s else f"{game}, {label}",
        "pace_s": pace_s,
        "settings": dict(settings or {}),
        "n_subjects": len(per_subject_rates),
        "tpr_correct": mean_of(r[0] for r in per_subject_rates),
        "tpr_incorrect": mean_of(r[1] for r in per_subject_rates),
        "epoch_end_ms": epoch_end_ms,
        "decode_ms": decode,
        "latency_ms": None if decode is None else epoch_end_ms + decode,
    }
