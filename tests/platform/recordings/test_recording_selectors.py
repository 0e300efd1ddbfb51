"""The reads other apps make of the recordings (``recordings.selectors``): what each answers,
in one query (the jobs app and the request-body check read recordings and rigs only here)."""

import pytest

from recordings.models import Recording, Rig, Subject
from recordings.selectors import (
    any_recording_not_of_rig,
    dataset_task_recordings,
    is_active_rig_token,
    recording_games_and_subjects,
    recording_signal_facts,
    recording_subjects_and_tasks,
    recordings_by_subject_and_task,
    recordings_exist,
)
from recordings.services import rig_create_token

pytestmark = pytest.mark.django_db


def _recording(subject: str, *, game: str = "maze", task: str = "", rig=None, **fields):
    """A stored recording's row (no file: these reads open none)."""
    subject_row, _ = Subject.objects.get_or_create(code=subject)
    name = f"{subject}-{game or task}-{Recording.objects.count()}"
    values = dict(
        rig=rig, subject=subject_row, game=game, task=task, file_format="fif",
        original_name=f"{name}.fif", original=f"{name}.fif", normalised=f"{name}-n.fif",
        size_bytes=1, sha256=name.ljust(64, "0"), sfreq=125.0, n_channels=16,
        duration_s=60.0, n_markers=50, error_fraction=0.2,
    )  # fmt: skip
    values.update(fields)
    return Recording.objects.create(**values)


def test_an_active_rigs_token_is_one_and_a_retired_or_unknown_one_is_not(
    django_assert_num_queries,
):
    rig, token = rig_create_token(name="bench-1")
    retired, retired_token = rig_create_token(name="bench-0")
    retired.active = False
    retired.save()
    with django_assert_num_queries(1):
        assert is_active_rig_token(token=token)
    assert not is_active_rig_token(token=retired_token)
    assert not is_active_rig_token(token=token + "x")
    rig.refresh_from_db()
    assert rig.last_used_at is None, "a read: the check records no use"


def test_recordings_exist_once_one_is_stored(django_assert_num_queries):
    with django_assert_num_queries(1):
        assert not recordings_exist()
    _recording("S01")
    assert recordings_exist()


def test_any_recording_not_of_rig_counts_other_rigs_and_staff_uploads():
    rig = Rig.objects.create(name="bench-1", token_hash="1" * 64)
    other = Rig.objects.create(name="bench-2", token_hash="2" * 64)
    own = _recording("S01", rig=rig).pk
    theirs = _recording("S02", rig=other).pk
    staff_upload = _recording("S03", rig=None).pk
    assert not any_recording_not_of_rig([own], rig=rig)
    assert not any_recording_not_of_rig([own, 99999], rig=rig), "a missing id is nothing"
    assert any_recording_not_of_rig([own, theirs], rig=rig)
    assert any_recording_not_of_rig([own, staff_upload], rig=rig)


def test_signal_facts_are_of_the_asked_recordings_in_id_order(django_assert_num_queries):
    first = _recording("S01", channel_names=["Fz", "Cz"])
    second = _recording("S02", sfreq=250.0, channel_names=["Cz"])
    _recording("S03")
    with django_assert_num_queries(1):
        rows = list(recording_signal_facts([second.pk, first.pk]))
    assert [(r.pk, r.sfreq, r.channel_names, r.original_name) for r in rows] == [
        (first.pk, 125.0, ["Fz", "Cz"], first.original_name),
        (second.pk, 250.0, ["Cz"], second.original_name),
    ]


def test_games_and_subjects_and_the_dataset_tasks_among_the_asked_recordings(
    django_assert_num_queries,
):
    maze = _recording("S01", game="maze").pk
    catch = _recording("S02", game="catch").pk
    dataset = _recording("S03", game="", task="ErrP-BCI").pk
    unnamed = _recording("S04", game="", task="").pk
    _recording("S05", game="", task="other-dataset")  # not asked for
    asked = [maze, catch, dataset, unnamed]
    with django_assert_num_queries(1):
        pairs = recording_games_and_subjects(asked)
    assert sorted(pairs) == [("", "S03"), ("", "S04"), ("catch", "S02"), ("maze", "S01")]
    with django_assert_num_queries(1):
        tasks = dataset_task_recordings(asked)
    assert sorted(tasks) == [(dataset, "ErrP-BCI"), (unnamed, "")], "games left out"


def test_recordings_to_load_are_ordered_by_subject_game_task_and_id_with_their_subjects(
    django_assert_num_queries,
):
    b_maze = _recording("S02", game="maze").pk
    a_maze_2 = _recording("S01", game="maze").pk
    a_catch = _recording("S01", game="catch").pk
    a_maze_1 = _recording("S01", game="maze").pk
    _recording("S03")  # not asked for
    with django_assert_num_queries(1):
        rows = recordings_by_subject_and_task([b_maze, a_maze_2, a_catch, a_maze_1])
        codes = [r.subject.code for r in rows]  # loaded with the rows: no query each
    assert [r.pk for r in rows] == [a_catch, a_maze_2, a_maze_1, b_maze]
    assert codes == ["S01", "S01", "S01", "S02"]


def test_subjects_and_tasks_of_every_recording_and_of_the_games_only(django_assert_num_queries):
    maze = _recording("S01", game="maze").pk
    dataset = _recording("S02", game="", task="ErrP-BCI").pk
    catch = _recording("S03", game="catch").pk
    with django_assert_num_queries(1):
        every = recording_subjects_and_tasks()
    assert every == [
        (maze, "S01", "maze", ""),
        (dataset, "S02", "", "ErrP-BCI"),
        (catch, "S03", "catch", ""),
    ]
    assert recording_subjects_and_tasks(games_only=True) == [
        (maze, "S01", "maze", ""),
        (catch, "S03", "catch", ""),
    ]
