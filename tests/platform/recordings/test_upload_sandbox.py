"""Uploads are read in a child process confined to the upload's own folder, with a memory
and a time limit: a reader that would open a server file finds nothing, one that would take
gigabytes or minutes costs that child, and the client gets a 413 with the reason."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from recordings.models import Recording
from recordings.sandbox import read_upload
from recordings.services import rig_create_token
from tests.platform.recordings.uploading import post_recording

pytestmark = pytest.mark.django_db

READERS = "tests.platform.recordings.hostile_readers"


@pytest.fixture
def folder(tmp_path):
    """An upload's private folder holding one 100-byte file, ``input.bin``."""
    folder = tmp_path / "upload"
    folder.mkdir()
    (folder / "input.bin").write_bytes(b"x" * 100)
    return folder


def _rss_mb() -> float:
    for line in Path(f"/proc/{os.getpid()}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return 0.0


def test_a_reader_that_allocates_gigabytes_is_stopped_in_its_child(folder):
    before = _rss_mb()
    outcome = read_upload(folder, "input.bin", {}, reader=f"{READERS}:hungry")
    assert outcome.kind == "memory"
    assert _rss_mb() - before < 100  # this process never held it


def test_a_reader_that_takes_too_long_is_killed(folder):
    started = time.perf_counter()
    outcome = read_upload(folder, "input.bin", {}, timeout=1.0, reader=f"{READERS}:slow")
    assert outcome.kind == "timeout" and time.perf_counter() - started < 15


def test_a_reader_that_dies_or_talks_too_much_is_reported_not_echoed(folder):
    assert read_upload(folder, "input.bin", {}, reader=f"{READERS}:crashing").kind in (
        "crashed",
        "error",
    )
    leaked = read_upload(folder, "input.bin", {}, reader=f"{READERS}:leaky")
    assert leaked.kind == "error"  # the service logs it and answers with its own words


def test_the_reader_opens_nothing_outside_its_folder(folder, tmp_path, settings):
    """The confinement itself: a reader trying to open /etc/passwd, another upload's stored
    file, the folder above its own or to plant a file outside reaches none of them."""
    other = tmp_path / "media" / "recordings" / "ab" / "other"
    other.mkdir(parents=True)
    (other / "original.fif").write_bytes(b"another rig's recording")
    targets = ["/etc/passwd", str(other / "original.fif"), str(other), "/proc/self/environ",
               str(folder.parent)]  # fmt: skip
    outcome = read_upload(folder, "input.bin", {"targets": targets}, reader=f"{READERS}:snooping")
    assert outcome.kind == "recording_error", outcome
    assert outcome.message == "reached: ", outcome.message
    assert not (other / "original.fif.planted").exists()


def test_landlock_alone_keeps_a_process_in_its_folder(folder):
    """The kernel's confinement on its own (no namespace): a process confined to the folder
    reads its files and writes its output folder, and opens nothing else. Fails on a
    kernel without Landlock: uploads are then refused unless the operator allows it."""
    from recordings.sandbox import confine_to, confinement_status

    assert confinement_status()["mode"] == "landlock"
    (folder / ".out").mkdir()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child's exit code is the verdict
        code = 0
        try:
            confine_to(folder, folder / ".out")
            assert (folder / "input.bin").read_bytes() == b"x" * 100
            (folder / ".out" / "result").write_bytes(b"ok")
            for forbidden in ("/etc/passwd", str(folder.parent / "x"), str(folder / "new")):
                try:
                    open(forbidden, "a+b").close()  # noqa: SIM115
                    code |= 2
                except OSError:
                    pass
        except BaseException:  # noqa: BLE001
            code |= 4
        os._exit(code)
    assert os.waitpid(pid, 0)[1] == 0
    assert (folder / ".out" / "result").read_bytes() == b"ok"
    assert not (folder.parent / "x").exists() and not (folder / "new").exists()


def test_the_reader_cannot_even_tell_whether_a_server_file_exists(folder):
    """In its own user and mount namespace the upload's folder is the reader's root: paths
    outside do not exist for it (Landlock alone would still let it stat them)."""
    from recordings.sandbox import user_namespaces_available

    if not user_namespaces_available():
        pytest.skip("this kernel does not let unprivileged processes make user namespaces")
    targets = ["/etc/passwd", "/proc/self/status", "/"]
    outcome = read_upload(
        folder, "input.bin", {"targets": targets[:2]}, reader=f"{READERS}:snooping"
    )
    assert outcome.message == "reached: ", outcome.message


def test_the_reader_cannot_call_out(folder):
    """No TCP connection (Landlock) and, in its own network namespace, no UDP either: a
    reader cannot send what it read anywhere."""
    import socket

    with socket.socket() as tcp, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
        tcp.bind(("127.0.0.1", 0))
        tcp.listen()
        udp.bind(("127.0.0.1", tcp.getsockname()[1]))
        udp.settimeout(0.5)
        outcome = read_upload(
            folder, "input.bin", {"port": tcp.getsockname()[1]}, reader=f"{READERS}:calling_out"
        )
        assert outcome.kind == "recording_error", outcome
        assert outcome.message.startswith("reached: ")
        assert "tcp" not in outcome.message
        with pytest.raises(TimeoutError):
            udp.recvfrom(16)  # nothing arrived


def test_the_reader_writes_only_its_output_folder(folder):
    outcome = read_upload(folder, "input.bin", {}, reader=f"{READERS}:vandal")
    assert outcome.kind == "recording_error" and outcome.message == "changed: ", outcome
    assert (folder / "input.bin").read_bytes() == b"x" * 100


def test_an_upload_whose_read_passes_the_time_limit_is_a_413(client, maze_fif, monkeypatch):
    monkeypatch.setenv("ERRP_UPLOAD_READ_TIMEOUT_S", "0.001")
    response = post_recording(client, maze_fif, rig_create_token(name="bench")[1])
    assert response.status_code == 413 and "takes longer than" in response.json()["message"]
    assert Recording.objects.count() == 0


@pytest.mark.integration
@pytest.mark.django_db(transaction=True)
def test_a_celery_worker_stores_sessions_through_the_same_reader(celery_worker):
    """The demo lab stores its simulated sessions through the upload service inside a Celery
    pool process: the sandboxed read works there too."""
    from jobs.models import Job
    from jobs.services import job_cancel, job_create

    job = job_create(
        kind="demo_lab", settings={"subjects": 1, "actions": 30, "subjectivity_subjects": 0}
    )
    deadline = time.monotonic() + 240
    while not Job.objects.get(pk=job.pk).finished:
        assert time.monotonic() < deadline, Job.objects.get(pk=job.pk).message
        time.sleep(0.5)
    job.refresh_from_db()
    assert job.status == "succeeded", job.error
    assert Recording.objects.filter(pk__in=job.result["recordings"]).count() == 3
    job_cancel(job=Job.objects.get(pk=job.result["queued_jobs"]["zeroshot"]))  # not needed here


def test_a_forkserver_that_died_is_started_again_with_every_reader(folder, maze_fif):
    """Killing the readers' forkserver (out of memory, an operator) costs one restart: the
    next read starts it again, with the readers imported, and still confined."""
    import os
    import shutil
    import signal
    from multiprocessing import forkserver

    shutil.copy(maze_fif, folder / "s_raw.fif")
    assert read_upload(folder, "s_raw.fif", {}).kind == "ok"
    os.kill(forkserver._forkserver._forkserver_pid, signal.SIGKILL)
    assert read_upload(folder, "s_raw.fif", {}).kind == "ok"
    outcome = read_upload(folder, "input.bin", {"targets": ["/etc/passwd"]},
                          reader=f"{READERS}:snooping")  # fmt: skip
    assert outcome.message == "reached: "


_WITHOUT_LANDLOCK = """
import ctypes, json, os, sys
from pathlib import Path

# A kernel without Landlock, made real for this process and its children: a seccomp filter
# answers landlock_create_ruleset (444) with ENOSYS, as a kernel before 5.13 does.
class Filter(ctypes.Structure):
    _fields_ = [("code", ctypes.c_ushort), ("jt", ctypes.c_ubyte), ("jf", ctypes.c_ubyte),
                ("k", ctypes.c_uint)]
class Program(ctypes.Structure):
    _fields_ = [("len", ctypes.c_ushort), ("filter", ctypes.POINTER(Filter))]
rules = (Filter * 4)(Filter(0x20, 0, 0, 0), Filter(0x15, 0, 1, 444),
                     Filter(0x06, 0, 0, 0x00050000 | 38), Filter(0x06, 0, 0, 0x7FFF0000))
libc = ctypes.CDLL(None, use_errno=True)
assert libc.prctl(38, 1, 0, 0, 0) == 0
assert libc.prctl(22, 2, ctypes.byref(Program(4, rules)), 0, 0) == 0

def main():
    from recordings import sandbox
    folder = Path(sys.argv[1])
    readers = "tests.platform.recordings.hostile_readers:snooping"
    answer = {"abi": sandbox.landlock_abi(), "status": sandbox.confinement_status()["mode"]}
    answer["refused"] = sandbox.read_upload(folder, "input.bin", {}).kind
    os.environ["ERRP_UPLOAD_ALLOW_UNCONFINED"] = "1"
    answer["allowed"] = sandbox.confinement_status()["mode"]
    answer["weaker"] = sandbox.read_upload(
        folder, "input.bin", {"targets": [sys.argv[2]]}, reader=readers).message
    print(json.dumps(answer))

if __name__ == "__main__":
    main()
"""


def test_a_kernel_without_landlock_refuses_uploads_unless_the_operator_allows_it(folder):
    """On a kernel without Landlock (made real here by a seccomp filter that answers its
    syscall with ENOSYS) an upload is refused; ERRP_UPLOAD_ALLOW_UNCONFINED=1 reads it in
    the weaker sandbox, which, as the setting's name warns, then reaches server files."""
    import json
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[3]
    script = folder.parent / "without_landlock.py"
    script.write_text(_WITHOUT_LANDLOCK)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root / "platform"), str(root)])}
    env.pop("ERRP_UPLOAD_ALLOW_UNCONFINED", None)
    secret = folder.parent / "server_secret"
    secret.write_text("a server file")
    done = subprocess.run([sys.executable, str(script), str(folder), str(secret)], capture_output=True,
                          text=True, env=env, cwd=root, timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    answer = json.loads(done.stdout.strip().splitlines()[-1])
    assert answer["abi"] == 0 and answer["status"] == "refused"
    assert answer["refused"] == "confinement"
    assert answer["allowed"].startswith("unconfined")
    assert answer["weaker"] == f"reached: {secret}|saw {secret}|{secret}.planted"
    assert "upload readers: refused" in done.stderr  # said in the log, at ERROR
