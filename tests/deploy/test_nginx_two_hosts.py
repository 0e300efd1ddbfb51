"""``deploy/nginx/errp-lab.conf`` as deployed: Debian's nginx, TLS, in front of two web "hosts"
(two var folders, each ``errp serve --role web``) and a compute "host" (``errp serve --role
worker``), all sharing one PostgreSQL database and one Redis.

Through the proxy: the health page, the HTTP -> HTTPS redirect, static files served by nginx
itself, a WebSocket upgrade, and the load benchmark's participants (every acknowledged move
stored once, the requests spread over both web hosts). Directly on web host A: a staff login
and a job, finished by the worker of the compute host (A runs no worker).
"""

from __future__ import annotations

import asyncio
import base64
import http.client
import importlib.util
import json
import os
import re
import shutil
import socket
import ssl
import subprocess
import sys
import time
import urllib.parse
from pathlib import Path

import pytest

from errp.paths import REPO_ROOT
from errp.processes import ManagedProcess, free_port, platform_env, port_is_open, redis_process
from tests.errp.serving import start_serve

pytestmark = [pytest.mark.integration, pytest.mark.slow]

NGINX = shutil.which("nginx") or "/usr/sbin/nginx"
POSTGRES = os.environ.get("ERRP_TEST_POSTGRES", "postgres://127.0.0.1:5432/test")
STAFF = ("lab", "deploy-test-password-7")
SETUP = """
from django.contrib.auth.models import User
from studies.models import Study
User.objects.create_superuser({user!r}, "", {password!r})
Study.objects.create(slug="load", title="Load", intervals_s=[0.5], trials_per_instance=5,
                     max_moves_per_trial=48, practice_moves=0)
"""


def _postgres_database(name: str) -> str:
    import psycopg

    try:
        admin = psycopg.connect(
            POSTGRES.replace("postgres://", "postgresql://"), autocommit=True, connect_timeout=3
        )
    except psycopg.OperationalError as error:
        pytest.skip(f"no PostgreSQL at {POSTGRES}: {error}")
    with admin:
        admin.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        admin.execute(f'CREATE DATABASE "{name}"')
    return f"{POSTGRES.rsplit('/', 1)[0]}/{name}"


def _drop_database(name: str) -> None:
    import psycopg

    with psycopg.connect(POSTGRES.replace("postgres://", "postgresql://"), autocommit=True) as c:
        c.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


def _manage(env: dict, *args: str) -> str:
    result = subprocess.run(
        [sys.executable, str(REPO_ROOT / "manage.py"), *args],
        env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


def _certificate(folder: Path) -> tuple[Path, Path]:
    cert, key = folder / "cert.pem", folder / "key.pem"
    subprocess.run(
        ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1",
         "-keyout", str(key), "-out", str(cert), "-subj", "/CN=127.0.0.1",
         "-addext", "subjectAltName=IP:127.0.0.1"],
        check=True, capture_output=True,
    )  # fmt: skip
    return cert, key


def _render(conf: str, values: dict[str, str]) -> str:
    for name, value in values.items():
        conf = conf.replace(f"@@{name}@@", value)
    left = re.findall(r"@@[A-Z_]+@@", conf)
    assert not left, f"deploy/nginx/errp-lab.conf has placeholders this test does not fill: {left}"
    return conf


