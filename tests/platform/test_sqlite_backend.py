"""``core.sqlite_backend``: SQLite transactions take turns through a ``flock`` beside the
database file, so a waiting writer starts the moment the one before commits (no busy-handler
sleeps), and one that waits too long gets SQLite's own "database is locked"."""

import threading
import time

import pytest
from django.db import OperationalError, connection, connections, transaction

pytestmark = pytest.mark.django_db(transaction=True)


@pytest.fixture(autouse=True)
def _sqlite_only():
    if connection.vendor != "sqlite":
        pytest.skip("the writer turns are SQLite's")


def _in_thread(work, results: dict, key: str) -> threading.Thread:
    def run():
        try:
            results[key] = work()
        except Exception as error:  # noqa: BLE001 - the test reads it
            results[key] = error
        finally:
            connections.close_all()

    thread = threading.Thread(target=run)
    thread.start()
    return thread


def test_a_waiting_transaction_starts_as_soon_as_the_one_before_commits():
    from studies.models import Study

    assert connection.settings_dict["ENGINE"] == "core.sqlite_backend"
    results: dict = {}
    holding = threading.Event()

    def first():
        with transaction.atomic():
            Study.objects.create(slug="first", title="First", intervals_s=[1.0])
            holding.set()
            time.sleep(0.4)
        return time.monotonic()

    def second():
        holding.wait(5)
        with transaction.atomic():
            started = time.monotonic()
            Study.objects.create(slug="second", title="Second", intervals_s=[1.0])
        return started

    threads = [_in_thread(first, results, "first"), _in_thread(second, results, "second")]
    for thread in threads:
        thread.join(30)
    committed, started = results["first"], results["second"]
    assert isinstance(committed, float) and isinstance(started, float), results
    assert started >= committed - 0.001  # it waited for the turn ...
    assert started - committed < 0.05  # ... and took it at once (SQLite's handler: up to 0.1 s)
    assert set(Study.objects.values_list("slug", flat=True)) >= {"first", "second"}


def test_a_transaction_that_waits_past_the_timeout_is_told_the_database_is_locked(settings):
    from studies.models import Study

    results: dict = {}
    holding, release = threading.Event(), threading.Event()

    def holder():
        with transaction.atomic():
            Study.objects.create(slug="holder", title="Holder", intervals_s=[1.0])
            holding.set()
            release.wait(10)

    def impatient():
        holding.wait(5)
        mine = connections["default"]  # this thread's own connection: a copy of its settings
        options = {**mine.settings_dict["OPTIONS"], "timeout": 0.3}
        mine.settings_dict = {**mine.settings_dict, "OPTIONS": options}
        started = time.monotonic()
        try:
            with transaction.atomic():
                Study.objects.create(slug="late", title="Late", intervals_s=[1.0])
        except OperationalError as error:
            return str(error), time.monotonic() - started
        return "no error", 0.0

    first = _in_thread(holder, results, "holder")
    second = _in_thread(impatient, results, "impatient")
    second.join(30)
    release.set()
    first.join(30)
    message, waited = results["impatient"]
    assert "database is locked" in message
    assert 0.25 < waited < 5
    assert not Study.objects.filter(slug="late").exists()


def test_the_turn_is_the_flock_beside_the_database_held_from_begin_to_commit():
    import fcntl

    path = f"{connection.settings_dict['NAME']}.writer-turn"
    with open(path, "a+b") as other:  # another open file: as another process would hold it

        def turn_is_free() -> bool:
            try:
                fcntl.flock(other.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return False
            fcntl.flock(other.fileno(), fcntl.LOCK_UN)
            return True

        assert turn_is_free()
        with transaction.atomic():
            assert not turn_is_free()  # taken at BEGIN ...
            with transaction.atomic():  # a savepoint takes nothing more
                assert not turn_is_free()
        assert turn_is_free()  # ... given back at COMMIT
        with pytest.raises(ZeroDivisionError), transaction.atomic():
            assert not turn_is_free()
            _ = 1 / 0
        assert turn_is_free()  # and at ROLLBACK
