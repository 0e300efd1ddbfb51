"""The study's writes: admission, plans from the games package, counterbalancing, one take per
person, idempotent ingestion, completion, resume and abandonment."""

from __future__ import annotations

from datetime import timedelta
from decimal import Decimal
from itertools import permutations

import pytest
from django.core.exceptions import ValidationError
from django.utils import timezone

from studies import services
from studies.keys import participant_key, token_hash
from studies.models import (
    BatchReceipt,
    ConsentRefusal,
    MoveEvent,
    Participant,
    Study,
    StudySession,
    SurveyResponse,
)
from studies.validation import parse_batch

pytestmark = pytest.mark.django_db


def test_the_demo_study_is_created_once_and_matches_the_games_maze(demo_study):
    from games import maze
    from studies.demo import ensure_demo

    assert ensure_demo(Study) is False  # idempotent: the migration may run on a filled db
    assert Study.objects.filter(slug="demo").count() == 1
    demo = demo_study
    demo.full_clean()
    assert demo.is_active and demo.intervals_s == [1.5, 1.0, 0.5]
    assert demo.maze == {
        "layout": list(maze.LAYOUT),
        "start": list(maze.START),
        "target": list(maze.TARGET),
    }
    assert (demo.key_correct, demo.key_wrong) == ("j", "f")
    assert [item["key"] for item in demo.survey_items][:3] == [
        "comfort",
        "able_all",
        "ideal_interval",
    ]


def test_the_plan_is_the_games_agent_in_the_games_maze(small_study):
    """Moves come from ObservedAgent on the real env: each outcome is the env's oracle."""
    import games

    session, _ = services.session_start(study=small_study, source="anonymous")
    env = games.make("maze").unwrapped
    env.reset()
    outcomes = []
    for inst in session.plan["instances"]:
        for moves in inst["trials"]:
            assert 1 <= len(moves) <= small_study.max_moves_per_trial
            assert moves[0]["from"] == small_study.maze["start"]
            for before, after in zip(moves, moves[1:], strict=False):
                assert after["from"] == before["to"]
            for move in moves:
                env.set_state(tuple(move["from"]))
                assert env.classify(move["action"]) == move["outcome"]
                _, _, _, _, info = env.step(move["action"])
                assert list(env.symbolic_state()) == move["to"]
                assert info["bumped"] == (move["outcome"] == "omission")
                outcomes.append(move["outcome"])
    assert len(session.plan["practice"]) == small_study.practice_moves
    assert sorted(session.order) == sorted(small_study.intervals_s)
    assert session.planned_moves() == sum(
        len(t) for inst in session.plan["instances"] for t in inst["trials"]
    )


def test_p_correct_is_honoured_and_wrong_moves_include_wall_bumps(db):
    study = Study.objects.create(slug="long", title="Long", max_moves_per_trial=100)
    outcomes = []
    for _ in range(4):
        session, _ = services.session_start(study=study, source="anonymous")
        outcomes += [
            m["outcome"] for inst in session.plan["instances"] for t in inst["trials"] for m in t
        ]
    share = outcomes.count("correct") / len(outcomes)
    assert 0.74 < share < 0.86, share  # p_correct = 0.8 over about 1500 moves
    assert outcomes.count("omission") > 0 and outcomes.count("commission") > 0


def test_orders_are_counterbalanced_over_every_permutation(db):
    study = Study.objects.create(slug="cb", title="Counterbalanced", max_moves_per_trial=3)
    orders = []
    for _ in range(12):
        session, _ = services.session_start(study=study, source="anonymous")
        orders.append(tuple(session.order))
    expected = [tuple(p) for p in permutations([1.5, 1.0, 0.5])]
    assert sorted(set(orders)) == sorted(expected)
    assert all(orders.count(order) == 2 for order in expected)


def test_abandoned_sessions_free_their_order_for_the_next_participant(db):
    study = Study.objects.create(
        slug="cb2", title="Counterbalanced", intervals_s=[1.0, 0.5], max_moves_per_trial=3
    )
    first, _ = services.session_start(study=study, source="anonymous")
    StudySession.objects.filter(pk=first.pk).update(status=StudySession.Status.ABANDONED)
    second, _ = services.session_start(study=study, source="anonymous")
    assert second.counterbalance == first.counterbalance


