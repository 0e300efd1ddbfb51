"""The ErrP rows of the manual-vs-ErrP comparison: each says its game and pace, and only the
newest evaluation of a game, pace and decoder settings is a row (not every job ever run)."""

from datetime import timedelta

import pytest
from django.utils import timezone

from eeg.labelling import errp_figure
from jobs.models import Job

pytestmark = pytest.mark.django_db


def _job(minutes_ago: int, *, pace_s=1.5, n_splits=10, game="maze", recordings=(1, 2)) -> Job:
    figure = errp_figure(
        game=game, label=f"decoder job, {n_splits}-fold CV, 2 subjects (simulated cohort)",
        source="simulated cohort", per_subject_rates=[(0.9, 0.7), (0.8, 0.6)],
        epoch_end_s=0.8, decode_ms=[2.0], pace_s=pace_s,
        settings={"recordings": list(recordings), "n_splits": n_splits, "seed": minutes_ago},
    )  # fmt: skip
    return Job.objects.create(
        kind="decoder", status="succeeded", settings={"recordings": list(recordings)},
        result={"errp_figures": [figure]},
        finished_at=timezone.now() - timedelta(minutes=minutes_ago),
    )  # fmt: skip


def test_rows_name_game_and_pace_and_repeats_of_one_evaluation_are_one_row():
    from studies.selectors import errp_decoding_figures

    newest = _job(1, recordings=(5, 6))  # the same evaluation on other sessions, newer
    _job(5)  # ... and an older one: no row
    other_folds = _job(9, n_splits=5)
    slower = _job(12, pace_s=3.0)
    _job(3, game="catch")  # another game: not on the Maze page
    rows = errp_decoding_figures(game="maze")
    assert [r["job"] for r in rows] == [newest.pk, other_folds.pk, slower.pk]
    assert rows[0]["label"].startswith("ErrP, maze, 1.5 s pace, decoder job, 10-fold CV")
    assert "maze, 3 s pace" in rows[2]["label"]
    assert rows[0]["tpr_correct"] == pytest.approx(0.85)
