"""Episodes-to-complete as survival data: Kaplan-Meier medians with bootstrap intervals.

A run that has not completed by the episode cap is *censored* there: we know only that its
complete episode is later than the cap. Averaging it in at the cap (a lower bound) or dropping
it (a biased subset) both mislead; the Kaplan-Meier estimator uses exactly what is known. The
headline figure of every method is therefore the **Kaplan-Meier median** of its complete
episode, with a percentile-bootstrap 95 % interval (runs resampled with replacement), the
**completion rate** within the cap, and the mean of the completed runs only as a secondary
figure. A median or bound the data cannot give (more than half the runs censored) is None,
and shown as "> cap".

The median is **exact** at ``S = 1/2``: a Kaplan-Meier product that is 1/2 in exact
arithmetic can compute as 0.5000000000000001 in floating point, and ``S <= 0.5`` would then
move the median to the next completion. The point estimate is computed in rational
arithmetic (:class:`fractions.Fraction`); the bootstrap computes in floating point and
re-decides in rational arithmetic every resample whose product lies within
:data:`HALF_TOLERANCE` of 1/2 (the floating-point error of a product of k factors is below
``k`` ulps, far below that tolerance), so every resample's median is exact too.

Ratios of medians (speed-ups, query savings) carry a bootstrap interval
(:func:`median_ratio_interval`, :func:`query_saving_interval`), paired by seed when the two arms
share their seeds.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction
from typing import Any

import numpy as np

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 20_261_217
"""The bootstrap's own seed: the interval of the same runs is the same everywhere."""
HALF_TOLERANCE = 1e-9
"""Resamples whose floating-point survival lies within this of 1/2 at some event time are
re-decided in exact rational arithmetic."""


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


def _exact_first_below_half(events: np.ndarray, at_risk: np.ndarray) -> int | None:
    """Index of the first event time at which ``prod (1 - d_i / n_i) <= 1/2`` exactly, from
    integer event and risk-set counts (one resample or group); None if it never is."""
    s = Fraction(1)
    for i, (d, n) in enumerate(zip(events, at_risk, strict=True)):
        d, n = int(round(d)), int(round(n))
        if n > 0:
            s *= Fraction(n - d, n)
        if s <= Fraction(1, 2):
            return i
    return None


def km_median(times: Sequence[float], completed: Sequence[bool]) -> float | None:
    """The first episode at which the Kaplan-Meier share still incomplete is <= 1/2, decided
    in exact rational arithmetic; None when it never gets there (more than half the runs
    censored)."""
    t = np.asarray(times, dtype=float)
    e = np.asarray(completed, dtype=bool)
    if t.shape != e.shape:
        raise ValueError("times and completed must have the same length")
    event_times = np.unique(t[e])
    events = [int(np.sum((t == time) & e)) for time in event_times]
    at_risk = [int(np.sum(t >= time)) for time in event_times]
    i = _exact_first_below_half(np.asarray(events), np.asarray(at_risk))
    return None if i is None else float(event_times[i])