def test_a_worker_cannot_take_a_study_twice_and_is_stored_only_as_an_hmac(small_study, settings):
    key = participant_key(source="prolific", worker_id="5f1a2b3c4d5e6f7a8b9c0d1e")
    session, token = services.session_start(study=small_study, source="prolific", key=key)
    with pytest.raises(services.AlreadyParticipated) as raised:
        services.session_start(study=small_study, source="prolific", key=key)
    assert raised.value.participant.session == session
    participant = Participant.objects.get()
    assert participant.key == key and len(key) == 64
    assert "5f1a2b3c4d5e6f7a8b9c0d1e" not in str(
        list(Participant.objects.values()) + list(StudySession.objects.values())
    )
    # Same id, other secret: another key (the key depends on the server's secret).
    settings.STUDIES_KEY_SECRET = "another-secret"
    assert participant_key(source="prolific", worker_id="5f1a2b3c4d5e6f7a8b9c0d1e") != key
    # The token itself is not stored, only its hash.
    assert StudySession.objects.get().token_hash == token_hash(token) != token


def test_records_are_stored_once_however_often_a_batch_arrives(started, browser_records):
    session, _ = started
    records = browser_records(session)[:12]
    batch, parsed = parse_batch({"batch": 1, "records": records})
    first = services.records_ingest(session=session, batch=batch, records=parsed)
    again = services.records_ingest(session=session, batch=batch, records=parsed)
    assert (first.stored, first.duplicates) == (12, 0)
    assert (again.stored, again.duplicates) == (0, 12)
    assert again.acked == [r["seq"] for r in records]
    receipt = BatchReceipt.objects.get(session=session, batch=1)
    assert receipt.deliveries == 2 and receipt.stored == 12
    # The same move under a new sequence number (a second device) is a duplicate too.
    move = dict(records[3], seq=500)
    _, reparsed = parse_batch({"batch": 2, "records": [move]})
    third = services.records_ingest(session=session, batch=2, records=reparsed)
    assert third.duplicates == 1
    assert MoveEvent.objects.filter(session=session).count() == sum(
        r["type"] == "move" for r in records
    )


def test_ground_truth_and_latency_are_the_servers(started, browser_records):
    session, _ = started
    records = [r for r in browser_records(session) if r["type"] == "move"][:5]
    _, parsed = parse_batch({"batch": 1, "records": records})
    services.records_ingest(session=session, batch=1, records=parsed)
    for event in MoveEvent.objects.filter(session=session):
        planned = (
            session.plan["practice"][event.move]
            if event.phase == "practice"
            else session.plan["instances"][event.instance]["trials"][event.trial][event.move]
        )
        assert event.outcome == planned["outcome"] and event.action == planned["action"]
        assert event.correct == (planned["outcome"] == "correct")
        assert event.latency_ms == Decimal("300.0")  # 300.04 ms, kept at 0.1 ms
        assert event.response_ts_ms - event.onset_ms == pytest.approx(300.04)


def test_moves_outside_the_plan_reject_the_whole_batch(started, browser_records):
    from studies.validation import PayloadError

    session, _ = started
    records = browser_records(session)[:3]
    records.append(dict(records[0], seq=99, phase="main", instance=0, trial=0, move=999))
    _, parsed = parse_batch({"batch": 1, "records": records})
    with pytest.raises(PayloadError) as raised:
        services.records_ingest(session=session, batch=1, records=parsed)
    assert raised.value.field == "records[3].move"
    assert MoveEvent.objects.count() == 0


def test_completion_needs_every_move_and_every_survey(started, browser_records, paced):
    session, _ = started
    paced(session)
    records = browser_records(session)
    last_survey = records.pop()
    _, parsed = parse_batch({"batch": 1, "records": records[:150]})
    services.records_ingest(session=session, batch=1, records=parsed)
    if records[150:]:
        _, parsed = parse_batch({"batch": 2, "records": records[150:]})
        services.records_ingest(session=session, batch=2, records=parsed)
    with pytest.raises(services.Incomplete) as raised:
        services.session_complete(session=session)
    assert raised.value.missing_moves == 0
    assert raised.value.missing_surveys == [last_survey["instance"]]
    _, parsed = parse_batch({"batch": 3, "records": [last_survey]})
    services.records_ingest(session=session, batch=3, records=parsed)
    done = services.session_complete(session=session)
    assert done.status == StudySession.Status.COMPLETED and done.completed_at
    assert services.session_complete(session=session).status == "completed"  # idempotent
    # A late duplicate is acknowledged; a new move is refused.
    again = services.records_ingest(session=session, batch=3, records=parsed)
    assert again.duplicates == 1
    assert SurveyResponse.objects.filter(session=session).count() == session.n_instances


