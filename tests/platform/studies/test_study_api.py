"""The participant API over HTTP: bearer tokens, validation with named fields, sizes, rate
limits, idempotent batches and completion."""

from __future__ import annotations

import json

import pytest

from studies.models import MoveEvent, StudySession

pytestmark = pytest.mark.django_db


def auth(token: str) -> dict:
    return {"HTTP_AUTHORIZATION": f"Bearer {token}"}


def post(client, slug, path, body, token, **extra):
    data = body if isinstance(body, bytes | str) else json.dumps(body)
    return client.post(
        f"/study/{slug}/api/{path}",
        data=data,
        content_type=extra.pop("content_type", "application/json"),
        **auth(token),
        **extra,
    )


def test_the_session_shows_the_plan_without_the_ground_truth(client, started):
    session, token = started
    response = client.get("/study/small/api/session?resume=1", **auth(token))
    assert response.status_code == 200
    assert "no-store" in response["Cache-Control"]
    data = response.json()
    assert data["session"] == str(session.public_id) and data["status"] == "in_progress"
    assert data["study"]["keys"] == {"correct": "j", "wrong": "f"}
    first_trial = data["plan"]["instances"][0]["trials"][0]
    assert set(first_trial[0]) == {"from", "to"}  # no outcome, no action
    assert "outcome" not in json.dumps(data["plan"])
    assert data["maze"]["layout"] == session.study.maze["layout"]
    assert data["maze"]["colours"]["agent"].startswith("#")
    assert data["progress"] == {
        "held": {},
        "surveys": [],
        "next_seq": 1,
        "next_batch": 1,
        "moves_held": 0,
        "moves_planned": session.planned_moves(),
    }
    session.refresh_from_db()
    assert session.resumes == 0  # the first load is no resume
    env = {"type": "env", "seq": 1, "coi": True, "timer_res_ms": 0.005}
    post(client, "small", "records", {"batch": 1, "records": [env]}, token)
    client.get("/study/small/api/session?resume=1", **auth(token))
    session.refresh_from_db()
    assert session.resumes == 1


def test_a_token_opens_only_its_own_session_in_its_own_study(client, small_study, started):
    from studies.models import Study
    from studies.services import session_start

    session, token = started
    other, other_token = session_start(study=small_study, source="anonymous")
    assert client.get("/study/small/api/session", **auth(other_token)).json()["session"] == str(
        other.public_id
    )
    Study.objects.create(slug="elsewhere", title="Another study")
    for path, headers in (
        ("/study/small/api/session", {}),
        ("/study/small/api/session", auth("not-a-token")),
        ("/study/small/api/session", {"HTTP_AUTHORIZATION": f"Token {token}"}),
        ("/study/elsewhere/api/session", auth(token)),
        ("/study/missing/api/session", auth(token)),
    ):
        response = client.get(path, **headers)
        assert response.status_code == 401, path
        assert response.json()["error"] in {"no_token", "unknown_token"}


def test_batches_are_idempotent_and_report_what_is_held(client, started, browser_records):
    session, token = started
    records = browser_records(session)
    body = {"batch": 1, "records": records[:20]}
    first = post(client, "small", "records", body, token)
    again = post(client, "small", "records", body, token)
    assert first.status_code == again.status_code == 200
    assert first.json()["stored"] == 20 and again.json()["duplicates"] == 20
    assert again.json()["acked"] == [r["seq"] for r in records[:20]]
    progress = client.get("/study/small/api/session", **auth(token)).json()["progress"]
    assert progress["next_seq"] == records[19]["seq"] + 1 and progress["next_batch"] == 2
    held_moves = sum(len(v) for v in progress["held"].values())
    assert held_moves == sum(r["type"] == "move" for r in records[:20])


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda b: b.pop("batch"), "batch"),
        (lambda b: b.update(batch=True), "batch"),
        (lambda b: b.update(records={}), "records"),
        (lambda b: b.update(records=[]), "records"),
        (lambda b: b["records"][1].update(type="nope"), "records[1].type"),
        (lambda b: b["records"][1].update(seq=-3), "records[1].seq"),
        (lambda b: b["records"][1].update(seq=b["records"][0]["seq"]), "records[1].seq"),
        (lambda b: b["records"][0].update(onset="12"), "records[0].onset"),
        (lambda b: b["records"][0].update(onset=float("nan")), "records[0].onset"),
        (lambda b: b["records"][0].update(onset=-5), "records[0].onset"),
        (lambda b: b["records"][0].update(phase="warmup"), "records[0].phase"),
        (lambda b: b["records"][0].update(instance=1.5), "records[0].instance"),
        (lambda b: b["records"][0].update(response="maybe"), "records[0].response"),
        (lambda b: b["records"][0].update(response_ts=None), "records[0].response_ts"),
        (lambda b: b["records"][0].update(response_ts=1.0), "records[0].response_ts"),
        (lambda b: b["records"][0].update(interrupted="no"), "records[0].interrupted"),
        (lambda b: b["records"][0].update(extra_presses=10**6), "records[0].extra_presses"),
        (lambda b: b["records"][0].update(move=500), "records[0].move"),
        (lambda b: b["records"][-1].update(answers={"comfort": 9}), "records[-1]"),
    ],
)
def test_bad_payloads_get_a_400_naming_the_field(client, started, browser_records, change, field):
    session, token = started
    records = browser_records(session)
    survey = next(r for r in records if r["type"] == "survey")
    body = {"batch": 1, "records": [*records[:3], survey]}
    change(body)
    raw = json.dumps(body, allow_nan=True)
    response = post(client, "small", "records", raw, token)
    assert response.status_code == 400, response.content
    data = response.json()
    if field == "records[-1]":
        assert data["field"].startswith("records[3].answers.")
    else:
        assert data["field"] == field, data
    assert data["error"] in {"invalid", "invalid_json"} and data["detail"]
    assert MoveEvent.objects.count() == 0


