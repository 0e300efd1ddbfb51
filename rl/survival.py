"""Episodes-to-complete as survival data: Kaplan-Meier medians with bootstrap intervals.

A run that has not completed by the episode cap is *censored* there: we know only that its
complete episode is later than the cap. Averaging it in at the cap (a lower bound) or dropping
it (a biased subset) both mislead; the Kaplan-Meier estimator uses exactly what is known. The
headline figure of every method is therefore the **Kaplan-Meier median** of its complete
episode, with a percentile-bootstrap 95 % interval (runs resampled with replacement), the
**completion rate** within the cap, and the mean of the completed runs only as a secondary
figure. A median or bound the data cannot give (more than half the runs censored) is None,
and shown as "> cap".
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 20_261_217
"""The bootstrap's own seed: the interval of the same runs is the same everywhere."""


def kaplan_meier(
    times: Sequence[float], completed: Sequence[bool]
) -> tuple[np.ndarray, np.ndarray]:
    """The Kaplan-Meier survival curve of "not complete yet".

    Parameters
    ----------
    times : sequence of float, shape (n,)
        Complete episode of each run, or the episode it was censored at.
    completed : sequence of bool, shape (n,)
        True for an observed completion, False for a censored run.

    Returns
    -------
    event_times : ndarray, shape (k,)
        The distinct completion episodes, ascending.
    survival : ndarray, shape (k,)
        ``S(t)``, the estimated share of runs not complete after each of them.
    """
    t = np.asarray(times, dtype=float)
    e = np.asarray(completed, dtype=bool)
    if t.shape != e.shape:
        raise ValueError("times and completed must have the same length")
    event_times = np.unique(t[e])
    survival = np.empty(len(event_times))
    s = 1.0
    for i, time in enumerate(event_times):
        at_risk = np.sum(t >= time)
        events = np.sum((t == time) & e)
        s *= 1.0 - events / at_risk
        survival[i] = s
    return event_times, survival


def km_median(times: Sequence[float], completed: Sequence[bool]) -> float | None:
    """The first episode at which the Kaplan-Meier share still incomplete is <= 0.5; None when
    it never gets there (more than half the runs censored)."""
    event_times, survival = kaplan_meier(times, completed)
    below = np.flatnonzero(survival <= 0.5)
    return float(event_times[below[0]]) if below.size else None


def km_median_interval(
    times: Sequence[float],
    completed: Sequence[bool],
    level: float = 0.95,
    n_resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float | None, float | None]:
    """Percentile-bootstrap interval of :func:`km_median` (runs resampled with replacement).

    A resample whose median is undefined counts as above every finite one; a bound that falls
    there is None ("beyond the cap")."""
    t = np.asarray(times, dtype=float)
    e = np.asarray(completed, dtype=bool)
    if t.size == 0:
        return None, None
    rng = np.random.default_rng(seed)
    picks = rng.integers(t.size, size=(n_resamples, t.size))  # one resample per row
    counts = np.zeros((n_resamples, t.size))
    np.add.at(counts, (np.arange(n_resamples)[:, None], picks), 1.0)
    # Kaplan-Meier of every resample at once: events and risk sets at each event time.
    event_times = np.unique(t[e])
    if event_times.size == 0:
        return None, None
    events = counts @ ((t[:, None] == event_times[None, :]) & e[:, None]).astype(float)
    at_risk = counts @ (t[:, None] >= event_times[None, :]).astype(float)
    factor = np.where(at_risk > 0, 1.0 - events / np.maximum(at_risk, 1.0), 1.0)
    survival = np.cumprod(factor, axis=1)
    below = survival <= 0.5
    medians = np.where(below.any(axis=1), event_times[below.argmax(axis=1)], np.inf)
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(medians, [alpha, 1.0 - alpha], method="lower")
    return (None if np.isinf(lo) else float(lo)), (None if np.isinf(hi) else float(hi))


def complete_episode_summary(
    complete: Sequence[int | None], cap: int, level: float = 0.95
) -> dict[str, float | int | None]:
    """Every figure of a method's complete episode, from its runs.

    Parameters
    ----------
    complete : sequence of int or None
        Each run's complete episode; None for a run censored at ``cap``.
    cap : int
        The episode cap.

    Returns
    -------
    summary : dict
        ``median`` (Kaplan-Meier), ``median_low`` / ``median_high`` (bootstrap interval),
        ``completion_rate``, ``n_completed``, ``n``, ``mean_completed`` / ``std_completed``
        (population std) of the completed runs, ``cap``.
    """
    done = np.asarray([c for c in complete if c is not None], dtype=float)
    times = [float(c) if c is not None else float(cap) for c in complete]
    flags = [c is not None for c in complete]
    median = km_median(times, flags) if complete else None
    low, high = km_median_interval(times, flags, level) if complete else (None, None)
    return {
        "median": median,
        "median_low": low,
        "median_high": high,
        "level": level,
        "completion_rate": (len(done) / len(complete)) if complete else None,
        "n_completed": int(len(done)),
        "n": len(complete),
        "mean_completed": float(done.mean()) if done.size else None,
        "std_completed": float(done.std()) if done.size else None,
        "cap": int(cap),
    }


def speed_up(baseline_median: float | None, method_median: float | None) -> float | None:
    """``baseline / method`` of two Kaplan-Meier medians; None when either is undefined."""
    if baseline_median is None or method_median is None or method_median <= 0:
        return None
    return baseline_median / method_median