def test_timing_reports_set_the_session_stats_and_flag_poor_timing(started, browser_records):
    session, _ = started
    env = {
        "type": "env",
        "seq": 900,
        "user_agent": "Mozilla/5.0 (X11; Linux x86_64) Chrome/124.0 Safari/537.36",
        "browser": "",
        "os": "",
        "coi": True,
        "timer_res_ms": 0.005,
        "refresh_hz": 60.0,
    }
    frames = [r for r in browser_records(session) if r["type"] == "frames"]
    _, parsed = parse_batch({"batch": 1, "records": [env, *frames]})
    services.records_ingest(session=session, batch=1, records=parsed)
    session.refresh_from_db()
    assert session.browser == "Chrome 124" and session.os == "Linux"
    assert session.cross_origin_isolated is True
    assert session.refresh_hz == pytest.approx(60.0, abs=0.1)
    assert session.frames == 600 * sum(1 for f in frames if f["scope"] == "instance")
    assert session.poor_timing is False, session.timing_notes

    jittery = dict(frames[-1], seq=901, sd=9.0, dropped=200)
    _, parsed = parse_batch({"batch": 2, "records": [jittery]})
    services.records_ingest(session=session, batch=2, records=parsed)
    session.refresh_from_db()
    assert session.poor_timing is True
    assert any("frame-interval SD" in note for note in session.timing_notes)


def test_resume_rotates_the_token_and_abandonment_follows_the_window(started):
    session, token = started
    new = services.session_resume(session=session)
    session.refresh_from_db()
    assert new != token and session.token_hash == token_hash(new) and session.resumes == 1

    StudySession.objects.filter(pk=session.pk).update(
        last_seen_at=timezone.now() - timedelta(minutes=session.study.resume_window_minutes + 1)
    )
    session.refresh_from_db()
    with pytest.raises(services.SessionClosed):
        services.session_resume(session=session)
    session.refresh_from_db()
    assert session.status == StudySession.Status.ABANDONED


def test_stale_sessions_are_expired_in_bulk(small_study):
    fresh, _ = services.session_start(study=small_study, source="anonymous")
    stale, _ = services.session_start(study=small_study, source="anonymous")
    StudySession.objects.filter(pk=stale.pk).update(
        last_seen_at=timezone.now() - timedelta(hours=2)
    )
    assert services.sessions_expire_stale() == 1
    assert StudySession.objects.get(pk=stale.pk).status == "abandoned"
    assert StudySession.objects.get(pk=fresh.pk).status == "in_progress"


def test_declining_keeps_only_the_refusal(small_study):
    services.consent_refusal_record(study=small_study, source="prolific")
    assert ConsentRefusal.objects.filter(study=small_study, source="prolific").count() == 1
    assert Participant.objects.count() == 0 and StudySession.objects.count() == 0


def test_a_participant_can_be_erased(started):
    session, _ = started
    assert services.participant_erase(study=session.study, key=session.participant.key) == 1
    assert StudySession.objects.count() == 0


def test_study_configuration_is_validated():
    study = Study(
        slug="bad",
        title="Bad",
        intervals_s=[0.05],
        key_correct="j",
        key_wrong="j",
        p_correct=1.5,
        maze={"layout": ["000", "010", "000"], "start": [1, 1], "target": [0, 0]},
        survey_items=[{"key": "x", "type": "likert", "text": "?", "min": 3, "max": 1}],
    )
    with pytest.raises(ValidationError) as raised:
        study.full_clean()
    fields = raised.value.message_dict
    for name in ("intervals_s", "key_wrong", "p_correct", "maze", "survey_items"):
        assert name in fields, fields


def test_staff_find_and_erase_a_workers_data_by_their_id(small_study, capsys):
    from django.core.management import call_command

    key = participant_key(source="prolific", worker_id="PID-TO-DELETE")
    services.session_start(study=small_study, source="prolific", key=key)
    call_command("study_participant_key", source="prolific", worker_id="PID-TO-DELETE")
    out = capsys.readouterr().out
    assert key in out and "found in study small" in out
    call_command(
        "study_participant_key",
        source="prolific",
        worker_id="PID-TO-DELETE",
        study="small",
        erase=True,
    )
    assert "erased 1" in capsys.readouterr().out
    assert not Participant.objects.filter(key=key).exists()
    call_command("studies_expire")
    assert "0 session(s)" in capsys.readouterr().out
