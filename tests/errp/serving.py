"""Start ``errp serve`` as a user does, for the tests of the supervisor and of deployments."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

ERRP = Path(sys.executable).parent / "errp"


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie does not count)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def start_serve(
    var: Path, *args: str, env: dict[str, str] | None = None, timeout: float = 150.0
) -> subprocess.Popen:
    """``errp serve ARGS`` with its state in ``var`` (output in ``var/serve.out``), returned
    once it says it is running.

    ``env``: the environment (default: this one without ``DATABASE_URL`` and ``REDIS_URL``,
    so ``errp serve`` uses its own SQLite and private Redis).
    """
    if env is None:
        env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "REDIS_URL")}
    var.mkdir(parents=True, exist_ok=True)
    out = open(var / "serve.out", "a")  # noqa: SIM115 - the child writes it
    serve = subprocess.Popen(
        [str(ERRP), "serve", *args], env={**env, "ERRP_VAR_DIR": str(var)},
        stdout=out, stderr=subprocess.STDOUT, start_new_session=True,
    )  # fmt: skip
    out.close()
    deadline = time.monotonic() + timeout
    while "Press Ctrl-C" not in (var / "serve.out").read_text():
        assert serve.poll() is None, (var / "serve.out").read_text()
        assert time.monotonic() < deadline, (var / "serve.out").read_text()
        time.sleep(0.3)
    return serve
