"""The MOABB adapter, offline on MOABB's FakeDataset (skipped when MOABB is absent)."""

from __future__ import annotations

import pytest

moabb = pytest.importorskip("moabb")


def test_evaluate_on_fake_dataset():
    from moabb.datasets.fake import FakeDataset

    from eeg.moabb_adapter import evaluate_on_moabb, moabb_pipelines

    fake = FakeDataset(
        event_list=["Target", "NonTarget"], paradigm="p300", n_subjects=1, n_sessions=1, n_runs=1,
        duration=40, seed=3, channels=("Fz", "Cz", "Pz", "C3", "C4", "F3", "F4", "Oz"),
    )  # fmt: skip
    res = evaluate_on_moabb(fake)
    assert set(res["pipeline"]) == set(moabb_pipelines())
    assert res["score"].between(0, 1).all() and (res["time"] > 0).all()


def test_unknown_dataset_name():
    from eeg.moabb_adapter import evaluate_on_moabb

    with pytest.raises(ValueError, match="no dataset 'NoSuch'"):
        evaluate_on_moabb("NoSuch")