@pytest.fixture(scope="module")
def deployment(tmp_path_factory):
    if not Path(NGINX).exists():
        pytest.skip("nginx is not installed (make test installs Debian's nginx)")
    root = tmp_path_factory.mktemp("deploy")
    database_name = f"errp_deploy_{os.getpid()}"
    database_url = _postgres_database(database_name)
    redis = redis_process(free_port(), root / "redis").start(timeout=20)
    redis_url = f"redis://127.0.0.1:{redis.argv[redis.argv.index('--port') + 1]}/0"
    https_port, http_port, port_a, port_b = free_port(), free_port(), free_port(), free_port()
    env = {k: v for k, v in platform_env().items() if not k.startswith("DJANGO_DEBUG")}
    env.update(
        DATABASE_URL=database_url,
        REDIS_URL=redis_url,
        DJANGO_SECRET_KEY="deploy-test-secret-shared-by-every-host",
        ERRP_PARTICIPANT_KEY_SECRET="deploy-test-participant-secret-shared-by-every-host",
        DJANGO_ALLOWED_HOSTS="127.0.0.1,localhost",
        DJANGO_CSRF_TRUSTED_ORIGINS=f"https://127.0.0.1:{https_port}",
        ERRP_TRUSTED_PROXIES="127.0.0.1",
        ERRP_BEHIND_TLS_PROXY="1",
        ERRP_STUDY_ENTRY_RATE="1000000/60",  # one address plays every participant
        ERRP_LOG_LEVEL="WARNING",
    )
    servers: list[subprocess.Popen] = []
    nginx = None
    try:
        release = {**env, "ERRP_VAR_DIR": str(root / "host-a")}  # errp-migrate, on host A
        _manage(release, "migrate", "--noinput", "--verbosity", "0")
        _manage(release, "collectstatic", "--noinput", "--verbosity", "0")
        _manage(release, "shell", "-c", SETUP.format(user=STAFF[0], password=STAFF[1]))
        web = ("--role", "web", "--web-workers", "1", "--port")
        servers.append(start_serve(root / "host-a", *web, str(port_a), env=env))
        servers.append(start_serve(root / "host-b", *web, str(port_b), env=env))
        servers.append(start_serve(root / "compute", "--role", "worker", env=env))

        cert, key = _certificate(root)
        conf = _render(
            (REPO_ROOT / "deploy/nginx/errp-lab.conf").read_text(),
            {
                "SERVER_NAME": "127.0.0.1",
                "HTTPS_LISTEN": f"127.0.0.1:{https_port}",
                "HTTP_LISTEN": f"127.0.0.1:{http_port}",
                "CERTIFICATE": str(cert),
                "CERTIFICATE_KEY": str(key),
                "STATIC_ROOT": f"{root / 'host-a' / 'static'}/",
                "WEB_SERVERS": f"server 127.0.0.1:{port_a}; server 127.0.0.1:{port_b};",
                "MAX_BODY": "2049m",
                "ACCESS_LOG": str(root / "nginx-access.log"),
            },
        )
        (root / "errp-lab.conf").write_text(conf)
        temp = {name: root / "nginx" / name for name in ("body", "proxy", "fcgi", "uwsgi", "scgi")}
        for folder in temp.values():
            folder.mkdir(parents=True)
        user = "user root;" if os.geteuid() == 0 else ""  # workers read the tmp folders
        (root / "nginx.conf").write_text(
            f"{user}\nworker_processes 1;\npid {root / 'nginx.pid'};\n"
            f"error_log {root / 'nginx-error.log'};\nevents {{ worker_connections 1024; }}\n"
            f"http {{\n  include /etc/nginx/mime.types;\n"
            f"  client_body_temp_path {temp['body']};\n  proxy_temp_path {temp['proxy']};\n"
            f"  fastcgi_temp_path {temp['fcgi']};\n  uwsgi_temp_path {temp['uwsgi']};\n"
            f"  scgi_temp_path {temp['scgi']};\n  include {root / 'errp-lab.conf'};\n}}\n"
        )
        nginx = ManagedProcess(
            "nginx",
            [NGINX, "-p", str(root), "-c", str(root / "nginx.conf"), "-g", "daemon off;"],
            root,
            ready=lambda: port_is_open(https_port),
        ).start(timeout=20)
        tls = ssl.create_default_context(cafile=str(cert))
        yield {
            "root": root,
            "https_port": https_port,
            "http_port": http_port,
            "port_a": port_a,
            "database_url": database_url,
            "tls": tls,
        }
    finally:
        if nginx is not None:
            nginx.stop()
        for server in servers:
            server.send_signal(2)  # SIGINT: errp serve stops its processes by pid
            server.wait(60)
        redis.stop()
        _drop_database(database_name)


def _https(deployment, method: str, path: str, headers=None) -> http.client.HTTPResponse:
    connection = http.client.HTTPSConnection(
        "127.0.0.1", deployment["https_port"], context=deployment["tls"], timeout=30
    )
    connection.request(method, path, headers=headers or {})
    return connection.getresponse()


def _log_lines(folder: Path, needle: str) -> int:
    return sum(
        needle in line
        for log in folder.glob("web-*.log")
        for line in log.read_text(errors="replace").splitlines()
    )


def test_health_and_the_https_redirect_through_the_proxy(deployment):
    reply = _https(deployment, "GET", "/healthz")
    assert reply.status == 200, reply.read()
    assert json.loads(reply.read()) == {"status": "ok"}  # worker and round trip included
    plain = http.client.HTTPConnection("127.0.0.1", deployment["http_port"], timeout=10)
    plain.request("GET", "/study/load/?PROLIFIC_PID=abc")
    answer = plain.getresponse()
    assert answer.status == 301
    assert answer.getheader("Location").startswith("https://127.0.0.1")


def test_static_files_are_served_by_nginx_not_the_web_processes(deployment):
    reply = _https(deployment, "GET", "/static/studies/store.js")
    assert reply.status == 200
    assert reply.read() == (REPO_ROOT / "frontend/static/studies/store.js").read_bytes()
    root = deployment["root"]
    assert _log_lines(root / "host-a", "/static/") == _log_lines(root / "host-b", "/static/") == 0


