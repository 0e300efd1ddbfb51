"""Complete episodes as survival data: Kaplan-Meier medians, censoring, bootstrap intervals."""

from __future__ import annotations

import numpy as np

from rl.survival import (
    complete_episode_summary,
    kaplan_meier,
    km_median,
    km_median_interval,
    speed_up,
)


def test_without_censoring_the_median_is_the_first_episode_half_the_runs_completed_by():
    assert km_median([40, 10, 30, 20], [True] * 4) == 20
    assert km_median([10, 20, 30], [True] * 3) == 20


def test_censored_runs_count_as_still_running_not_as_completing_at_the_cap():
    times, flags = [10, 20, 100, 100], [True, True, False, False]
    event_times, survival = kaplan_meier(times, flags)
    assert list(event_times) == [10, 20]
    assert np.allclose(survival, [0.75, 0.5])
    assert km_median(times, flags) == 20
    # Averaging the censored runs in at the cap would say 57.5; dropping them, 15.
    assert km_median([10, 100, 100, 100], [True, False, False, False]) is None


def test_censoring_before_the_last_event_shrinks_the_risk_set():
    _, survival = kaplan_meier([5, 8, 10, 12], [True, False, True, True])
    assert np.allclose(survival, [0.75, 0.75 * 0.5, 0.0])


def test_bootstrap_interval_brackets_the_median_and_is_reproducible():
    rng = np.random.default_rng(0)
    times = rng.integers(80, 200, size=20).astype(float)
    flags = np.ones(20, bool)
    low, high = km_median_interval(times, flags)
    median = km_median(times, flags)
    assert low <= median <= high
    assert (low, high) == km_median_interval(times, flags)


def test_an_interval_that_reaches_past_the_cap_says_so():
    low, high = km_median_interval(
        [50, 60, 300, 300, 300, 70], [True, True, False, False, False, True]
    )
    assert high is None and low is not None


def test_summary_reports_completion_rate_and_the_completed_runs_mean():
    summary = complete_episode_summary([100, None, 120, 140], cap=300)
    assert summary["completion_rate"] == 0.75
    assert summary["median"] == 120
    assert summary["mean_completed"] == 120
    assert summary["n"] == 4 and summary["n_completed"] == 3
    assert speed_up(240.0, summary["median"]) == 2.0
    assert speed_up(None, 100.0) is None
