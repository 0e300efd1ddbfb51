"""Uploads survive the network: kept in the outbox, retried later, never duplicated.

The server is the real platform under Daphne (``daphne_server``); the network between the
rig and it is a TCP relay this test controls: not listening (server down), relaying, or
relaying the request but dropping the server's reply (the reply lost after the server
stored the file).
"""

import contextlib
import os
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from errp.processes import free_port
from rig.outbox import Outbox, flush_at_start, sha256_file

ERRP = Path(sys.executable).parent / "errp"
pytestmark = [pytest.mark.integration, pytest.mark.django_db(transaction=True)]


class Relay:
    """A TCP relay on 127.0.0.1:port to the upstream server; ``drop_replies`` swallows the
    upstream's answer and closes the client's connection instead."""

    def __init__(self, upstream: str):
        host, port = upstream.removeprefix("http://").split(":")
        self.upstream = (host, int(port))
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.drop_replies = False
        self._server = None
        self._threads = []

    def up(self):
        self._server = socket.create_server(("127.0.0.1", self.port))
        self._server.settimeout(0.2)
        self._running = True
        t = threading.Thread(target=self._accept, daemon=True)
        t.start()
        self._threads.append(t)

    def down(self):
        self._running = False
        for t in self._threads:
            t.join(timeout=5)
        self._threads = []
        if self._server is not None:
            self._server.close()
            self._server = None

    def _accept(self):
        while self._running:
            try:
                client, _ = self._server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            threading.Thread(target=self._serve, args=(client,), daemon=True).start()

    def _serve(self, client):
        upstream = socket.create_connection(self.upstream)
        drop = self.drop_replies

        def pump():
            with contextlib.suppress(OSError):
                while data := client.recv(65536):
                    upstream.sendall(data)

        threading.Thread(target=pump, daemon=True).start()
        try:
            while data := upstream.recv(65536):
                if drop:
                    break  # the server answered: lose the answer
                client.sendall(data)
        except OSError:
            pass
        finally:
            for sock in (client, upstream):  # shutdown wakes the pump's blocked recv
                with contextlib.suppress(OSError):
                    sock.shutdown(socket.SHUT_RDWR)
                sock.close()


@pytest.fixture
def relay(daphne_server):
    r = Relay(daphne_server)
    yield r
    r.down()


@pytest.fixture(scope="module")
def session_file(tmp_path_factory):
    from eeg.simulate import cohort, simulate_session

    raw = simulate_session(cohort(5)[2], "maze", 12, seed=21, pause=2.0)
    path = tmp_path_factory.mktemp("outbox-session") / "S03_maze_raw.fif"
    raw.save(path, verbose="error")
    return path


@pytest.fixture
def token():
    from recordings.services import rig_create_token

    return rig_create_token(name="bench-outbox")[1]


def _count():
    from recordings.models import Recording

    return Recording.objects.count()


def test_an_upload_made_while_the_server_is_down_is_sent_at_the_next_start(
    relay, session_file, token, tmp_path
):
    outbox = Outbox(tmp_path / "outbox")
    common = {"server": relay.url, "subject": "S03", "game": "maze"}
    entry = outbox.send(session_file, token=token, retries=1, backoff=0.01, **common)
    assert entry.status == "pending" and "ConnectionRefusedError" in entry.last_error
    assert entry.attempts == 1 and _count() == 0
    kept = outbox.folder / "pending" / entry.sha256 / session_file.name
    assert sha256_file(kept) == sha256_file(session_file) == entry.sha256
    # the same bytes again (e.g. the session saved twice): one entry, not two
    assert outbox.add(session_file, **common).sha256 == entry.sha256
    assert len(outbox.pending()) == 1

    relay.up()  # the network is back; the rig is started again (a new process)
    run = subprocess.run(
        [str(ERRP), "rig", "outbox", "--outbox", str(tmp_path / "outbox"), "--flush",
         f"--token={token}", "--server", relay.url],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "1 uploaded, 0 already on the server, 0 refused, 0 still waiting" in run.stdout
    assert _count() == 1
    outbox = Outbox(tmp_path / "outbox")
    assert outbox.pending() == [] and not kept.exists()
    (sent,) = outbox.sent()
    assert sent.status == "sent" and sent.answer["status"] == 201 and sent.attempts == 2
    assert sent.answer["n_markers"] == 12
    # nothing left to do; the file added again is recognised as sent, not uploaded again
    assert flush_at_start(token, server=relay.url, folder=tmp_path / "outbox") is None
    assert outbox.send(session_file, token=token, **common).status == "sent"
    assert _count() == 1


def test_a_reply_lost_after_the_server_stored_the_file_does_not_duplicate_it(
    relay, session_file, token, tmp_path
):
    relay.drop_replies = True
    relay.up()
    outbox = Outbox(tmp_path / "outbox")
    common = {"server": relay.url, "subject": "S03", "game": "maze"}
    entry = outbox.send(session_file, token=token, retries=0, **common)
    assert entry.status == "pending" and "RemoteDisconnected" in entry.last_error
    assert _count() == 1  # the server has it; the rig does not know
    relay.drop_replies = False
    report = outbox.flush(token)
    assert [e.sha256 for e in report.duplicates] == [entry.sha256] and not report.stored
    assert outbox.find(entry.sha256).answer["status"] == 409
    assert _count() == 1


def test_a_refused_file_is_set_aside_and_a_bad_token_keeps_it_waiting(
    relay, session_file, token, tmp_path
):
    relay.up()
    outbox = Outbox(tmp_path / "outbox")
    entry = outbox.send(session_file, server=relay.url, token="wrong", subject="S03", game="maze")
    assert entry.status == "pending" and "401" in entry.last_error  # the token, not the file
    outbox.flush(token)  # with the right token it goes; now a file the server refuses:
    assert _count() == 1
    from eeg.simulate import cohort, simulate_session

    other = tmp_path / "S03_other_raw.fif"
    simulate_session(cohort(5)[2], "maze", 12, seed=22, pause=2.0).save(
        other, verbose="error", overwrite=True
    )
    bad = outbox.send(other, server=relay.url, token=token, subject="S03", game="catch")
    assert bad.status == "refused" and "game_mismatch" in bad.last_error
    assert outbox.refused()[0].sha256 == bad.sha256 and outbox.pending() == []
    assert (outbox.folder / "refused" / bad.sha256 / other.name).is_file()
    assert outbox.flush(token).summary().startswith("0 uploaded")  # not retried
    assert _count() == 1


def test_the_token_goes_only_to_this_runs_server(relay, session_file, token, tmp_path):
    """An entry left for another server (a typo, a staging host) never gets today's token."""
    outbox = Outbox(tmp_path / "outbox")
    elsewhere = "http://127.0.0.1:9"  # discard port: nothing of ours listens there
    outbox.add(session_file, server=elsewhere, subject="S03", game="maze")
    assert flush_at_start(token, folder=tmp_path / "outbox") is None  # no --upload: only logged
    assert flush_at_start(token, server=relay.url, folder=tmp_path / "outbox") is None
    (waiting,) = Outbox(tmp_path / "outbox").pending()
    assert waiting.server == elsewhere and waiting.attempts == 0
    run = subprocess.run(
        [str(ERRP), "rig", "outbox", "--outbox", str(tmp_path / "outbox"), "--flush",
         f"--token={token}"],
        capture_output=True, text=True, timeout=60, env={**os.environ, "ERRP_SERVER": ""},
    )  # fmt: skip
    assert run.returncode == 2 and "--server" in run.stderr
