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


def test_the_last_report_of_a_phase_is_written_before_the_next_phase_begins():
    job = _running()
    progress = Progress(job.pk, every=60.0, attempt=job.attempts)  # throttle everything
    progress(0.05, "loaded recording 1/3")  # the first report is written
    progress(0.10, "loaded recording 2/3")  # held back by the throttle
    progress(0.15, "loaded recording 3/3")  # held back, replacing the one before
    job.refresh_from_db()
    assert job.message == "loaded recording 1/3"
    # The next phase starts lower (its own count): the held report is written first, so
    # the stored fraction keeps the loading phase's end.
    progress(0.12, "cross-validation: fold 1/150 (S01 maze fold 1/10)")
    job.refresh_from_db()
    assert job.progress == pytest.approx(0.15)
    assert job.message.startswith("cross-validation: fold 1/150")


def test_a_held_back_report_is_written_by_flush_at_the_end():
    job = _running()
    progress = Progress(job.pk, every=60.0, attempt=job.attempts)
    progress(0.5, "fold 5/10")
    progress(0.9, "fold 9/10")  # held back
    job.refresh_from_db()
    assert job.message == "fold 5/10"
    progress.flush()
    job.refresh_from_db()
    assert job.message == "fold 9/10" and job.progress == pytest.approx(0.9)


def test_the_time_left_comes_from_the_current_phase_only():
    progress = Progress(job_id=0)
    start = progress.started
    for second in range(0, 20):  # loading: fast, 2 % a second
        progress.eta(start + second, 0.02 * second, "loaded recording")
    # Cross-validation begins: no guess from loading's rate until this phase shows its own.
    assert progress.eta(start + 20, 0.40, "cross-validation: fold") is None
    assert progress.eta(start + 21, 0.401, "cross-validation: fold") is None
    eta = progress.eta(start + 120, 0.45, "cross-validation: fold")
    # 0.049 in the last 99 s of this phase: 18 minutes left, where loading's rate says 27 s.
    assert eta == pytest.approx(0.55 * 99 / 0.049, rel=0.01)


def test_the_progress_callable_stops_the_job_once_its_beat_says_so():
    from jobs.services import Beat, JobCancelled, job_cancel, job_heartbeat

    job = _running()
    progress = Progress(job.pk, attempt=job.attempts)
    assert job_heartbeat(job_id=job.pk, attempt=job.attempts) == Beat.ALIVE
    job_cancel(job=job)
    assert job_heartbeat(job_id=job.pk, attempt=job.attempts) == Beat.STOP
    progress.stop("cancelled")  # what the beat thread does with that answer
    with pytest.raises(JobCancelled):
        progress(0.5, "fold 5/10")  # the next fold's report raises, without a query


def test_an_attempt_given_up_on_goes_on_and_its_reports_are_not_stored():
    from jobs.services import Beat, job_heartbeat

    job = _running()
    Job.objects.filter(pk=job.pk).update(status="queued", lost_at=timezone.now())  # reaped
    assert job_heartbeat(job_id=job.pk, attempt=1) == Beat.ORPHANED
    job_report_progress(job_id=job.pk, fraction=0.8, message="fold 8/10", attempt=1)
    job.refresh_from_db()
    assert job.progress == 0.0 and job.message != "fold 8/10"
