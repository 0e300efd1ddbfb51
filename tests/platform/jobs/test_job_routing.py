"""Dedicated queues: a decoder job runs while the rl queue is busy, and the workers page shows
who consumes what and what each runs (real Redis, two real workers: one per queue)."""

import time

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile

from jobs.models import Job
from jobs.services import job_cancel, job_create, job_enqueue

pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]


@pytest.fixture
def split_workers(process_env):
    """A worker on ``rl`` only and one on ``default`` only; any other worker (the session's)
    stops consuming meanwhile, so each job can only go where its queue sends it."""
    from config.celery import app
    from errp.processes import worker_process
    from errp.testing import TEST_VAR_DIR

    with app.connection_for_write() as connection:
        others: set[str] = set()
        for _ in range(3):  # a loaded machine answers late: ask more than once
            replies = app.control.ping(timeout=2.0, connection=connection) or []
            others |= {name for reply in replies for name in reply}
        others = sorted(others)
        for queue in ("default", "rl"):
            if others:
                app.control.cancel_consumer(
                    queue, destination=others, reply=True, connection=connection
                )
    started = []
    try:
        for name, queues in (("rlonly", "rl"), ("defaultonly", "default")):
            started.append(
                worker_process(TEST_VAR_DIR / name, process_env, name=name, queues=queues).start(
                    timeout=90
                )
            )
        yield
    finally:
        for process in started:
            process.stop()
        with app.connection_for_write() as connection:
            for queue in ("default", "rl"):
                if others:
                    app.control.add_consumer(
                        queue, destination=others, reply=True, connection=connection
                    )


def _wait(job: Job, until, timeout: float = 120.0) -> Job:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job.refresh_from_db()
        if until(job):
            return job
        time.sleep(0.2)
    raise AssertionError(f"job {job.pk} still {job.status} ({job.message}) after {timeout} s")


def _maze_session() -> int:
    import tempfile
    from pathlib import Path

    from eeg.simulate import cohort, simulate_session
    from recordings.services import recording_upload

    subject = cohort(5)[0]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "S01_maze_raw.fif"
        simulate_session(subject, "maze", 60, seed=3, pause=2.0).save(path, verbose="error")
        upload = SimpleUploadedFile(path.name, path.read_bytes())
        return recording_upload(upload=upload, subject_code="S01", game="maze").pk


def test_a_decoder_job_runs_while_the_rl_queue_is_busy(split_workers, admin_client):
    from jobs.workers import workers_overview

    recording = _maze_session()
    # A long task on the rl queue (a diagnostic job routed there) keeps the rl worker busy;
    # long enough for a cold decoder job on a loaded machine, and cancelled at the end.
    busy = Job.objects.create(
        kind="diagnostic", settings={"steps": 100_000, "seconds_per_step": 0.25}, queue="rl"
    )
    job_enqueue(job=busy)
    _wait(busy, lambda j: j.status == "running")

    decoder = job_create(kind="decoder", settings={"recordings": [recording], "n_splits": 3})
    assert decoder.queue == "default"
    decoder = _wait(decoder, lambda j: j.finished)
    assert decoder.status == "succeeded", decoder.error
    busy.refresh_from_db()
    assert busy.status == "running"  # the decoder did not wait for the rl queue

    overview = workers_overview()
    assert overview["ok"]
    by_name = {w["name"].split("-", 1)[0]: w for w in overview["workers"]}
    rl_worker, default_worker = by_name["rlonly"], by_name["defaultonly"]
    assert rl_worker["queues"] == ["rl"] and default_worker["queues"] == ["default"]
    assert [t["job"] for t in rl_worker["active"]] == [busy.pk]
    assert default_worker["active"] == []
    assert rl_worker["pool"]["size"] == 1 and len(rl_worker["pool"]["processes"]) == 1
    host, pid = decoder.worker.rsplit(":", 1)
    assert int(pid) in default_worker["pool"]["processes"]
    assert int(busy.worker.rsplit(":", 1)[1]) in rl_worker["pool"]["processes"]
    assert default_worker["jobs"]["succeeded"] == 1 and rl_worker["jobs"]["succeeded"] == 0

    html = admin_client.get("/jobs/workers/").content.decode()
    assert rl_worker["name"] in html and default_worker["name"] in html
    assert f'<a href="/jobs/{busy.pk}/">job {busy.pk}</a> on rl' in html
    data = admin_client.get("/jobs/workers.json").json()
    assert {w["name"] for w in data["workers"]} >= {rl_worker["name"], default_worker["name"]}

    job_cancel(job=busy)
    assert _wait(busy, lambda j: j.finished).status == "cancelled"


def test_the_workers_page_needs_staff(client):
    assert client.get("/jobs/workers/").status_code == 302
    assert client.get("/jobs/workers.json").status_code == 302
