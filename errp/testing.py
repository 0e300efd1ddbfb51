"""Pytest plugin of ErrP Lab: isolation of the test run and fixtures for the real processes.

Loaded with ``-p errp.testing`` (pyproject ``addopts``) so that it is imported *before*
pytest-django reads the Django settings: at import it points ``ERRP_VAR_DIR`` at a fresh
temporary folder and ``REDIS_URL`` at a free loopback port, so a test run never touches the
``var/`` folder or the Redis of a ``make run`` going on beside it. Under pytest-xdist
(``make test`` runs ``-n 2 --dist loadfile``) every worker is a process of its own that
imports this module, so each gets its own var folder, Redis, test database (pytest-django
suffixes its name) and ports (``errp.processes.free_port`` hands each worker its own range);
:func:`pytest_xdist_make_scheduler` keeps a module on one worker, the rig's LSL modules
together.

Fixtures (all start real processes, on loopback, and stop them by pid):

``redis_server``   a private ``redis-server`` on the port of ``REDIS_URL`` (session).
``celery_worker``  one Celery worker of the platform's app, on the test database (session).
``daphne_server``  Daphne serving the ASGI app; yields its base URL (session).
``browser``        headless Debian Chromium driven by Playwright (module); ``page`` per test.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from errp.paths import put_on_path
from errp.processes import (
    free_port,
    platform_env,
    redis_process,
    told_queues,
    web_process,
    worker_process,
)

# --- isolation, at import time (before Django settings are read) ---------------------------
TEST_VAR_DIR = Path(tempfile.mkdtemp(prefix="errp-test-var-"))
TEST_REDIS_PORT = free_port()
os.environ["ERRP_VAR_DIR"] = str(TEST_VAR_DIR)
os.environ["REDIS_URL"] = f"redis://127.0.0.1:{TEST_REDIS_PORT}/0"
os.environ["ERRP_RIG_OUTBOX"] = str(TEST_VAR_DIR / "rig-outbox")  # never the user's own
os.environ.setdefault("DJANGO_SETTINGS_MODULE", "config.settings")
os.environ.pop("DJANGO_DEBUG", None)
os.environ["ERRP_TEST_FAST_PASSWORD_HASHER"] = "1"  # processes started by tests inherit it
put_on_path()  # the Django apps, before pytest-django reads the settings

RESTARTED_REDIS: list = []
"""Redis processes a fault test started in place of the session's one; stopped with it."""

