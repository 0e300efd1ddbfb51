"""Deployed behind a TLS proxy, Django's own deployment check is clean; pages that set no
policy of their own get a Content-Security-Policy."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _check_deploy(tmp_path, **env) -> subprocess.CompletedProcess:
    base = {k: v for k, v in os.environ.items() if not k.startswith(("ERRP_", "DJANGO_"))}
    base.update(ERRP_VAR_DIR=str(tmp_path), DJANGO_ALLOWED_HOSTS="lab.example.org", **env)
    return subprocess.run(
        [sys.executable, str(ROOT / "manage.py"), "check", "--deploy", "--fail-level", "WARNING"],
        env=base, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


def test_behind_a_tls_proxy_the_deploy_check_is_clean(tmp_path):
    plain = _check_deploy(tmp_path)
    assert plain.returncode != 0 and "SESSION_COOKIE_SECURE" in plain.stderr + plain.stdout
    proxied = _check_deploy(tmp_path, ERRP_BEHIND_TLS_PROXY="1")
    assert proxied.returncode == 0, proxied.stderr + proxied.stdout


@pytest.mark.django_db
def test_staff_pages_carry_a_content_security_policy(admin_client):
    from core.security import STAFF_CSP

    for path in ("/jobs/", "/recordings/", "/dashboards/"):
        response = admin_client.get(path)
        assert response.status_code == 200, path
        assert response["Content-Security-Policy"] == STAFF_CSP, path
    from studies.demo import ensure_demo  # a transactional test may have flushed it
    from studies.models import Study

    ensure_demo(Study)
    study = admin_client.get("/study/demo/")  # the study sets its own, stricter one
    assert study.status_code == 200
    assert study["Content-Security-Policy"] != STAFF_CSP
