"""Shared fixtures of the EEG tests: small simulated sessions, cached per test session."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parents[1] / "data"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return DATA


@pytest.fixture(scope="session")
def subjects():
    from eeg.simulate import cohort

    return cohort()


@pytest.fixture(scope="session")
def maze_saps():
    from games.observed_agent import observation_session

    return observation_session("maze", n_actions=40, seed=11)


@pytest.fixture(scope="session")
def small_raw(subjects, maze_saps):
    """40 Maze SAPs (about 70 s) of subject S01 on the Cyton+Daisy montage."""
    from eeg.simulate import simulate_recording

    return simulate_recording(subjects[0], maze_saps, seed=5)


@pytest.fixture(scope="session")
def sessions(subjects):
    """EpochSets of 2 subjects x 2 games, 240 actions each (for decoding tests)."""
    from eeg.preprocessing import epochs_from_raw
    from eeg.simulate import simulate_session

    out = {}
    for s in subjects[:2]:
        for i, game in enumerate(("maze", "catch")):
            raw = simulate_session(s, game, 240, seed=100 + i)
            out.setdefault(s.subject_id, {})[game] = epochs_from_raw(raw)
    return out


@pytest.fixture(scope="session", autouse=True)
def _single_threaded_blas():
    """The decoder works on many tiny matrices: BLAS threads only cost (4x on 2 shared cores)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield


@pytest.fixture(autouse=True)
def _quiet_warnings():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="pkg_resources is deprecated")
        yield


def rng(seed=0):
    return np.random.default_rng(seed)
