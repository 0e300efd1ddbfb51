"""The Kaplan-Meier median is exact at S = 1/2; ratios of medians carry paired intervals."""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from rl.survival import (
    BOOTSTRAP_SEED,
    format_ratio,
    km_median,
    km_median_interval,
    median_ratio_interval,
    query_saving_interval,
)


def exact_median(times, flags):
    """Reference: Kaplan-Meier in rational arithmetic, written independently of rl.survival."""
    pairs = list(zip(times, flags, strict=True))
    s = Fraction(1)
    for time in sorted({t for t, f in pairs if f}):
        at_risk = sum(1 for t, _ in pairs if t >= time)
        events = sum(1 for t, f in pairs if t == time and f)
        s *= Fraction(at_risk - events, at_risk)
        if s <= Fraction(1, 2):
            return float(time)
    return None


def float_median(times, flags):
    """The old floating-point rule (``survival <= 0.5`` without tolerance)."""
    s = 1.0
    for time in sorted({t for t, f in zip(times, flags, strict=True) if f}):
        at_risk = sum(1 for t in times if t >= time)
        events = sum(1 for t, f in zip(times, flags, strict=True) if t == time and f)
        s *= 1.0 - events / at_risk
        if s <= 0.5:
            return float(time)
    return None


def random_group(rng):
    n = int(rng.integers(6, 21))
    times = rng.integers(40, 70, size=n).astype(float)  # narrow range: many ties
    flags = rng.random(n) > 0.25  # about a quarter censored
    return times, flags


def test_median_equals_exact_fractions_on_thousands_of_random_groups_with_ties_and_censoring():
    rng = np.random.default_rng(0)
    float_wrong = 0
    for _ in range(4000):
        times, flags = random_group(rng)
        exact = exact_median(list(times), list(flags))
        assert km_median(times, flags) == exact
        float_wrong += float_median(list(times), list(flags)) != exact
    # The groups exercise the case: the floating-point rule gets a few percent of them wrong.
    assert float_wrong > 20


def test_a_product_of_exactly_one_half_stops_at_that_completion():
    # S(5) = 8/10 * 7/8 * 5/7 = 1/2 exactly; in floating point the product is above 0.5.
    times = [1, 1, 2, 5, 5, 7, 7, 7, 8, 8]
    flags = [True, True, True, True, True, False, False, True, False, True]
    assert float_median(times, flags) == 7
    assert km_median(times, flags) == 5


def test_every_bootstrap_resample_median_is_exact():
    rng = np.random.default_rng(1)
    n_resamples = 60
    for _ in range(150):
        times, flags = random_group(rng)
        if not flags.any():
            continue
        draw = np.random.default_rng(BOOTSTRAP_SEED).integers(
            times.size, size=(n_resamples, times.size)
        )
        medians = []
        for row in draw:
            m = exact_median(list(times[row]), list(flags[row]))
            medians.append(np.inf if m is None else m)
        lo, hi = np.quantile(medians, [0.025, 0.975], method="lower")
        expected = (None if np.isinf(lo) else lo, None if np.isinf(hi) else hi)
        assert km_median_interval(times, flags, n_resamples=n_resamples) == expected


def test_speedup_interval_pairs_seeds_and_is_deterministic():
    rng = np.random.default_rng(2)
    seeds = list(range(10))
    nf = rng.integers(100, 160, size=10).astype(float)
    # A method on 5 subjects: 5 runs per seed, each about twice as fast as no feedback.
    method_seeds = seeds * 5
    method = np.concatenate([nf / 2 + rng.integers(-5, 6, size=10) for _ in range(5)])
    one = median_ratio_interval(
        (nf, np.ones(10, bool)), (method, np.ones(50, bool)), seeds, method_seeds
    )
    two = median_ratio_interval(
        (nf, np.ones(10, bool)), (method, np.ones(50, bool)), seeds, method_seeds
    )
    assert one == two
    assert one["paired"]
    assert one["median"] == km_median(nf, [True] * 10) / km_median(method, [True] * 50)
    assert one["low"] <= one["median"] <= one["high"]
    unpaired = median_ratio_interval((nf, np.ones(10, bool)), (method, np.ones(50, bool)))
    assert not unpaired["paired"]
    # The method's runs move with their seed's no-feedback run: pairing narrows the interval.
    assert one["high"] - one["low"] < unpaired["high"] - unpaired["low"]
    other = median_ratio_interval(
        (nf, np.ones(10, bool)), (method, np.ones(50, bool)), seeds, method_seeds, seed=7
    )
    assert other != one  # the bootstrap's seed is what fixes the interval


def test_a_method_beyond_the_cap_gives_a_zero_low_and_no_feedback_beyond_it_no_high():
    times = [50.0, 60.0, 1000.0, 1000.0, 1000.0]
    flags = [True, True, False, False, False]
    r = median_ratio_interval(([100.0] * 5, [True] * 5), (times, flags))
    assert r["median"] is None and r["low"] == 0.0
    r = median_ratio_interval((times, flags), ([100.0] * 5, [True] * 5))
    assert r["median"] is None and r["high"] is None


def test_query_saving_interval_and_format():
    saved = query_saving_interval(
        [200.0, 220.0, 180.0], [1000.0, 1100.0, 900.0], [0, 1, 2], [0, 1, 2]
    )
    assert saved["paired"] and abs(saved["median"] - 0.8) < 1e-12
    assert saved["low"] <= 0.8 <= saved["high"]
    assert format_ratio({"median": 1.9, "low": 1.614, "high": 2.456}) == "1.90x [1.61, 2.46]"
    assert format_ratio({"median": 1.9, "low": 1.6, "high": None}) == "1.90x [1.60, inf]"
    assert format_ratio(saved, unit="%", scale=100).startswith("80.0 % [")
    assert format_ratio(None) == "n/a"