def test_survey_answers_are_checked_against_the_study_items(client, started, browser_records):
    session, token = started
    survey = next(r for r in browser_records(session) if r["type"] == "survey")
    for answers, field in (
        ({**survey["answers"], "comfort": 8}, "records[0].answers.comfort"),
        ({**survey["answers"], "able_all": "yes"}, "records[0].answers.able_all"),
        ({**survey["answers"], "ideal_interval": "a week"}, "records[0].answers.ideal_interval"),
        ({**survey["answers"], "age": 31}, "records[0].answers.age"),
        (
            {k: v for k, v in survey["answers"].items() if k != "comfort"},
            "records[0].answers.comfort",
        ),
    ):
        response = post(
            client,
            "small",
            "records",
            {"batch": 1, "records": [{**survey, "answers": answers}]},
            token,
        )
        assert response.status_code == 400 and response.json()["field"] == field


def test_oversized_and_non_json_bodies_are_refused(client, started, settings):
    _, token = started
    settings.STUDIES_MAX_BATCH_BYTES = 1000
    big = post(client, "small", "records", {"batch": 1, "records": [{"pad": "x" * 2000}]}, token)
    assert big.status_code == 413 and big.json()["field"] == "body"
    assert post(client, "small", "records", b"{not json", token).status_code == 400
    form = post(client, "small", "records", "a=1", token, content_type="text/plain")
    assert form.status_code == 415
    too_many = {"batch": 1, "records": [{"type": "move"}] * 201}
    settings.STUDIES_MAX_BATCH_BYTES = 10**6
    response = post(client, "small", "records", too_many, token)
    assert response.status_code == 400 and response.json()["field"] == "records"


def test_the_participant_api_is_rate_limited_per_token(client, started, small_study, settings):
    from studies.services import session_start

    _, token = started
    settings.STUDIES_RATE_LIMITS = {**settings.STUDIES_RATE_LIMITS, "api": (5, 60)}
    codes = [client.get("/study/small/api/session", **auth(token)).status_code for _ in range(7)]
    assert codes == [200] * 5 + [429] * 2
    limited = client.get("/study/small/api/session", **auth(token))
    assert limited.json()["error"] == "rate_limited" and int(limited["Retry-After"]) >= 1
    _, other = session_start(study=small_study, source="anonymous")
    assert client.get("/study/small/api/session", **auth(other)).status_code == 200


