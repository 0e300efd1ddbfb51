"""The web server's log never holds a crowd worker's id: Daphne's access log, as ``errp
serve`` starts it, keeps query-string names but not their values."""

from __future__ import annotations

import contextlib
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from errp.processes import free_port, web_process
from errp.web_server import redact_query

pytestmark = [pytest.mark.integration]


def test_query_values_are_removed_and_names_kept():
    line = '127.0.0.1 - - "GET /study/demo/?PROLIFIC_PID=5f1a2b&STUDY_ID=x9&SESSION_ID=" 200'
    assert (
        redact_query(line)
        == '127.0.0.1 - - "GET /study/demo/?PROLIFIC_PID=-&STUDY_ID=-&SESSION_ID=-" 200'
    )
    assert redact_query("GET /jobs/ 200") == "GET /jobs/ 200"


def test_a_study_link_with_a_worker_id_leaves_no_trace_of_it_in_the_log(process_env, tmp_path):
    port = free_port()
    process = web_process(port, tmp_path, process_env).start(timeout=60)
    victim = "VICTIM5f1a2b3c4d5e6f708192a3b4"
    try:
        for path in (
            f"/study/nope/?PROLIFIC_PID={victim}&STUDY_ID=s1",
            f"/healthz?workerId={victim}",
        ):
            with contextlib.suppress(urllib.error.HTTPError):  # a 404 / 503 is logged too
                urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=20).read()
    finally:
        process.stop()
    log = process.log_path.read_text(errors="replace")
    assert "PROLIFIC_PID=-" in log  # the access log is on, and redacted
    assert victim not in log


def test_the_web_server_can_listen_on_every_address_for_a_proxy(process_env, tmp_path):
    port = free_port()
    process = web_process(port, tmp_path, process_env, host="0.0.0.0").start(timeout=60)
    try:
        cmdline = Path(f"/proc/{process.pid}/cmdline").read_bytes().split(b"\0")
        assert b"0.0.0.0" in cmdline
        with contextlib.suppress(urllib.error.HTTPError):
            urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz?roundtrip=0", timeout=20)
    finally:
        process.stop()
