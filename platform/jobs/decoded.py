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


def figures_of(sessions, within: dict) -> dict:
    """:func:`eeg.figures.decoder_figures` of a ``within_game(..., keep_decisions=True)``
    result, which then loses the per-epoch decisions again (the job stores the figures'
    data, not one number per epoch)."""
    from eeg.figures import decoder_figures

    figures = decoder_figures(sessions, within)
    for games in within["per_subject"].values():
        for cell in games.values():
            cell.pop("decision", None)
            cell.pop("labels", None)
    return figures


COMPARED_SETTINGS_IGNORED = ("recordings", "seed")
"""Settings that do not make two decoder evaluations different rows of the manual-vs-ErrP
comparison (which sessions, the fold shuffle): the newest evaluation of a game, pace and
the other settings stands for the others."""


def comparison_key(figure: dict) -> tuple:
    """What tells manual-vs-ErrP rows apart: game, pace, source and the decoding settings."""
    import json

    settings = {
        k: v
        for k, v in (figure.get("settings") or {}).items()
        if k not in COMPARED_SETTINGS_IGNORED
    }
    return (
        figure.get("game"),
        figure.get("pace_s"),
        figure.get("source"),
        json.dumps(settings, sort_keys=True),
    )


def newest_per_setting(figures: list[dict]) -> list[dict]:
    """The first (newest, when ``figures`` are newest first) of each :func:`comparison_key`:
    not every decoder job ever run adds a row."""
    seen, kept = set(), []
    for figure in figures:
        key = comparison_key(figure)
        if key not in seen:
            seen.add(key)
            kept.append(figure)
    return kept


def pace_text(pace_s: float | None) -> str:
    """``"1.5 s pace"``, ``"0.75 s pace"``; ``"pace unknown"`` without one."""
    return "pace unknown" if pace_s is None else f"{pace_s:g} s pace"


def errp_figure(
    *,
    game: str,
    label: str,
    source: str,
    per_subject_rates: list[tuple[float, float]],
    epoch_end_s: float,
    decode_ms: list[float],
    pace_s: float | None = None,
    settings: dict | None = None,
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
    pace_s : float or None
        Time between the actions of the decoded sessions (:func:`eeg.figures.median_pace_s`).
    settings : dict or None
        The job's settings (what :func:`comparison_key` tells evaluations apart by).
    """

    decode = float(statistics.median(decode_ms)) if decode_ms else None
    epoch_end_ms = 1000.0 * float(epoch_end_s)
    return {
        "game": game,
        "source": source,
        "label": f"{game}, {pace_text(pace_s)}, {label}" if pace_s else f"{game}, {label}",
        "pace_s": pace_s,
        "settings": {
            k: v for k, v in (settings or {}).items() if k not in COMPARED_SETTINGS_IGNORED
        },
        "n_subjects": len(per_subject_rates),
        "tpr_correct": mean_of(r[0] for r in per_subject_rates),
        "tpr_incorrect": mean_of(r[1] for r in per_subject_rates),
        "epoch_end_ms": epoch_end_ms,
        "decode_ms": decode,
        "latency_ms": None if decode is None else epoch_end_ms + decode,
    }