CHROMIUM = os.environ.get("ERRP_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]


def pytest_unconfigure(config: pytest.Config) -> None:
    shutil.rmtree(TEST_VAR_DIR, ignore_errors=True)


SHARED_GROUPS = {"tests/rig/": "lsl"}
"""Folders whose modules share something machine-wide and so run one after the other in one
pytest-xdist group: the rig's LSL streams are visible to every process of the machine."""


def scope_of(module: str) -> str:
    """The pytest-xdist scope of a test module: its own path, or its shared group's name."""
    return next((g for prefix, g in SHARED_GROUPS.items() if module.startswith(prefix)), module)


@pytest.hookimpl(tryfirst=True, optionalhook=True)
def pytest_xdist_make_scheduler(config: pytest.Config, log):
    """Under ``-n N --dist loadfile`` (``make test``): xdist's file scheduling, with the
    modules of :data:`SHARED_GROUPS` in one scope. A module's tests stay on one worker, so
    its module fixtures start once; each worker is a process with its own var folder, Redis
    port, database and processes (this module's import-time isolation)."""
    if config.getvalue("dist") != "loadfile":
        return None
    from xdist.scheduler import LoadFileScheduling

    class ModuleScheduling(LoadFileScheduling):
        def _split_scope(self, nodeid: str) -> str:
            return scope_of(super()._split_scope(nodeid))

    return ModuleScheduling(config, log)


def _test_database_url() -> str:
    """URL of the database pytest-django created, for processes started by the tests."""
    from django.db import connection

    settings_dict = connection.settings_dict
    name = settings_dict["NAME"]
    if connection.vendor == "sqlite":  # Django's backend or core.sqlite_backend
        if not name or str(name).startswith(("file:memorydb", ":memory:")):
            raise RuntimeError(
                "the test database is in memory: processes started by tests cannot share it. "
                "Use the 'transactional_db' fixture with DATABASES TEST NAME set to a file."
            )
        return f"sqlite:///{name}"
    user = settings_dict.get("USER") or ""
    password = settings_dict.get("PASSWORD") or ""
    auth = f"{user}:{password}@" if password else (f"{user}@" if user else "")
    host = settings_dict.get("HOST") or "127.0.0.1"
    port = settings_dict.get("PORT") or 5432
    return f"postgres://{auth}{host}:{port}/{name}"


@pytest.fixture(scope="session")
def redis_server() -> Iterator[str]:
    """A private Redis for the whole test session; yields its URL."""
    process = redis_process(TEST_REDIS_PORT, TEST_VAR_DIR / "redis").start(timeout=20)
    try:
        yield os.environ["REDIS_URL"]
    finally:
        process.stop()
        for restarted in RESTARTED_REDIS:
            restarted.stop()


@pytest.fixture(scope="session")
def process_env(redis_server, django_db_setup, django_db_blocker) -> dict[str, str]:
    """The environment of processes started by tests: test Redis, test database, test var."""
    with django_db_blocker.unblock():
        database_url = _test_database_url()
    return platform_env({"REDIS_URL": redis_server, "DATABASE_URL": database_url})


def job_queues() -> list[str]:
    """Every job queue, as the platform tells them (``manage.py job_queues``, in-process)."""
    import io

    from django.core.management import call_command

    told = io.StringIO()
    call_command("job_queues", stdout=told)
    return list(told_queues(told.getvalue()))


@pytest.fixture(scope="session")
def celery_worker(process_env) -> Iterator[str]:
    """One real Celery worker consuming the platform's queues; yields its node-name prefix."""
    process = worker_process(
        TEST_VAR_DIR / "worker", process_env, name="testworker", queues=",".join(job_queues())
    )
    process.start(timeout=90)
    try:
        yield "testworker"
    finally:
        process.stop()


@pytest.fixture(scope="session")
def daphne_server(process_env) -> Iterator[str]:
    """Daphne serving the platform on a free loopback port; yields ``http://127.0.0.1:PORT``."""
    port = free_port()
    process = web_process(port, TEST_VAR_DIR / "web", process_env).start(timeout=60)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        process.stop()


@pytest.fixture(scope="module")
def browser():
    """Headless Debian Chromium under Playwright (never a downloaded browser build).

    Module scope, not session: Playwright's sync API keeps an asyncio loop running in the main
    thread while it is open, which breaks ``async_to_sync`` in later, unrelated tests.
    """
    if not Path(CHROMIUM).exists():
        pytest.fail(f"Chromium is not at {CHROMIUM}: run 'make test', which installs it")
    from playwright.sync_api import sync_playwright

    # Playwright's sync API keeps an event loop running in this thread; Django would then
    # refuse the ORM calls of the test itself. They are plain blocking calls: allow them.
    os.environ["DJANGO_ALLOW_ASYNC_UNSAFE"] = "true"
    with sync_playwright() as playwright:
        instance = playwright.chromium.launch(
            executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS
        )
        try:
            yield instance
        finally:
            instance.close()


@pytest.fixture
def page(browser):
    context = browser.new_context()
    tab = context.new_page()
    try:
        yield tab
    finally:
        context.close()


def staff_session_cookie(username: str = "health-staff") -> str:
    """A ``Cookie`` header value logging a (new) staff user in, for requests to a real
    server (Daphne) that the Django test client cannot make."""
    from django.contrib.auth import get_user_model
    from django.contrib.sessions.backends.db import SessionStore

    user, _ = get_user_model().objects.get_or_create(
        username=username, defaults={"is_staff": True, "is_superuser": True}
    )
    session = SessionStore()
    session["_auth_user_id"] = str(user.pk)
    session["_auth_user_backend"] = "django.contrib.auth.backends.ModelBackend"
    session["_auth_user_hash"] = user.get_session_auth_hash()
    session.create()
    return f"sessionid={session.session_key}"


def bids_validator_command() -> list[str] | None:
    """The official BIDS validator's command, when installed (``bids-validator-deno``, one of
    the dev tools ``make test`` installs), else None: the tests of the BIDS exports run it."""
    for name in ("bids-validator-deno", "bids-validator"):
        found = shutil.which(name) or shutil.which(name, path=str(Path(sys.executable).parent))
        if found:
            return [found]
    return None
