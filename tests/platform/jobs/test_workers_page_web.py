"""The workers page lists the web processes of every host from their heartbeats in Redis, and
forgets one that stopped beating."""

import pytest

pytestmark = pytest.mark.integration


@pytest.mark.django_db
def test_the_workers_page_lists_every_beating_web_process(admin_client, redis_server, settings):
    import redis

    from errp.web_registry import beat, beat_key

    client = redis.Redis.from_url(settings.REDIS_URL)
    beat(client, name="web-1", listen="0.0.0.0:8000 (shared)", started_at=0.0)
    # Another host's process, written as its own heartbeat thread would.
    client.set(
        beat_key("compute-b", 4242),
        '{"host": "compute-b", "pid": 4242, "name": "web-2", "listen": "10.0.0.2:8000",'
        ' "started_at": 0, "beat_at": 0}',
        ex=15,
    )
    client.set(beat_key("gone", 1), "not json", ex=15)  # a damaged value is skipped
    try:
        data = admin_client.get("/jobs/workers.json").json()
        names = {(p["host"], p["name"]) for p in data["web"]["processes"]}
        assert ("compute-b", "web-2") in names
        assert any(name == "web-1" for _, name in names)
        html = admin_client.get("/jobs/workers/").content.decode()
        assert html.count('class="web-process"') == len(data["web"]["processes"])
        assert "compute-b" in html

        client.delete(beat_key("compute-b", 4242))  # stopped beating: its key expired
        data = admin_client.get("/jobs/workers.json").json()
        assert "compute-b" not in {p["host"] for p in data["web"]["processes"]}
    finally:
        import os
        import socket

        client.delete(
            beat_key(socket.gethostname(), os.getpid()), beat_key("compute-b", 4242),
            beat_key("gone", 1),
        )  # fmt: skip