def test_a_websocket_upgrades_through_the_proxy(deployment):
    key = base64.b64encode(os.urandom(16)).decode()
    port = deployment["https_port"]
    with (
        socket.create_connection(("127.0.0.1", port), timeout=10) as raw,
        deployment["tls"].wrap_socket(raw, server_hostname="127.0.0.1") as sock,
    ):
        sock.sendall(
            (
                f"GET /ws/clock/ HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                f"Origin: https://127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                "Sec-WebSocket-Version: 13\r\n\r\n"
            ).encode()
        )
        head = sock.recv(4096).decode("latin-1")
    assert head.startswith("HTTP/1.1 101"), head


def test_participants_through_the_proxy_lose_nothing_and_reach_both_web_hosts(deployment):
    spec = importlib.util.spec_from_file_location(
        "bench_study_load", REPO_ROOT / "benchmarks/bench_study_load.py"
    )
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    participants, stats, _, errors = asyncio.run(
        bench._load(deployment["https_port"], 24, 12.0, 0.5, 2.0, 11, tls=deployment["tls"])
    )
    assert errors == []
    assert set(stats.statuses["records"]) == {200}, stats.statuses
    counts, held = bench._database_rows(deployment["database_url"])
    for participant in participants:
        stored = {key for _, key in held.get(participant.session.replace("-", ""), set())}
        assert participant.acked and set(participant.acked.values()) <= stored
        total, distinct, _ = counts[participant.session.replace("-", "")]
        assert total == distinct  # no move stored twice
    root = deployment["root"]
    assert _log_lines(root / "host-a", "/api/records") > 0
    assert _log_lines(root / "host-b", "/api/records") > 0


def _cookies(reply: http.client.HTTPResponse) -> dict[str, str]:
    found = {}
    for header in reply.headers.get_all("Set-Cookie") or []:
        name, _, rest = header.partition("=")
        found[name.strip()] = rest.split(";", 1)[0]
    return found


def test_a_job_started_on_one_web_host_is_finished_by_the_compute_host(deployment):
    port = deployment["port_a"]
    origin = f"https://127.0.0.1:{port}"
    # As nginx would forward it: HTTPS at the proxy (X-Forwarded-Proto), straight to host A.
    proxied = {"Host": f"127.0.0.1:{port}", "X-Forwarded-Proto": "https"}

    def call(method, path, body=None, cookies=None, extra=None):
        connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        headers = {**proxied, **(extra or {})}
        if cookies:
            headers["Cookie"] = "; ".join(f"{k}={v}" for k, v in cookies.items())
        if body is not None:
            headers["Content-Type"] = "application/x-www-form-urlencoded"
            headers["Origin"] = origin
            body = urllib.parse.urlencode(body)
        connection.request(method, path, body=body, headers=headers)
        reply = connection.getresponse()
        return reply, reply.read().decode(errors="replace")

    reply, page = call("GET", "/accounts/login/")
    assert reply.status == 200, page[:300]
    cookies = _cookies(reply)
    token = re.search(r'name="csrfmiddlewaretoken" value="([^"]+)"', page).group(1)
    reply, _ = call(
        "POST", "/accounts/login/",
        {"username": STAFF[0], "password": STAFF[1], "csrfmiddlewaretoken": token}, cookies,
    )  # fmt: skip
    assert reply.status == 302, reply.status
    cookies.update(_cookies(reply))
    assert "sessionid" in cookies
    reply, page = call("GET", "/jobs/", cookies=cookies)
    token = re.search(r'name="csrfmiddlewaretoken" value="([^"]+)"', page).group(1)
    cookies.update(_cookies(reply))
    reply, _ = call(
        "POST", "/jobs/start/",
        {"kind": "diagnostic", "settings": "{}", "csrfmiddlewaretoken": token}, cookies,
    )  # fmt: skip
    assert reply.status == 302, reply.status
    job_id = int(re.search(r"/jobs/(\d+)/", reply.getheader("Location")).group(1))

    deadline = time.monotonic() + 90
    while True:
        _, text = call("GET", f"/jobs/{job_id}.json", cookies=cookies)
        job = json.loads(text)
        if job["status"] in ("succeeded", "failed", "cancelled"):
            break
        assert time.monotonic() < deadline, job
        time.sleep(0.5)
    assert job["status"] == "succeeded", job
    # The worker that ran it is a pool process of the compute host's workers.
    compute = deployment["root"] / "compute"
    mains = {int(p.read_text()) for p in compute.glob("worker*.pid")}
    pid = int(job["worker"].rsplit(":", 1)[1])
    parent = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    assert pid in mains or parent in mains, (job["worker"], mains)
    assert _log_lines(deployment["root"] / "host-a", '"POST /jobs/start/"') == 1
