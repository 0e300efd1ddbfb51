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
        "database", "disk", "redis", "worker", "channel_layer", "web", "supervisor",
        "job_roundtrip",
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
    from core.health import check_workers, forget_worker_view

    forget_worker_view()
    assert check_workers()["queues"] == {"default": True, "rl": True}
    with app.connection_for_write() as connection:
        names = [n for r in app.control.ping(timeout=2.0, connection=connection) for n in r]
        ours = [n for n in names if n.startswith(f"{celery_worker}-")]
        app.control.cancel_consumer("rl", destination=names, reply=True, connection=connection)
    forget_worker_view()
    try:
        report = check_workers()
        assert report["ok"] is False and report["queues"] == {"default": True, "rl": False}
        assert report["error"] == "no worker consumes the queue rl"
    finally:
        with app.connection_for_write() as connection:
            app.control.add_consumer("rl", destination=names, reply=True, connection=connection)
        forget_worker_view()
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

    from core.health import check_job_roundtrip, forget_worker_view
    from jobs.models import Job
    from jobs.services import job_cancel, job_create

    job = job_create(kind="diagnostic", settings={"steps": 40, "seconds_per_step": 0.25})
    deadline = time.monotonic() + 30
    while Job.objects.get(pk=job.pk).status != "running":  # the worker's one slot is taken
        assert time.monotonic() < deadline
        time.sleep(0.1)
    forget_worker_view()  # a view cached before the job started would say "idle"
    try:
        answer = check_job_roundtrip(timeout=2.0)
        assert answer["ok"] is True and answer["busy"] is True, answer
        assert "busy" in answer["note"]
    finally:
        job_cancel(job=job)
        while not Job.objects.get(pk=job.pk).finished and time.monotonic() < deadline + 30:
            time.sleep(0.2)


@pytest.mark.integration
@pytest.mark.django_db(transaction=True)
def test_many_health_checks_cost_one_worker_broadcast_per_interval(celery_worker, settings):
    """Every inspect is a Redis PUBLISH to the workers' control channel: counting PUBLISH
    calls counts broadcasts, whoever sends them."""
    import redis

    from core.health import check_workers, forget_worker_view

    settings.HEALTH_WORKERS_CACHE_S = 30
    client = redis.Redis.from_url(settings.REDIS_URL)

    def publishes() -> int:
        return int(client.info("commandstats").get("cmdstat_publish", {}).get("calls", 0))

    forget_worker_view()
    before = publishes()
    first = check_workers()
    one_view = publishes() - before
    assert "error" not in first and 1 <= one_view <= 6  # ping + the inspect questions
    reports = [check_workers() for _ in range(20)]
    assert publishes() - before == one_view  # the 20 later checks asked nobody
    assert all(r["workers"] == first["workers"] for r in reports)


@pytest.mark.django_db
def test_a_nearly_full_disk_is_not_ok(admin_client, settings):
    settings.HEALTH_MIN_FREE_MB = 10**12  # more than any disk has free: "nearly full"
    report = admin_client.get("/healthz?roundtrip=0").json()
    disk = report["checks"]["disk"]
    assert report["status"] == "degraded" and disk["ok"] is False
    assert disk["error"].startswith("disk nearly full, under 1e+12 MB free: var (")
    assert set(disk["free_mb"]) == {"var", "media"}
    settings.HEALTH_MIN_FREE_MB = 0
    assert admin_client.get("/healthz?roundtrip=0").json()["checks"]["disk"]["ok"] is True


@pytest.mark.django_db(transaction=True)
def test_a_locked_database_is_not_ok(settings):
    """A writer that holds SQLite's write lock (a stuck transaction in another process):
    reads still answer, writes do not, and the check says so within its timeout."""
    import sqlite3

    from django.db import connection

    from core.health import check_database

    if connection.vendor != "sqlite":
        pytest.skip("PostgreSQL has no database-wide write lock to hold")
    assert "error" not in check_database()
    settings.HEALTH_DB_WRITE_TIMEOUT_S = 0.3
    holder = sqlite3.connect(str(settings.DATABASES["default"]["NAME"]), isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")
    try:
        started = time.monotonic()
        report = check_database()
        assert time.monotonic() - started < 3
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    assert report["ok"] is False
    assert report["error"].startswith("the database takes no write within 0.3 s")
    assert "locked" in report["error"]


@pytest.mark.integration
@pytest.mark.django_db(transaction=True)
def test_a_process_its_supervisor_is_restarting_makes_the_platform_degraded(redis_server):
    """What ``errp serve`` writes while a process keeps dying (its own test kills one for
    real: tests/errp/test_serve_web_tier.py) is what the check reads."""
    from core.health import check_supervisors
    from errp.web_registry import SupervisorReporter

    reporter = SupervisorReporter(redis_server)
    up = {"name": "web-1", "pid": 11, "state": "up", "deaths": 0, "last_code": None,
          "next_start_in_s": None, "log": "var/web-1.log"}  # fmt: skip
    reporter.write([up], time.monotonic())
    try:
        assert "error" not in check_supervisors()
        dying = {**up, "name": "web-2", "state": "restarting", "deaths": 4, "last_code": -9,
                 "next_start_in_s": 8.0, "log": "var/web-2.log"}  # fmt: skip
        reporter.write([up, dying], time.monotonic())
        report = check_supervisors()
        assert report["ok"] is False and [p["name"] for p in report["down"]] == ["web-2"]
        assert "web-2 on " in report["error"] and "4 death(s) in a row" in report["error"]
        assert "last exit code -9" in report["error"] and "var/web-2.log" in report["error"]
    finally:
        reporter.clear()
    assert check_supervisors()["down"] == []
