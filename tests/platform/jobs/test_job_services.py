"""Job records move through their life only forwards, whatever the queue delivers twice."""

import re
from datetime import timedelta

import pytest
from django.utils import timezone

from jobs.kinds import SettingsError
from jobs.models import Job
from jobs.services import (
    JobCancelled,
    job_cancel,
    job_claim,
    job_create,
    job_fail,
    job_mark_cancelled,
    job_reap_stale,
    job_report_progress,
    job_succeed,
)

pytestmark = pytest.mark.django_db


def test_a_new_job_is_queued_with_validated_settings_and_sent_after_commit(
    django_capture_on_commit_callbacks,
):
    with django_capture_on_commit_callbacks(execute=False) as callbacks:
        job = job_create(kind="diagnostic", settings={"steps": 3})
    assert job.status == "queued" and job.queue == "default"
    assert job.settings == {"steps": 3, "seconds_per_step": 0.1}
    assert len(callbacks) == 1  # the task is sent only once the row is committed


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"steps": 0}, "settings.steps must be an integer in [1, 100000], got 0"),
        ({"steps": "10"}, "settings.steps must be an integer"),
        ({"seconds_per_step": -1}, "settings.seconds_per_step must be a number"),
        ({"colour": "red"}, "unknown settings field(s): colour"),
    ],
)
def test_bad_settings_are_refused_with_the_field_named(settings, message):
    with pytest.raises(SettingsError, match=re.escape(message)):
        job_create(kind="diagnostic", settings=settings)
    assert Job.objects.count() == 0


def test_an_unknown_kind_is_refused():
    with pytest.raises(ValueError, match="unknown job kind 'mine'"):
        job_create(kind="mine", settings={})


def _job(**fields) -> Job:
    return Job.objects.create(kind="diagnostic", settings={"steps": 1}, **fields)


def test_claiming_runs_a_queued_job_once_and_never_a_finished_one():
    job = _job()
    claimed = job_claim(job_id=job.pk, task_id="t1", worker="host:1")
    assert claimed.status == "running" and claimed.attempts == 1 and claimed.worker == "host:1"
    job_succeed(job_id=job.pk, result={"n": 1})
    assert job_claim(job_id=job.pk, task_id="t1") is None


def test_a_redelivered_running_job_is_run_again_until_attempts_run_out():
    job = _job(max_attempts=2)
    job_claim(job_id=job.pk, task_id="t1")
    again = job_claim(job_id=job.pk, task_id="t1")  # worker lost, message redelivered
    assert again.attempts == 2
    assert job_claim(job_id=job.pk, task_id="t1") is None
    job.refresh_from_db()
    assert job.status == "failed" and "gave up after 2 attempts" in job.error


def test_results_are_written_once_even_if_two_deliveries_finish():
    job = _job()
    job_claim(job_id=job.pk, task_id="t1")
    job_succeed(job_id=job.pk, result={"first": True})
    job_succeed(job_id=job.pk, result={"second": True})
    job_fail(job_id=job.pk, error="late duplicate")
    job.refresh_from_db()
    assert job.status == "succeeded" and job.result == {"first": True} and job.error == ""


def test_progress_is_stored_clamped_with_a_bounded_log_tail():
    job = _job()
    job_claim(job_id=job.pk, task_id="t1")
    for i in range(500):
        job_report_progress(job_id=job.pk, fraction=1.5, message="fold", log=f"line {i:04d} " * 3)
    job.refresh_from_db()
    assert job.progress == 1.0 and job.message == "fold"
    assert len(job.log_tail) <= 4000 and job.log_tail.rstrip().endswith("line 0499")


def test_cancelling_a_queued_job_means_it_never_starts():
    job = _job()
    job_cancel(job=job)
    job.refresh_from_db()
    assert job.status == "cancelled"
    assert job_claim(job_id=job.pk, task_id="t1") is None


def test_a_running_job_stops_at_its_next_progress_report_after_cancel():
    job = _job()
    job_claim(job_id=job.pk, task_id="t1")
    job_cancel(job=job)
    with pytest.raises(JobCancelled):
        job_report_progress(job_id=job.pk, fraction=0.5)


