"""A participant token in hostile hands: a bot that posts every planned move at once gets no
completion code (and is flagged for staff), and a flood of timing reports is refused."""

from __future__ import annotations

import json

import pytest

from studies.models import StudySession, TimingReport

pytestmark = pytest.mark.django_db


def _post(client, slug, path, body, token):
    return client.post(
        f"/study/{slug}/api/{path}",
        data=json.dumps(body),
        content_type="application/json",
        HTTP_AUTHORIZATION=f"Bearer {token}",
    )


def test_a_bot_that_posts_every_move_at_once_gets_no_completion_code(
    client, admin_client, started, browser_records, paced
):
    session, token = started
    paced(session)  # the server's clock would refuse it anyway: this is the browser's check
    records = browser_records(session)
    for record in records:
        if record["type"] == "move":  # every move at the same instant, as a script posts them
            record["onset"] = record["scheduled"] = 0.0
            if record["response_ts"] is not None:
                record["response_ts"] = 300.0
    assert (
        _post(client, "small", "records", {"batch": 1, "records": records}, token).status_code
        == 200
    )
    answer = _post(client, "small", "complete", {}, token)
    assert answer.status_code == 422 and answer.json()["error"] == "implausible"
    assert "completion" not in answer.json()  # no completion code or link
    session.refresh_from_db()
    assert session.status == StudySession.Status.IN_PROGRESS
    assert any("faster than half their schedule" in r for r in session.implausible), (
        session.implausible
    )
    page = admin_client.get("/staff/studies/small/").content.decode()
    assert "suspicious (completion refused)" in page


def test_a_person_on_the_schedule_completes(client, started, browser_records, paced):
    session, token = started
    paced(session)
    records = browser_records(session)
    assert (
        _post(client, "small", "records", {"batch": 1, "records": records}, token).status_code
        == 200
    )
    answer = _post(client, "small", "complete", {}, token)
    assert answer.status_code == 200, answer.content
    session.refresh_from_db()
    assert session.status == StudySession.Status.COMPLETED and session.implausible == []


def test_a_flood_of_timing_reports_is_refused_and_stores_nothing_more(client, started):
    from studies.services import timing_report_budget

    session, token = started
    budget = timing_report_budget(session)

    def frames(seq):
        return {
            "type": "frames", "seq": seq, "scope": "instance", "instance": 0, "trial": 0,
            "frames": 60, "mean": 16.7, "sd": 0.3, "median": 16.7, "p95": 17.0, "max": 18.0,
            "dropped": 0, "late_onsets": 0, "hidden": 0,
        }  # fmt: skip

    first = [frames(seq) for seq in range(1, budget + 1)]
    ok = _post(client, "small", "records", {"batch": 1, "records": first}, token)
    assert ok.status_code == 200, ok.content
    more = _post(client, "small", "records", {"batch": 2, "records": [frames(budget + 1)]}, token)
    assert more.status_code == 400 and "too many timing reports" in more.content.decode()
    assert TimingReport.objects.filter(session=session).count() == budget


def test_timing_statistics_are_the_same_whether_sent_in_one_batch_or_many(
    started, browser_records, small_study
):
    from studies import services
    from studies.validation import parse_batch

    session, _ = started
    records = browser_records(session)
    _, parsed = parse_batch({"batch": 1, "records": records})
    services.records_ingest(session=session, batch=1, records=parsed)
    whole = StudySession.objects.get(pk=session.pk)

    other, _ = services.session_start(study=small_study, source="anonymous")
    records = browser_records(other)
    thirds = [records[i::3] for i in range(3)]  # interleaved: reports arrive out of order
    for batch, part in enumerate(thirds, 1):
        _, parsed = parse_batch({"batch": batch, "records": part})
        services.records_ingest(session=other, batch=batch, records=parsed)
    pieces = StudySession.objects.get(pk=other.pk)
    for field in (
        "frames", "frame_interval_mean_ms", "frame_interval_sd_ms", "frame_interval_p95_ms",
        "frame_interval_max_ms", "refresh_hz", "dropped_frames", "late_onsets", "hidden_count",
        "browser", "os", "timer_resolution_ms", "poor_timing",
    ):  # fmt: skip
        assert getattr(pieces, field) == getattr(whole, field), field


def _ingest_all(session, records):
    from studies import services
    from studies.validation import parse_batch

    _, parsed = parse_batch({"batch": 1, "records": records})
    services.records_ingest(session=session, batch=1, records=parsed)


def _start_back(session, seconds):
    from datetime import timedelta

    started = session.started_at - timedelta(seconds=seconds)
    StudySession.objects.filter(pk=session.pk).update(started_at=started)
    session.started_at = started


def test_the_server_clock_bound_is_half_the_plans_own_schedule(small_study, browser_records):
    """Moves that reached the server 3 s before half their earliest time are refused; 3 s
    after it they pass: the bound comes from this session's plan, not from a constant."""
    from studies import services
    from studies.plausibility import SCHEDULE_SLACK, earliest_offsets_s
    from studies.selectors import plan_index

    spans = []
    for margin, completes in ((-3.0, False), (3.0, True)):
        session, _ = services.session_start(study=small_study, source="anonymous")
        span = max(earliest_offsets_s(plan_index(session)).values())
        spans.append(span)
        _ingest_all(session, browser_records(session))  # all of it now
        _start_back(session, SCHEDULE_SLACK * span + margin)
        if completes:
            assert services.session_complete(session=session).status == "completed"
        else:
            with pytest.raises(services.Implausible) as refused:
                services.session_complete(session=session)
            assert "reached the server before their schedule" in refused.value.reasons[0]
    assert all(span > 8 for span in spans)  # two paces, two trials of up to 6 moves, practice


def test_a_fast_plan_has_a_small_minimum(db, browser_records):
    """A study whose whole schedule is a couple of seconds (a quick pilot, a test) completes
    at once: half its schedule is inside the tolerance for clocks."""
    from studies import services
    from studies.models import Study
    from studies.plausibility import ARRIVAL_TOLERANCE_S, SCHEDULE_SLACK, earliest_offsets_s
    from studies.selectors import plan_index

    study = Study.objects.create(
        slug="quick", title="Quick", intervals_s=[0.5], trials_per_instance=1,
        max_moves_per_trial=4, practice_moves=0,
    )  # fmt: skip
    session, _ = services.session_start(study=study, source="anonymous")
    span = max(earliest_offsets_s(plan_index(session)).values())
    assert SCHEDULE_SLACK * span <= ARRIVAL_TOLERANCE_S
    _ingest_all(session, browser_records(session))
    assert services.session_complete(session=session).status == "completed"


def test_late_moves_are_never_held_against_a_session(started, browser_records):
    """An outage: every move arrives long after its schedule (the start dated back an hour)."""
    from studies import services

    session, _ = started
    _ingest_all(session, browser_records(session))
    _start_back(session, 3600)
    assert services.session_complete(session=session).status == "completed"
