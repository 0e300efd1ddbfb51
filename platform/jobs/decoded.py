"""Decoded labels of stored sessions, measured the way the manual-labelling study measures
people: TPR on correct and on wrong moves, and the latency until a label is available.

Shared by the decoder job and the subjectivity job; what they store here is what
:func:`studies.selectors.errp_decoding_figures` reads (``result["errp_figures"]``).
"""

from __future__ import annotations

import statistics
import time

from eeg.stats import mean_of
from jobs.results import ErrpFigure

DECODE_TIMING_REPEATS = 25
"""Single-epoch decisions timed per model (the median is kept)."""


def session_source(loaded: list[dict]) -> str:
    """``"simulated cohort"`` when every loaded session is simulated, else ``"lab sessions"``.

    ``loaded``: the records of :func:`jobs.kinds.sessions.load_sessions`, whose ``simulated``
    field comes from the recordings themselves (:func:`eeg.simulate.is_simulated`), not from
    how they reached the platform.
    """
    if loaded and all(entry["simulated"] for entry in loaded):
        return "simulated cohort"
    return "lab sessions"


def decode_time_ms(model, X) -> float:
    """Median wall time (ms) of one ``decision_function`` call on a single epoch.

    Parameters
    ----------
    model : fitted decoder
    X : ndarray, shape (n_epochs, n_channels, n_times)
        Epochs to time on (cycled through, one per call).
    """
    times = []
    for i in range(DECODE_TIMING_REPEATS):
        epoch = X[i % len(X)][None]
        started = time.perf_counter()
        model.decision_function(epoch)
        times.append((time.perf_counter() - started) * 1000)
    return float(statistics.median(times))


def errp_figure(
    *,
    game: str,
    label: str,
    source: str,
    per_subject_rates: list[tuple[float, float]],
    epoch_end_s: float,
    decode_ms: list[float],
) -> ErrpFigure:
    """One comparison row: mean over subjects of the decoded TPRs and the label latency.

    Parameters
    ----------
    per_subject_rates : list of (tpr_correct, tpr_incorrect)
        Per subject: the fraction of correct moves decoded "no ErrP" (specificity) and of
        wrong moves decoded "ErrP" (sensitivity), out-of-fold.
    epoch_end_s : float
        End of the decoded window after the move's onset (s): the label cannot exist earlier.
    decode_ms : list of float
        Measured single-epoch decoding times (ms), one per fitted model.
    """

    decode = float(statistics.median(decode_ms)) if decode_ms else None
    epoch_end_ms = 1000.0 * float(epoch_end_s)
    return {
        "game": game,
        "source": source,
        "label": label,
        "n_subjects": len(per_subject_rates),
        "tpr_correct": mean_of(r[0] for r in per_subject_rates),
        "tpr_incorrect": mean_of(r[1] for r in per_subject_rates),
        "epoch_end_ms": epoch_end_ms,
        "decode_ms": decode,
        "latency_ms": None if decode is None else epoch_end_ms + decode,
    }