def test_a_job_whose_worker_is_gone_is_queued_again_then_failed_once_out_of_attempts(
    redis_server,
):
    # No worker runs task "t" (none answers, or none lists it): the worker is gone.
    alive, lost = _job(), _job()
    for job in (alive, lost):
        job_claim(job_id=job.pk, task_id="t")
    Job.objects.filter(pk=lost.pk).update(heartbeat_at=timezone.now() - timedelta(hours=1))
    assert job_reap_stale() == 1
    lost.refresh_from_db()
    alive.refresh_from_db()
    assert alive.status == "running"
    assert lost.status == "queued" and lost.lost_at is not None and lost.attempts == 1
    assert re.search(
        r"worker \S* thought lost \(no beat since .*\): attempt 1 given up", lost.history
    )
    assert "queued again after attempt 1" in lost.message
    # The last attempt lost too: failed, with the reason.
    Job.objects.filter(pk=lost.pk).update(
        status="running", attempts=3, heartbeat_at=timezone.now() - timedelta(hours=1)
    )
    assert job_reap_stale() == 1
    lost.refresh_from_db()
    assert lost.status == "failed" and "gave up after 3 attempts" in lost.error
    assert "thought lost" in lost.error


def test_a_job_is_not_reaped_while_the_broker_cannot_be_asked(settings):
    # Nobody to ask (no Redis at this address): nobody is declared dead.
    settings.CELERY_BROKER_URL = "redis://127.0.0.1:9/0"
    from config.celery import app

    app.conf.broker_url = "redis://127.0.0.1:9/0"
    try:
        job = _job()
        job_claim(job_id=job.pk, task_id="t")
        Job.objects.filter(pk=job.pk).update(heartbeat_at=timezone.now() - timedelta(hours=1))
        assert job_reap_stale() == 0
        job.refresh_from_db()
        assert job.status == "running" and job.lost_at is None
    finally:
        app.conf.broker_url = settings.REDIS_URL


def test_the_demo_lab_job_stores_simulated_sessions_and_queues_decoding(settings, tmp_path):
    from jobs.tasks import run_job
    from recordings.models import Recording

    settings.MEDIA_ROOT = tmp_path / "media"
    job = job_create(
        kind="demo_lab", settings={"subjects": 1, "actions": 30, "subjectivity_subjects": 2}
    )
    run_job.run(job.pk)  # the task's body in this process
    job.refresh_from_db()
    assert job.status == "succeeded", job.error
    recordings = Recording.objects.filter(pk__in=job.result["recordings"]).order_by("game")
    assert [r.game for r in recordings] == ["catch", "maze", "wobble"]
    assert all(r.subject.code == "S01" and r.n_markers == 30 for r in recordings)
    cohort12 = Recording.objects.filter(pk__in=job.result["subjectivity_recordings"])
    assert sorted(cohort12.values_list("subject__code", "game")) == [
        ("c12-S01", "maze"),
        ("c12-S02", "maze"),
    ]
    queued = Job.objects.filter(pk__in=job.result["queued_jobs"].values())
    assert sorted(queued.values_list("kind", flat=True)) == ["subjectivity", "zeroshot"]
    assert queued.get(kind="zeroshot").settings["recordings"] == sorted(r.pk for r in recordings)
    assert queued.get(kind="subjectivity").settings["recordings"] == sorted(r.pk for r in cohort12)


def test_seed_demo_lab_queues_once():
    from django.core.management import call_command

    call_command("seed_demo_lab")
    call_command("seed_demo_lab")
    assert Job.objects.filter(kind="demo_lab").count() == 1


def test_a_fanned_out_job_is_alive_while_a_part_waits_in_the_queue(
    redis_server, django_capture_on_commit_callbacks
):
    old = timezone.now() - timedelta(hours=1)
    parent = Job.objects.create(kind="rl", settings={}, status="running", heartbeat_at=old)
    part = Job.objects.create(kind="rl_run", settings={}, parent=parent)  # queued, no beat
    assert job_reap_stale() == 0
    parent.refresh_from_db()
    assert parent.status == "running"
    # Once every part is finished and no gather came (lost with a broker), the gather is
    # sent again: the parent is never failed for a lost message.
    Job.objects.filter(pk=part.pk).update(status="succeeded")
    with django_capture_on_commit_callbacks(execute=False) as callbacks:
        assert job_reap_stale() == 0
    parent.refresh_from_db()
    assert parent.status == "running" and parent.heartbeat_at > old
    assert len(callbacks) == 1  # the gather's task, sent after the commit


