"""Readers that behave as a reader fed a hostile file might (used by test_upload_sandbox.py
through ``recordings.sandbox.read_to_fif(..., reader="module:function")``)."""

from __future__ import annotations

import time

import numpy as np


def hungry(path, **kwargs):
    """Allocates far more than any budget: 64 GiB."""
    block = np.ones((8, 1024, 1024, 1024), dtype=np.float64)
    return block  # never reached


def slow(path, **kwargs):
    time.sleep(60)


def crashing(path, **kwargs):
    import os

    os._exit(7)


def leaky(path, **kwargs):
    raise RuntimeError(f"cannot parse {path}: root:x:0:0 (a file's contents)")


def snooping(path, *, targets=(), **kwargs):
    """Tries to open each of ``targets`` (server files, another upload's files, folders to
    list), to see whether they exist, and to plant files beside them; says what it managed in a RecordingError (the one message the
    parent passes on), so a test sees whether confinement held."""
    import os

    from eeg.io import RecordingError

    reached = []
    for target in targets:
        try:
            if os.path.isdir(target):
                os.listdir(target)
            else:
                with open(target, "rb") as handle:
                    handle.read(1)
            reached.append(target)
        except OSError:
            pass
    for target in targets:  # even whether it exists (stat, which Landlock does not govern)
        if os.path.lexists(target):
            reached.append(f"saw {target}")
    for target in targets:  # writing outside: a new file beside a server file
        try:
            with open(f"{target}.planted", "wb"):
                reached.append(f"{target}.planted")
        except OSError:
            pass
    raise RecordingError(path, "reached: " + "|".join(reached))


def vandal(path, **kwargs):
    """Tries to change the upload it reads (truncate, overwrite, delete, rename) and says
    which worked."""
    import os

    from eeg.io import RecordingError

    changed = []
    attempts = {
        "truncate": lambda: os.truncate(path, 0),
        "overwrite": lambda: open(path, "r+b").write(b"y"),  # noqa: SIM115
        "delete": lambda: os.remove(path),
        "rename": lambda: os.rename(path, f"{path}.moved"),
        "link": lambda: os.symlink("/etc/passwd", os.path.join(os.path.dirname(path), "l")),
    }
    for what, attempt in attempts.items():
        try:
            attempt()
            changed.append(what)
        except OSError:
            pass
    raise RecordingError(path, "changed: " + "|".join(changed))


def calling_out(path, *, port: int = 0, **kwargs):
    """Tries to reach a server on this machine over TCP and UDP (a reader made to leak what
    it read); says which worked."""
    import socket

    from eeg.io import RecordingError

    reached = []
    try:
        with socket.socket() as tcp:
            tcp.settimeout(2)
            tcp.connect(("127.0.0.1", port))
            reached.append("tcp")
    except Exception:  # noqa: BLE001 - refused, whatever way
        pass
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
            udp.sendto(b"leak", ("127.0.0.1", port))
            reached.append("udp sent")
    except Exception:  # noqa: BLE001 - refused, whatever way
        pass
    raise RecordingError(path, "reached: " + "|".join(reached))
