"""Job progress is honest: it never goes back within an attempt, says so when a job starts
again, gives no estimate before it has measured something, estimates from the recent rate
(a job's phases run at different speeds), and a finished job says it is done."""

from datetime import timedelta

import pytest
from django.utils import timezone

from jobs.models import Job
from jobs.services import job_claim, job_create, job_report_progress, job_succeed
from jobs.tasks import Progress

pytestmark = pytest.mark.django_db


def _running(**settings) -> Job:
    job = job_create(kind="diagnostic", settings=settings or {"steps": 2})
    return job_claim(job_id=job.pk, task_id="t-1", worker="host:1")


def test_progress_never_goes_back_within_an_attempt():
    job = _running()
    job_report_progress(job_id=job.pk, fraction=0.5, message="half")
    job_report_progress(job_id=job.pk, fraction=0.3, message="a phase restarting its count")
    job.refresh_from_db()
    assert job.progress == 0.5 and job.message == "a phase restarting its count"


def test_a_job_started_again_after_its_worker_was_lost_says_so_and_starts_from_zero():
    job = _running()
    job_report_progress(job_id=job.pk, fraction=0.7)
    # The redelivery of the same message (late acks: its worker died mid-task).
    again = job_claim(job_id=job.pk, task_id="t-1", worker="host:2")
    assert again.attempts == 2 and again.progress == 0.0 and again.eta_seconds is None
    assert again.message == "started again (attempt 2): its worker was lost"


def test_a_finished_job_says_done_with_no_time_left():
    job = _running()
    job_report_progress(job_id=job.pk, fraction=0.9, message="step 9/10", eta_seconds=3.0)
    job = job_succeed(job_id=job.pk, result={"ok": True})
    assert (job.status, job.progress, job.message, job.eta_seconds) == (
        "succeeded",
        1.0,
        "done",
        None,
    )


def test_no_estimate_before_something_is_measured_then_the_recent_rate():
    progress = Progress(job_id=0)
    start = progress.started
    assert progress.eta(start + 0.5, 0.01) is None  # 1 %: a guess, not a measure
    assert progress.eta(start + 1.0, 0.20) is None  # fast loading, but only 1 s in
    # Then a slow phase: 0.20 -> 0.30 over 60 s. The whole run's rate (0.3 in 61 s) would say
    # 142 s; the recent rate says 420 s, which is what the rest of the phase takes.
    for second in range(2, 62):
        eta = progress.eta(start + second, 0.20 + 0.1 * (second - 1) / 60)
    assert eta == pytest.approx(0.7 * 60 / 0.1, rel=0.05)


def test_a_fanned_out_job_estimates_from_its_parts():
    parent = _running()
    Job.objects.filter(pk=parent.pk).update(started_at=timezone.now() - timedelta(seconds=100))
    parts = [
        Job.objects.create(kind="rl_run", settings={}, parent=parent, status="running")
        for _ in range(2)
    ]
    for part in parts:
        job_report_progress(job_id=part.pk, fraction=0.5)
    parent.refresh_from_db()
    assert parent.progress == pytest.approx(0.5)
    assert parent.eta_seconds == pytest.approx(100, rel=0.05)  # as long again at this rate
    assert parent.message == "0/2 parts done"