def _resample_medians(t: np.ndarray, e: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The exact Kaplan-Meier median of every resample, ``inf`` where it is undefined.

    Parameters
    ----------
    t, e : ndarray, shape (n,)
        Times and completion flags of the runs.
    counts : ndarray, shape (B, n)
        How many times each run is drawn in each of B resamples.
    """
    n_resamples = counts.shape[0]
    event_times = np.unique(t[e])
    if event_times.size == 0:
        return np.full(n_resamples, np.inf)
    # Kaplan-Meier of every resample at once: events and risk sets at each event time.
    events = counts @ ((t[:, None] == event_times[None, :]) & e[:, None]).astype(float)
    at_risk = counts @ (t[:, None] >= event_times[None, :]).astype(float)
    factor = np.where(at_risk > 0, 1.0 - events / np.maximum(at_risk, 1.0), 1.0)
    survival = np.cumprod(factor, axis=1)
    below = survival <= 0.5
    medians = np.where(below.any(axis=1), event_times[below.argmax(axis=1)], np.inf)
    for b in np.flatnonzero(np.any(np.abs(survival - 0.5) < HALF_TOLERANCE, axis=1)):
        i = _exact_first_below_half(events[b], at_risk[b])
        medians[b] = np.inf if i is None else event_times[i]
    return medians


def _draw_counts(rng: np.random.Generator, n: int, n_resamples: int) -> np.ndarray:
    """Counts of each of ``n`` items in ``n_resamples`` draws of ``n`` with replacement."""
    picks = rng.integers(n, size=(n_resamples, n))  # one resample per row
    counts = np.zeros((n_resamples, n))
    np.add.at(counts, (np.arange(n_resamples)[:, None], picks), 1.0)
    return counts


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
    if t.size == 0 or not e.any():
        return None, None
    rng = np.random.default_rng(seed)
    medians = _resample_medians(t, e, _draw_counts(rng, t.size, n_resamples))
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


def _arm_counts(
    rng: np.random.Generator,
    n_resamples: int,
    sizes: tuple[int, int],
    seeds: tuple[Sequence[int] | None, Sequence[int] | None],
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Resample counts of two arms' runs, ``(B, n_a)`` and ``(B, n_b)``, and whether they are
    paired: when both arms' seed sets are given and equal, seeds are resampled jointly (a
    drawn seed brings every run of that seed in both arms); otherwise each arm's runs are
    resampled independently."""
    seeds_a, seeds_b = seeds
    if seeds_a is not None and seeds_b is not None and set(seeds_a) == set(seeds_b):
        unique = sorted(set(seeds_a))
        where = {s: i for i, s in enumerate(unique)}
        drawn = _draw_counts(rng, len(unique), n_resamples)
        a = drawn[:, [where[s] for s in seeds_a]]
        b = drawn[:, [where[s] for s in seeds_b]]
        return a, b, True
    return _draw_counts(rng, sizes[0], n_resamples), _draw_counts(rng, sizes[1], n_resamples), False


def _interval(
    point: float | None, values: np.ndarray, level: float, paired: bool, n_resamples: int
) -> dict[str, float | bool | int | None]:
    values = values[~np.isnan(values)]
    low = high = None
    if values.size:
        alpha = (1.0 - level) / 2.0
        lo, hi = np.quantile(values, [alpha, 1.0 - alpha], method="lower")
        low = None if np.isinf(lo) else float(lo)
        high = None if np.isinf(hi) else float(hi)
    return {
        "median": point,
        "low": low,
        "high": high,
        "level": level,
        "paired": paired,
        "n_resamples": n_resamples,
    }


def median_ratio_interval(
    numerator: tuple[Sequence[float], Sequence[bool]],
    denominator: tuple[Sequence[float], Sequence[bool]],
    numerator_seeds: Sequence[int] | None = None,
    denominator_seeds: Sequence[int] | None = None,
    level: float = 0.95,
    n_resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> dict[str, float | bool | int | None]:
    """The ratio of two arms' Kaplan-Meier medians with a percentile-bootstrap interval.

    A speed-up over no feedback is ``median(no feedback) / median(method)``: the no-feedback
    arm is the numerator.

    Parameters
    ----------
    numerator, denominator : tuple of (times, completed)
        Each arm's complete (or censoring) episodes and completion flags.
    numerator_seeds, denominator_seeds : sequence of int, optional
        Each run's RL seed. When both are given and the arms' seed sets are equal, the
        bootstrap resamples *seeds* jointly (paired: a seed's runs in both arms move
        together; a method run on 5 subjects has 5 runs per seed); otherwise each arm's runs
        are resampled independently.
    level : float
    n_resamples : int
    seed : int
        The bootstrap's seed (the same runs give the same interval).

    Returns
    -------
    interval : dict
        ``median`` (the ratio of the two medians; None when either is undefined), ``low`` and
        ``high`` (percentiles of the resampled ratios: a resample whose denominator median is
        undefined gives 0, one whose numerator median is undefined gives infinity, a bound
        there is None, both undefined is left out), ``level``, ``paired``, ``n_resamples``.
    """
    (ta, ea), (tb, eb) = numerator, denominator
    ta, tb = np.asarray(ta, dtype=float), np.asarray(tb, dtype=float)
    ea, eb = np.asarray(ea, dtype=bool), np.asarray(eb, dtype=bool)
    rng = np.random.default_rng(seed)
    ca, cb, paired = _arm_counts(
        rng, n_resamples, (ta.size, tb.size), (numerator_seeds, denominator_seeds)
    )
    ma, mb = _resample_medians(ta, ea, ca), _resample_medians(tb, eb, cb)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratios = np.where(np.isinf(mb), np.where(np.isinf(ma), np.nan, 0.0), ma / mb)
    point = speed_up(km_median(ta, ea), km_median(tb, eb))
    return _interval(point, ratios, level, paired, n_resamples)


def query_saving_interval(
    method_queries: Sequence[float],
    full_access_queries: Sequence[float],
    method_seeds: Sequence[int] | None = None,
    full_access_seeds: Sequence[int] | None = None,
    level: float = 0.95,
    n_resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> dict[str, float | bool | int | None]:
    """``1 - mean(method queries) / mean(full-access queries)`` with a bootstrap interval,
    paired by seed as in :func:`median_ratio_interval`. ``median`` is the point estimate
    (the ratio of the means), so that every ratio has the same keys."""
    qa = np.asarray(method_queries, dtype=float)
    qb = np.asarray(full_access_queries, dtype=float)
    if qa.size == 0 or qb.size == 0 or qb.sum() <= 0:
        return _interval(None, np.empty(0), level, False, n_resamples)
    rng = np.random.default_rng(seed)
    ca, cb, paired = _arm_counts(
        rng, n_resamples, (qa.size, qb.size), (method_seeds, full_access_seeds)
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_a = (ca @ qa) / ca.sum(axis=1)
        mean_b = (cb @ qb) / cb.sum(axis=1)
        savings = 1.0 - mean_a / mean_b
    point = float(1.0 - qa.mean() / qb.mean())
    return _interval(point, savings, level, paired, n_resamples)


def format_ratio(interval: dict[str, Any] | None, unit: str = "x", scale: float = 1.0) -> str:
    """``"1.90x [1.61, 2.46]"`` (``unit="%"``, ``scale=100``: ``"72.8 % [70.1, 75.0]"``); an
    undefined figure is "n/a", an unbounded bound "inf"."""
    if not interval or interval.get("median") is None:
        return "n/a"

    def num(v: float | None, digits: int) -> str:
        return "inf" if v is None else f"{v * scale:.{digits}f}"

    if unit == "%":
        return (
            f"{num(interval['median'], 1)} % [{num(interval['low'], 1)}, "
            f"{num(interval['high'], 1)}]"
        )
    return f"{num(interval['median'], 2)}x [{num(interval['low'], 2)}, {num(interval['high'], 2)}]"