def test_completion_waits_for_everything_then_names_the_redirect(
    client, started, browser_records, paced
):
    session, token = started
    paced(session)
    records = browser_records(session)
    early = post(client, "small", "complete", {}, token)
    assert early.status_code == 409
    assert early.json()["missing_moves"] == session.planned_moves()
    for batch, start in enumerate(range(0, len(records), 50), start=1):
        body = {"batch": batch, "records": records[start : start + 50]}
        assert post(client, "small", "records", body, token).status_code == 200
    done = post(client, "small", "complete", {}, token)
    assert done.status_code == 200
    assert done.json() == {"status": "completed", "completion": {"kind": "none"}}
    session.refresh_from_db()
    assert session.status == StudySession.Status.COMPLETED
    state = client.get("/study/small/api/session", **auth(token)).json()
    assert state["status"] == "completed" and state["progress"]["moves_held"] == (
        session.planned_moves()
    )
    new_move = {**records[0], "seq": 10_000, "phase": "main", "trial": 1, "move": 0}
    MoveEvent.objects.filter(session=session, phase="main", instance=0, trial=1, move=0).delete()
    closed = post(client, "small", "records", {"batch": 99, "records": [new_move]}, token)
    assert closed.status_code == 409 and closed.json()["error"] == "session_closed"


def test_prolific_and_mturk_participants_get_their_platforms_completion(
    client, small_study, browser_records, paced
):
    from studies.keys import participant_key
    from studies.services import session_start

    for source, crowd, expected in (
        (
            "prolific",
            {"study_id": "S1"},
            {
                "kind": "prolific",
                "code": "C0DE42",
                "url": "https://app.prolific.com/submissions/complete?cc=C0DE42",
            },
        ),
        (
            "mturk",
            {"turk_submit_to": "https://workersandbox.mturk.com"},
            {
                "kind": "mturk",
                "submit_url": "https://workersandbox.mturk.com/mturk/externalSubmit",
            },
        ),
    ):
        key = participant_key(source=source, worker_id=f"W-{source}")
        session, token = session_start(study=small_study, source=source, key=key, crowd=crowd)
        paced(session)
        post(client, "small", "records", {"batch": 1, "records": browser_records(session)}, token)
        response = post(client, "small", "complete", {}, token)
        assert response.json()["completion"] == expected


def test_an_expired_session_says_so(client, started):
    from datetime import timedelta

    from django.utils import timezone

    session, token = started
    StudySession.objects.filter(pk=session.pk).update(
        last_seen_at=timezone.now() - timedelta(days=1)
    )
    response = client.get("/study/small/api/session", **auth(token))
    assert response.status_code == 410 and response.json()["error"] == "session_expired"


def test_a_busy_database_answers_503_to_retry_not_500(client, started, monkeypatch):
    from django.db import OperationalError

    from studies import services

    _, token = started

    def locked(**kwargs):
        raise OperationalError("database is locked")

    monkeypatch.setattr(services, "records_ingest", locked)
    body = {"batch": 1, "records": [{"type": "env", "seq": 1, "coi": True, "timer_res_ms": 0.1}]}
    response = post(client, "small", "records", body, token)
    assert response.status_code == 503 and response.json()["error"] == "busy"
    assert response["Retry-After"] == "2"


def test_participant_requests_wait_at_the_database_gate(client, started, settings):
    from studies.db_gate import participant_gate

    _, token = started
    settings.STUDIES_DB_CONCURRENCY = 2
    settings.STUDIES_DB_WAIT_S = 0.05
    gate = participant_gate()
    assert gate.acquire() and gate.acquire()  # two requests at work
    try:
        response = client.get("/study/small/api/session", **auth(token))
        assert response.status_code == 503 and "Server-Timing" in response
        assert client.get("/study/small/").status_code == 503
    finally:
        gate.release()
        gate.release()
    assert client.get("/study/small/api/session", **auth(token)).status_code == 200


def test_a_burst_of_arrivals_waits_in_its_own_lane_while_records_go_through(
    client, started, browser_records, settings
):
    """Entry, consent, resume, the study page and the session's state pass a narrow arrival
    gate first: while it is full, newcomers are told to retry, and a participant already
    working still has every batch stored."""
    from studies.db_gate import arrival_gate

    session, token = started
    settings.STUDIES_ARRIVAL_CONCURRENCY = 1
    settings.STUDIES_DB_WAIT_S = 0.05
    lane = arrival_gate()
    assert lane.acquire()  # someone else's consent is being drawn
    try:
        assert client.get("/study/small/").status_code == 503
        busy = client.get("/study/small/api/session", **auth(token))
        assert busy.status_code == 503 and busy.json()["error"] == "busy"
        records = [r for r in browser_records(session) if r["type"] == "move"][:10]
        response = post(client, "small", "records", {"batch": 1, "records": records}, token)
        assert response.status_code == 200 and response.json()["stored"] == 10
    finally:
        lane.release()
    assert client.get("/study/small/api/session", **auth(token)).status_code == 200
    assert MoveEvent.objects.filter(session=session).count() == 10
