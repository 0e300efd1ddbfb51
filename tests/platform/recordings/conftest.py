"""Session files for the recordings tests, simulated once per test run."""

import pytest


@pytest.fixture(scope="session")
def maze_fif(tmp_path_factory):
    """A short simulated Maze session of subject S01, saved as FIF by MNE."""
    from eeg.simulate import cohort, simulate_session

    raw = simulate_session(cohort(5)[0], "maze", 24, seed=3, pause=2.0)
    path = tmp_path_factory.mktemp("sessions") / "S01_maze_raw.fif"
    raw.save(path, verbose="error")
    return path


@pytest.fixture(scope="session")
def maze_raw(maze_fif):
    import mne

    return mne.io.read_raw_fif(maze_fif, preload=True, verbose="error")


@pytest.fixture(autouse=True)
def media_root(tmp_path, settings):
    """Each test stores into its own media folder: files outlive the rolled-back database."""
    settings.MEDIA_ROOT = tmp_path / "media"
    return settings.MEDIA_ROOT
