"""Fixtures of the studies tests: a real Redis (the rate limiter's), small studies, and a
helper that builds the records a participant's browser would send."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _fast_password_hashing(settings):
    """Staff logins in these tests need no slow password hash."""
    settings.PASSWORD_HASHERS = ["django.contrib.auth.hashers.MD5PasswordHasher"]


@pytest.fixture(autouse=True)
def _study_rate_limits(redis_server):
    """Every studies test runs against the real Redis, with the limiter's counters reset."""
    from studies import ratelimit

    ratelimit.reset()
    yield
    ratelimit.reset()


@pytest.fixture(autouse=True)
def demo_study(request):
    """The demo study of the data migration (a transactional test elsewhere may have flushed
    the tables since the migrations ran)."""
    if "django_db" not in request.keywords:
        yield None
        return
    request.getfixturevalue("db")
    from studies.demo import ensure_demo
    from studies.models import Study

    ensure_demo(Study)
    yield Study.objects.get(slug="demo")


@pytest.fixture
def small_study(db):
    """A short study: two intervals, two trials each, at most 6 moves a trial, 2 practice."""
    from studies.models import Study

    return Study.objects.create(
        slug="small",
        title="Small study",
        intervals_s=[1.0, 0.5],
        trials_per_instance=2,
        max_moves_per_trial=6,
        practice_moves=2,
        lead_in_s=0.5,
        prolific_completion_code="C0DE42",
    )


@pytest.fixture
def started(small_study):
    """A session of ``small_study`` started through the service: ``(session, token)``."""
    from studies.services import session_start

    return session_start(study=small_study, source="anonymous")


@pytest.fixture
def browser_records():
    """``browser_records(session, ...)`` -> the records of a whole run, as the browser sends.

    Every planned move gets a response 300.04 ms after its onset (``correct`` when
    ``label="truth"``, alternately right and wrong when ``label="mixed"``, none when
    ``label=None``), then one survey per instance and a frame report per trial.
    """

    def build(session, *, label="truth", surveys=True, practice=True, start_seq=1):
        records, seq, onset = [], start_seq, 1000.0
        plan = session.plan
        units = []
        if practice:
            units.append(("practice", 0, 0, plan["practice"]))
        for i, inst in enumerate(plan["instances"]):
            for t, moves in enumerate(inst["trials"]):
                units.append(("main", i, t, moves))
        for phase, i, t, moves in units:
            for m, move in enumerate(moves):
                truth = "correct" if move["outcome"] == "correct" else "wrong"
                if label == "truth":
                    response = truth
                elif label == "mixed":
                    response = (
                        truth if m % 2 == 0 else ("wrong" if truth == "correct" else "correct")
                    )
                else:
                    response = None
                records.append(
                    {
                        "type": "move",
                        "seq": seq,
                        "phase": phase,
                        "instance": i,
                        "trial": t,
                        "move": m,
                        "onset": onset,
                        "scheduled": onset - 1.0,
                        "origin": 1.7e12,
                        "response": response,
                        "response_ts": None if response is None else onset + 300.04,
                        "extra_presses": 0,
                        "interrupted": False,
                    }
                )
                seq += 1
                onset += 1000.0
            records.append(
                {
                    "type": "frames",
                    "seq": seq,
                    "scope": "practice" if phase == "practice" else "instance",
                    "instance": i,
                    "trial": t,
                    "frames": 600,
                    "mean": 16.67,
                    "sd": 0.4,
                    "median": 16.67,
                    "p95": 17.1,
                    "max": 20.0,
                    "dropped": 1,
                    "late_onsets": 0,
                    "hidden": 0,
                }
            )
            seq += 1
        if surveys:
            for i in range(len(plan["instances"])):
                records.append(
                    {
                        "type": "survey",
                        "seq": seq,
                        "instance": i,
                        "answers": {
                            "comfort": 6 - i,
                            "able_all": i == 0,
                            "ideal_interval": "1.5-3.0 s",
                            "shorter_accuracy": 2,
                            "shorter_burden": 4,
                            "longer_accuracy": 4,
                            "longer_burden": 2,
                        },
                    }
                )
                seq += 1
        return records

    return build


@pytest.fixture
def paced():
    """``paced(session)``: date the session's start back by its plan's whole schedule, as if
    the participant had consented that long ago and watched every move on its pace.

    The server judges completion by when moves *arrive* (``studies.plausibility``); tests
    that post a whole run at once and are not about that rule use this instead of waiting.
    """
    from datetime import timedelta

    from studies.models import StudySession
    from studies.plausibility import earliest_offsets_s
    from studies.selectors import plan_index

    def backdate(session):
        span = max(earliest_offsets_s(plan_index(session)).values(), default=0.0)
        started = session.started_at - timedelta(seconds=span + 1.0)
        StudySession.objects.filter(pk=session.pk).update(started_at=started)
        session.started_at = started
        return session

    return backdate