def test_cancelling_a_fanned_out_job_cancels_its_parts_at_once():
    parent = Job.objects.create(kind="rl", settings={}, status="running")
    running = Job.objects.create(kind="rl_run", settings={}, parent=parent, status="running")
    queued = Job.objects.create(kind="rl_run", settings={}, parent=parent)
    done = Job.objects.create(kind="rl_run", settings={}, parent=parent, status="succeeded")
    job_cancel(job=parent)
    for job in (parent, running, queued, done):
        job.refresh_from_db()
    assert [parent.status, running.status, queued.status] == ["cancelled"] * 3
    assert running.error == "cancelled by staff" and "during attempt" in running.history
    assert queued.error == "cancelled before it started"
    assert done.status == "succeeded"  # a finished part keeps its result
    # The running part's result, arriving after the cancel, is not kept.
    job_succeed(job_id=running.pk, result={"late": True}, attempt=running.attempts)
    running.refresh_from_db()
    assert running.status == "cancelled" and running.result is None


def test_when_two_attempts_run_the_first_result_wins_and_the_other_is_ignored():
    job = _job()
    job_claim(job_id=job.pk, task_id="t1")  # attempt 1, then judged lost and queued again
    Job.objects.filter(pk=job.pk).update(status="queued", lost_at=timezone.now())
    Job.objects.filter(pk=job.pk).update(task_id="t2")
    second = job_claim(job_id=job.pk, task_id="t2")  # attempt 2 runs
    assert second.attempts == 2
    job_succeed(job_id=job.pk, result={"from": 2}, attempt=2)
    job_succeed(job_id=job.pk, result={"from": 1}, attempt=1)  # the thawed first attempt
    job.refresh_from_db()
    assert job.status == "succeeded" and job.result == {"from": 2}
    assert (
        "a result of attempt 1 arrived after the job had succeeded and is not kept" in job.history
    )


def test_an_attempt_stopped_after_another_finished_the_job_leaves_the_outcome_and_a_line():
    job = _job()
    job_claim(job_id=job.pk, task_id="t1")
    Job.objects.filter(pk=job.pk).update(status="queued", lost_at=timezone.now(), task_id="t2")
    job_claim(job_id=job.pk, task_id="t2")
    job_succeed(job_id=job.pk, result={"from": 2}, attempt=2)
    job_mark_cancelled(job_id=job.pk, attempt=1)  # the thawed first attempt told to stop
    job.refresh_from_db()
    assert job.status == "succeeded" and job.result == {"from": 2} and job.error == ""
    assert "attempt 1 stopped: the job had already succeeded" in job.history


def test_an_attempt_stopped_by_a_staff_cancel_adds_nothing_to_the_cancel_line():
    job = _job()
    job_claim(job_id=job.pk, task_id="t1")
    job.refresh_from_db()
    job_cancel(job=job)
    job.refresh_from_db()
    before = job.history
    assert job.status == "cancelled" and "during attempt 1" in before
    job_mark_cancelled(job_id=job.pk, attempt=1)  # the attempt sees the cancel and stops
    job.refresh_from_db()
    assert job.status == "cancelled" and job.history == before


def test_a_result_of_an_attempt_given_up_on_is_kept_while_another_waits():
    job = _job()
    job_claim(job_id=job.pk, task_id="t1")
    Job.objects.filter(pk=job.pk).update(
        status="queued", lost_at=timezone.now(), task_id="t2"
    )  # the reaper queued attempt 2; attempt 1 was only slow
    job_succeed(job_id=job.pk, result={"from": 1}, attempt=1)
    job.refresh_from_db()
    assert job.status == "succeeded" and job.result == {"from": 1}
    assert "result of attempt 1 arrived at" in job.history
    assert "the attempt queued again will not run" in job.history
    assert job_claim(job_id=job.pk, task_id="t2") is None  # attempt 2's message: nothing


def test_a_stray_copy_of_a_message_does_not_start_a_second_attempt_beside_a_live_one():
    job = _job()
    job_claim(job_id=job.pk, task_id="t1")
    assert job_claim(job_id=job.pk, task_id="t-old") is None  # attempt 1 beats: alive
    job.refresh_from_db()
    assert job.attempts == 1 and job.task_id == "t1"
