"""``/healthz`` reports every part, and a job makes a real round trip through Redis + a worker."""

import json
import time
import urllib.error
import urllib.request

import pytest


def _get_json(url: str) -> tuple[int, dict]:
    try:
        with urllib.request.urlopen(url, timeout=30) as response:
            return response.status, json.load(response)
    except urllib.error.HTTPError as error:
        return error.code, json.load(error)


@pytest.mark.integration
@pytest.mark.django_db(transaction=True)
def test_healthz_is_green_when_every_part_runs(celery_worker, daphne_server):
    from core.health import platform_health

    # A worker and a web process just started answer their first checks (a worker ping with
    # a 1 s timeout, the job round trip) late on a loaded machine now and then: probe a few
    # times, as a load balancer does, before calling the platform down.
    for _attempt in range(5):
        status, public = _get_json(f"{daphne_server}/healthz")
        if status == 200:
            break
        time.sleep(2)
    report = platform_health()  # the details staff see, from the same checks
    down = {name: check for name, check in report["checks"].items() if not check["ok"]}
    assert status == 200 and public == {"status": "ok"}, down
    assert report["status"] == "ok"
    checks = report["checks"]
    assert set(checks) == {
        "database", "redis", "worker", "channel_layer", "web", "job_roundtrip"
    }  # fmt: skip
    assert all(check["ok"] for check in checks.values()), checks
    assert any(name.startswith(f"{celery_worker}-") for name in checks["worker"]["workers"])
    assert checks["job_roundtrip"]["ms"] > 0
    # The web process serving daphne_server beats in Redis, so it is listed.
    port = daphne_server.rsplit(":", 1)[1]
    assert any(p["listen"].endswith(f":{port}") for p in checks["web"]["processes"]), checks


@pytest.mark.django_db
def test_healthz_says_which_part_is_down_when_redis_is_unreachable(admin_client, settings):
    from errp.processes import free_port

    settings.REDIS_URL = f"redis://127.0.0.1:{free_port()}/0"  # nothing listens there
    response = admin_client.get("/healthz")
    assert response.status_code == 503
    report = response.json()
    assert report["status"] == "degraded"
    assert report["checks"]["database"]["ok"] is True
    assert report["checks"]["redis"]["ok"] is False
    assert "Connection" in report["checks"]["redis"]["error"]
    assert report["checks"]["worker"] == {"ok": False, "error": "Redis is down", "ms": 0.0}
    assert report["checks"]["job_roundtrip"]["ok"] is False


@pytest.mark.integration
@pytest.mark.django_db(transaction=True)
def test_the_channel_layer_round_trips_through_redis(redis_server):
    from core.health import check_channel_layer

    assert check_channel_layer() == {"backend": "RedisChannelLayer"}


@pytest.mark.integration
@pytest.mark.django_db(transaction=True)
def test_the_worker_check_names_a_queue_nobody_consumes(celery_worker):
    """Workers split by queue (make run, or machines of their own): losing every ``rl``
    worker is not healthy even while a ``default`` worker answers."""
    from config.celery import app
    from core.health import check_workers

    assert check_workers()["queues"] == {"default": True, "rl": True}
    with app.connection_for_write() as connection:
        names = [n for r in app.control.ping(timeout=2.0, connection=connection) for n in r]
        ours = [n for n in names if n.startswith(f"{celery_worker}-")]
        app.control.cancel_consumer("rl", destination=names, reply=True, connection=connection)
    try:
        report = check_workers()
        assert report["ok"] is False and report["queues"] == {"default": True, "rl": False}
        assert report["error"] == "no worker consumes the queue rl"
    finally:
        with app.connection_for_write() as connection:
            app.control.add_consumer("rl", destination=names, reply=True, connection=connection)
    assert ours and check_workers()["queues"]["rl"] is True


@pytest.mark.django_db
def test_anonymous_callers_get_the_status_and_nothing_else(client, admin_client, settings):
    from errp.processes import free_port

    settings.REDIS_URL = f"redis://127.0.0.1:{free_port()}/0"  # degraded: details would say why
    anonymous = client.get("/healthz")
    assert anonymous.status_code == 503 and anonymous.json() == {"status": "degraded"}
    detailed = admin_client.get("/healthz").json()
    assert {"checks", "runtime"} <= set(detailed)


@pytest.mark.integration
@pytest.mark.django_db(transaction=True)
def test_anonymous_probes_are_rate_limited(client, redis_server, settings):
    from studies import ratelimit

    ratelimit.reset()
    # A day's window: the limiter's windows are fixed (aligned to the epoch), and five probes
    # of about a second each crossed a minute's edge now and then, starting a fresh count.
    settings.STUDIES_RATE_LIMITS = {**settings.STUDIES_RATE_LIMITS, "health": (3, 86400)}
    codes = [client.get("/healthz?roundtrip=0").status_code for _ in range(5)]
    assert codes[3:] == [429, 429] and 429 not in codes[:3]
    ratelimit.reset()


@pytest.mark.integration
@pytest.mark.django_db(transaction=True)
def test_forty_concurrent_probes_queue_one_ping(celery_worker, daphne_server):
    from concurrent.futures import ThreadPoolExecutor

    from config.celery import app
    from studies import ratelimit

    ratelimit.reset()

    def pings() -> int:
        with app.connection_for_write() as connection:
            stats = app.control.inspect(timeout=2.0, connection=connection).stats() or {}
        return sum(s.get("total", {}).get("jobs.tasks.ping", 0) for s in stats.values())

    _get_json(f"{daphne_server}/healthz")  # warm: one round trip, cached for a few seconds
    before = pings()
    with ThreadPoolExecutor(8) as pool:
        answers = list(pool.map(lambda _: _get_json(f"{daphne_server}/healthz"), range(40)))
    assert all(status == 200 and body == {"status": "ok"} for status, body in answers)
    assert pings() - before <= 2  # one per cache period, not one per caller
    ratelimit.reset()


@pytest.mark.integration
@pytest.mark.django_db(transaction=True)
def test_a_busy_platform_is_reported_busy_not_broken(celery_worker):
    import time

    from core.health import check_job_roundtrip
    from jobs.models import Job
    from jobs.services import job_cancel, job_create

    job = job_create(kind="diagnostic", settings={"steps": 40, "seconds_per_step": 0.25})
    deadline = time.monotonic() + 30
    while Job.objects.get(pk=job.pk).status != "running":  # the worker's one slot is taken
        assert time.monotonic() < deadline
        time.sleep(0.1)
    try:
        answer = check_job_roundtrip(timeout=2.0)
        assert answer["ok"] is True and answer["busy"] is True, answer
        assert "busy" in answer["note"]
    finally:
        job_cancel(job=job)
        while not Job.objects.get(pk=job.pk).finished and time.monotonic() < deadline + 30:
            time.sleep(0.2)
