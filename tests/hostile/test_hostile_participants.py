"""A participant token in hostile hands, against a real platform (Daphne, Redis, the test
database): scripts that post a whole study's moves with made-up, on-schedule timestamps get
no completion code, the code is never shown to someone who only knows the worker id, a
flood of batch numbers stops at the plan's budget, malformed JSON gets a JSON 400, and a
room of participants behind one address gets in (or is told when to retry).

Each cause is attacked in at least three ways; every test checks the status, the answer's
text and what the database holds afterwards.
"""

from __future__ import annotations

import http.client
import json
import re
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import timedelta
from urllib.parse import parse_qs, urlencode, urlsplit

import pytest

CODE = "CODE42"
SURVEY = {
    "comfort": 4,
    "able_all": True,
    "ideal_interval": "1.5-3.0 s",
    "shorter_accuracy": 2,
    "shorter_burden": 4,
    "longer_accuracy": 4,
    "longer_burden": 2,
}


# ------------------------------------------------------------------ a client of the real server
def _request(base: str, method: str, path: str, headers: dict | None = None, body: bytes = b""):
    host, port = base.removeprefix("http://").split(":")
    connection = http.client.HTTPConnection(host, int(port), timeout=60)
    try:
        connection.request(method, path, body=body, headers=headers or {})
        reply = connection.getresponse()
        return reply.status, {k.lower(): v for k, v in reply.getheaders()}, reply.read()
    finally:
        connection.close()


def _api(base, slug, endpoint, token, payload=None, *, raw: bytes | None = None, ctype=None):
    headers = {"Authorization": f"Bearer {token}"}
    if payload is None and raw is None:
        method, body = ("GET", b"") if endpoint == "session" else ("POST", b"")
    else:
        method = "POST"
        body = raw if raw is not None else json.dumps(payload).encode()
        headers["Content-Type"] = ctype or "application/json"
    status, headers, body = _request(base, method, f"/study/{slug}/api/{endpoint}", headers, body)
    return status, headers, body


def _arrive(base: str, slug: str, query: dict | None = None) -> tuple[int, str, bytes]:
    """Open the study link and agree, as a browser does: ``(status, token or '', page)``."""
    path = f"/study/{slug}/" + (f"?{urlencode(query)}" if query else "")
    status, _, page = _request(base, "GET", path)
    match = re.search(rb'name="entry" value="([^"]+)"', page)
    if status != 200 or match is None or b"consent-form" not in page:
        return status, "", page
    form = urlencode({"entry": match[1].decode(), "decision": "accept"}).encode()
    status, headers, page = _request(
        base, "POST", f"/study/{slug}/consent/",
        {"Content-Type": "application/x-www-form-urlencoded"}, form,
    )  # fmt: skip
    if status != 303:
        return status, "", page
    return status, parse_qs(urlsplit(headers["location"]).fragment)["t"][0], page


def _session(token: str):
    from studies.keys import token_hash
    from studies.models import StudySession

    return StudySession.objects.get(token_hash=token_hash(token))


# ------------------------------------------------------------------ what a script posts
def _schedule(session) -> list[tuple[str, int, int, int, float]]:
    """Every planned move with its earliest time after consent (s), in the order shown."""
    from studies.plausibility import earliest_offsets_s
    from studies.selectors import PlanIndex

    index = PlanIndex.of(session.plan, session.study.practice_interval_s)
    practice = [
        ("practice", 0, 0, m, m * index.practice_interval_s) for m in range(len(index.practice))
    ]
    main = sorted(earliest_offsets_s(index).items(), key=lambda item: item[1])
    return practice + [("main", i, t, m, offset) for (i, t, m), offset in main]


def _records(session, *, origin: float = 1.7e12) -> list[dict]:
    """The records of a whole run with made-up onsets exactly on the plan's schedule (what
    a careful script sends): moves, a frame report per trial, a survey per instance."""
    records, seq = [], 1
    for phase, instance, trial, move, offset in _schedule(session):
        onset = 1000.0 + offset * 1000.0
        records.append(
            {
                "type": "move", "seq": seq, "phase": phase, "instance": instance,
                "trial": trial, "move": move, "onset": onset, "scheduled": onset,
                "origin": origin, "response": "correct", "response_ts": onset + 400.0,
                "extra_presses": 0, "interrupted": False,
            }
        )  # fmt: skip
        seq += 1
    trials = sorted({(r["instance"], r["trial"]) for r in records if r["phase"] == "main"})
    for instance, trial in trials:
        records.append(
            {
                "type": "frames", "seq": seq, "scope": "instance", "instance": instance,
                "trial": trial, "frames": 600, "mean": 16.67, "sd": 0.4, "median": 16.67,
                "p95": 17.1, "max": 20.0, "dropped": 0, "late_onsets": 0, "hidden": 0,
            }
        )  # fmt: skip
        seq += 1
    for instance in range(len(session.plan["instances"])):
        records.append({"type": "survey", "seq": seq, "instance": instance, "answers": SURVEY})
        seq += 1
    return records


def _backdate(session, seconds: float) -> None:
    """As if the participant had consented ``seconds`` earlier (a paced run, not waited for)."""
    from studies.models import StudySession

    StudySession.objects.filter(pk=session.pk).update(
        started_at=session.started_at - timedelta(seconds=seconds)
    )


@pytest.fixture
def hostile_study(transactional_db, redis_server):
    """A Prolific study of about 15 s of moves (two paces, two trials each, 2 practice)."""
    from core import ratelimit
    from studies.models import Study

    ratelimit.reset()
    study = Study.objects.create(
        slug="hostile", title="Hostile study", intervals_s=[1.0, 0.5], trials_per_instance=2,
        max_moves_per_trial=6, practice_moves=2, lead_in_s=0.5, prolific_completion_code=CODE,
    )  # fmt: skip
    yield study
    ratelimit.reset()


def _span(session) -> float:
    return max(offset for *_, offset in _schedule(session))


def _assert_refused_without_code(base, token, status, body):
    from studies.models import StudySession

    assert status == 422, body
    answer = json.loads(body)
    assert answer["error"] == "implausible" and "completion" not in answer
    assert CODE.encode() not in body
    session = _session(token)
    assert session.status == StudySession.Status.IN_PROGRESS and session.completed_at is None
    assert any("reached the server before their schedule" in r for r in session.implausible)
    state = json.loads(_api(base, "hostile", "session", token)[2])
    assert state["status"] == "in_progress" and state["completion"] is None


# ------------------------------------------------------------------ completion by the server's clock
pytestmark = pytest.mark.integration


@pytest.mark.parametrize(
    "attack", ["one batch at the end", "many small batches at once", "forged client clock"]
)
def test_a_script_posting_on_schedule_timestamps_within_seconds_gets_no_code(
    daphne_server, hostile_study, attack
):
    status, token, _ = _arrive(daphne_server, "hostile", {"PROLIFIC_PID": f"BOT{len(attack)}"})
    assert status == 303 and token
    session = _session(token)
    assert _span(session) > 10  # the plan: at least 10 s of moves after consent
    started = time.monotonic()
    if attack == "forged client clock":
        # onsets and the page's time origin claim the run happened an hour ago, on schedule
        records = _records(session, origin=time.time() * 1000 - 3_600_000)
    else:
        records = _records(session)
    size = len(records) if attack != "many small batches at once" else 1
    for batch, start in enumerate(range(0, len(records), size), start=1):
        body = {"batch": batch, "records": records[start : start + size]}
        reply = _api(daphne_server, "hostile", "records", token, body)
        assert reply[0] == 200, reply
    status, _, body = _api(daphne_server, "hostile", "complete", token, {})
    assert time.monotonic() - started < 0.5 * _span(session)  # within seconds, not the plan
    _assert_refused_without_code(daphne_server, token, status, body)
    held = session.moves.filter(phase="main").count()
    assert held == session.planned_moves()  # every move kept for the staff's review


def test_replaying_another_sessions_batches_gets_no_code(daphne_server, hostile_study):
    from studies.models import MoveEvent, StudySession

    _, token_a, _ = _arrive(daphne_server, "hostile", {"PROLIFIC_PID": "HONEST1"})
    session_a = _session(token_a)
    _backdate(session_a, _span(session_a) + 5)  # A watched the whole plan at its pace
    batches = []
    records = _records(session_a)
    for batch, start in enumerate(range(0, len(records), 10), start=1):
        batches.append({"batch": batch, "records": records[start : start + 10]})
        assert _api(daphne_server, "hostile", "records", token_a, batches[-1])[0] == 200
    status, _, body = _api(daphne_server, "hostile", "complete", token_a, {})
    assert status == 200 and json.loads(body)["completion"]["code"] == CODE
    held_a = MoveEvent.objects.filter(session=session_a).count()

    _, token_b, _ = _arrive(daphne_server, "hostile", {"PROLIFIC_PID": "REPLAY1"})
    for body in batches:  # A's batches, byte for byte, under B's token
        status, _, answer = _api(daphne_server, "hostile", "records", token_b, body)
        assert status in (200, 400), answer  # moves outside B's plan are refused whole
    status, _, answer = _api(daphne_server, "hostile", "complete", token_b, {})
    assert status in (409, 422) and CODE.encode() not in answer
    assert _session(token_b).status == StudySession.Status.IN_PROGRESS
    for body in batches:  # and again under A's own token, after A completed
        status, _, answer = _api(daphne_server, "hostile", "records", token_a, body)
        assert status == 200 and json.loads(answer)["stored"] == 0
    assert MoveEvent.objects.filter(session=session_a).count() == held_a


def test_a_paced_participant_completes_even_after_an_outage(daphne_server, transactional_db):
    """Real time, on a plan of a few seconds: trial by trial, each move posted when the
    schedule shows it; the second instance's moves are held back (offline) and arrive late,
    in one batch: late is never held against anyone."""
    from core import ratelimit
    from studies.models import Study, StudySession

    ratelimit.reset()
    Study.objects.create(
        slug="paced", title="Paced", intervals_s=[0.5, 0.5], trials_per_instance=1,
        max_moves_per_trial=6, practice_moves=0, prolific_completion_code=CODE,
    )  # fmt: skip
    status, token, _ = _arrive(daphne_server, "paced", {"PROLIFIC_PID": "PACED1"})
    assert status == 303
    arrived = time.monotonic()  # the server stamped the start a moment before
    session = _session(token)
    records = _records(session)
    offsets = {(i, t, m): offset for _, i, t, m, offset in _schedule(session)}
    online = [r for r in records if r["type"] == "move" and r["instance"] == 0]
    for batch, record in enumerate(online, start=1):  # each move once the schedule shows it
        due = arrived + offsets[(record["instance"], record["trial"], record["move"])]
        time.sleep(max(0.0, due - time.monotonic()) + 0.05)
        body = {"batch": batch, "records": [record]}
        assert _api(daphne_server, "paced", "records", token, body)[0] == 200
    time.sleep(max(0.0, arrived + _span(session) - time.monotonic()) + 0.3)  # back online
    late = {"batch": len(online) + 1, "records": [r for r in records if r not in online]}
    status, _, body = _api(daphne_server, "paced", "records", token, late)
    assert status == 200, body
    status, _, body = _api(daphne_server, "paced", "complete", token, {})
    assert status == 200, body
    assert json.loads(body)["completion"] == {
        "kind": "prolific",
        "code": CODE,
        "url": f"https://app.prolific.com/submissions/complete?cc={CODE}",
    }
    done = _session(token)
    assert done.status == StudySession.Status.COMPLETED and done.implausible == []


# ------------------------------------------------------------------ the code and the worker id
def test_the_completion_code_is_shown_only_to_the_sessions_own_token(daphne_server, hostile_study):
    from studies.models import Participant

    _, _, consent_page = _request(daphne_server, "GET", "/study/hostile/?PROLIFIC_PID=DONE1")
    saved = re.search(rb'name="entry" value="([^"]+)"', consent_page)[1].decode()  # kept
    _, token, _ = _arrive(daphne_server, "hostile", {"PROLIFIC_PID": "DONE1", "STUDY_ID": "S1"})
    session = _session(token)
    _backdate(session, _span(session) + 5)
    assert (
        _api(
            daphne_server, "hostile", "records", token, {"batch": 1, "records": _records(session)}
        )[0]
        == 200
    )
    assert _api(daphne_server, "hostile", "complete", token, {})[0] == 200
    state = json.loads(_api(daphne_server, "hostile", "session", token)[2])
    assert state["completion"]["code"] == CODE  # its own token sees it again

    for query in (
        {"PROLIFIC_PID": "DONE1"},  # the worker id alone
        {"PROLIFIC_PID": "DONE1", "STUDY_ID": "S1", "SESSION_ID": "another-session"},
        {"PROLIFIC_PID": " DONE1 ", "STUDY_ID": "S2"},  # padded, another study id
    ):
        status, token_again, page = _arrive(daphne_server, "hostile", query)
        assert status == 200 and not token_again, query  # no second session
        assert b"already completed this study" in page and CODE.encode() not in page, query
    form = {"Content-Type": "application/x-www-form-urlencoded"}
    for path, fields in (  # the signed consent form of that worker, kept from before
        ("consent", {"entry": saved, "decision": "accept"}),
        ("resume", {"entry": saved, "code": "WRONG1"}),
        ("resume", {"entry": saved, "token": "made-up"}),
    ):
        body = urlencode(fields).encode()
        status, headers, page = _request(
            daphne_server, "POST", f"/study/hostile/{path}/", form, body
        )
        assert status in (200, 400, 403) and "location" not in headers, (path, status)
        assert CODE.encode() not in page, (path, fields)
        if path == "consent":
            assert status == 200 and b"already completed this study" in page
    _, other, _ = _arrive(daphne_server, "hostile", {"PROLIFIC_PID": "OTHER1"})
    state = json.loads(_api(daphne_server, "hostile", "session", other)[2])
    assert state["completion"] is None and CODE not in json.dumps(state)
    status, _, body = _api(daphne_server, "hostile", "complete", "made-up-token", {})
    assert status == 401 and CODE.encode() not in body
    assert Participant.objects.filter(study=hostile_study, key=session.participant.key).count() == 1


# ------------------------------------------------------------------ batch receipts
def test_a_flood_of_new_batch_numbers_stops_at_the_plans_budget(daphne_server, hostile_study):
    from studies.models import BatchReceipt
    from studies.selectors import plan_index
    from studies.services import batch_budget

    _, token, _ = _arrive(daphne_server, "hostile", {"PROLIFIC_PID": "FLOOD1"})
    session = _session(token)
    budget = batch_budget(plan_index(session))
    move = _records(session)[0]
    for number in (budget + 1, 10 * budget, 1_000_000):  # past it, far past, the largest
        status, _, body = _api(
            daphne_server, "hostile", "records", token, {"batch": number, "records": [move]}
        )
        answer = json.loads(body)
        assert status == 409 and answer["error"] == "too_many_batches", body
        assert answer["field"] == "batch" and answer["budget"] == budget
    assert BatchReceipt.objects.filter(session=session).count() == 0  # nothing stored
    assert session.moves.count() == 0
    assert budget < 10 * session.planned_moves()  # the budget is the plan's, not a million


# ------------------------------------------------------------------ bodies the parser must survive
HOSTILE_BODIES = {
    "nested too deep": (b"[" * 100_000 + b"]" * 100_000, "application/json", 400, "body"),
    "nested too deep, small": (b"[" * 30_000 + b"]" * 30_000, "application/json", 400, "body"),
    "nested just past the limit": (
        b'{"batch": 1, "records": [{"a": [[[[[[[[1]]]]]]]]}]}',
        "application/json",
        400,
        "body",
    ),
    "100k-digit integer": (b'{"batch": ' + b"9" * 100_000 + b"}", "application/json", 400, "batch"),
    "60k-digit integer": (b'{"batch": ' + b"9" * 60_000 + b"}", "application/json", 400, "batch"),
    "100k-digit float": (
        b'{"batch": 1, "records": [{"onset": 0.' + b"1" * 100_000 + b"}]}",
        "application/json",
        400,
        "records[0].onset",
    ),
    "infinite number": (b'{"batch": 1e999, "records": []}', "application/json", 400, "batch"),
    "NaN": (b'{"batch": NaN, "records": []}', "application/json", 400, "batch"),
    "lone surrogate in a value": (
        b'{"batch": 1, "records": [{"type": "env", "browser": "\\ud800"}]}',
        "application/json",
        400,
        "records[0].browser",
    ),
    "lone surrogate in a key": (b'{"\\udfff": 1}', "application/json", 400, "body (a key)"),
    "invalid UTF-8": (b'{"batch": 1, "records": ["\xff\xfe"]}', "application/json", 400, "body"),
    "byte-order mark": (b'\xef\xbb\xbf{"batch": 1}', "application/json", 400, "body"),
    "huge array": (b"[" + b"0," * 120_000 + b"0]", "application/json", 400, "body"),
    "huge array of records": (
        b'{"batch": 1, "records": [' + b"{}," * 20_000 + b"{}]}",
        "application/json",
        400,
        "records",
    ),
    "not JSON": (b"batch=1&records=x", "application/json", 400, "body"),
    "text/plain": (b'{"batch": 1}', "text/plain", 415, "body"),
    "a look-alike type": (b'{"batch": 1}', "application/jsonx", 415, "body"),
    "form": (b"batch=1", "application/x-www-form-urlencoded", 415, "body"),
    "multipart": (b"--x\r\n\r\n--x--", "multipart/form-data; boundary=x", 415, "body"),
    "another charset": (b'{"batch": 1}', "application/json; charset=latin-1", 415, "body"),
}


ANONYMOUS_BODY_LIMIT = 64 * 1024
"""Bodies past this are refused by the web server's body limit (``core.body_limits``)
before the participant API reads them; the test client reaches the parser with any size."""


def _check_refusals(send, token) -> None:
    for name, (raw, ctype, want, field) in HOSTILE_BODIES.items():
        status, ctype_back, answer = send(raw, ctype)
        assert ctype_back.startswith("application/json"), (name, status, answer)
        if status != want and len(raw) > ANONYMOUS_BODY_LIMIT:
            assert 400 <= status < 500 and answer["error"], (name, answer)  # refused unread
            continue
        assert status == want, (name, status, answer)
        assert answer["field"] == field and answer["detail"], (name, answer)


def test_hostile_bodies_get_a_json_4xx_naming_the_field_and_store_nothing(
    client, daphne_server, hostile_study
):
    from studies.models import BatchReceipt, MoveEvent, TimingReport

    _, token, _ = _arrive(daphne_server, "hostile", {"PROLIFIC_PID": "JSON1"})

    def through_daphne(raw, ctype):
        status, headers, body = _api(
            daphne_server, "hostile", "records", token, raw=raw, ctype=ctype
        )
        return status, headers["content-type"], json.loads(body)

    def through_django(raw, ctype):
        answer = client.generic(
            "POST", "/study/hostile/api/records", raw, content_type=ctype,
            HTTP_AUTHORIZATION=f"Bearer {token}",
        )  # fmt: skip
        return answer.status_code, answer["Content-Type"], answer.json()

    _check_refusals(through_daphne, token)
    _check_refusals(through_django, token)
    status, headers, body = _request(
        daphne_server, "GET", "/study/hostile/api/records", {"Authorization": f"Bearer {token}"}
    )
    assert status == 405 and json.loads(body)["error"] == "method_not_allowed"
    assert "POST" in headers["allow"]
    assert MoveEvent.objects.count() == TimingReport.objects.count() == 0
    assert BatchReceipt.objects.count() == 0
    # the session still works after all that
    good = {"batch": 1, "records": _records(_session(token))[:1]}
    assert _api(daphne_server, "hostile", "records", token, good)[0] == 200


# ------------------------------------------------------------------ a room behind one address
def test_a_room_of_150_arriving_at_once_from_one_address_all_get_in(daphne_server, hostile_study):
    from studies.models import StudySession

    started = time.monotonic()
    with ThreadPoolExecutor(8) as pool:
        results = list(
            pool.map(
                lambda n: _arrive(daphne_server, "hostile", {"PROLIFIC_PID": f"ROOM{n:03d}"}),
                range(150),
            )
        )
    elapsed = time.monotonic() - started
    failed = [(status, page[:200]) for status, token, page in results if not token]
    assert not failed, (len(failed), failed[:3], elapsed)
    assert StudySession.objects.filter(study=hostile_study).count() == 150
    for _, token, _ in results[::30]:  # and each of them can start the study
        assert _api(daphne_server, "hostile", "session", token)[0] == 200


def test_past_the_arrival_limit_people_are_told_when_to_retry(client, settings, hostile_study):
    """Django's test client (the limits are per process settings): the entry page reloads
    itself, the consent and resume forms come back with a "Try again" button, the API says
    429 with Retry-After in JSON; none of it is a failed start."""
    from studies.models import StudySession

    # a window far longer than the test: a fixed window's boundary never falls inside it
    settings.STUDIES_RATE_LIMITS = {**settings.STUDIES_RATE_LIMITS, "entry": (2, 10**6)}
    page = client.get("/study/hostile/?PROLIFIC_PID=WAIT1")
    entry = re.search(r'name="entry" value="([^"]+)"', page.content.decode())[1]
    assert client.get("/study/hostile/?PROLIFIC_PID=WAIT2").status_code == 200
    for answer, resend in (
        (client.get("/study/hostile/?PROLIFIC_PID=WAIT3"), None),
        (client.post("/study/hostile/consent/", {"entry": entry, "decision": "accept"}), "accept"),
        (client.post("/study/hostile/resume/", {"entry": entry, "code": "AB12"}), None),
    ):
        text = answer.content.decode()
        retry = int(answer["Retry-After"])
        assert answer.status_code == 429 and 1 <= retry <= 10**6 + 1
        assert f"please retry in {retry} s" in text and "Please wait a moment" in text
        if answer.request["REQUEST_METHOD"] == "GET":
            assert f'<meta http-equiv="refresh" content="{retry}">' in text
        else:
            assert f'value="{entry}"' in text and "Try again" in text
        if resend:
            assert f'name="decision" value="{resend}"' in text
    assert StudySession.objects.count() == 0  # nobody half-admitted
    settings.STUDIES_RATE_LIMITS = {
        **settings.STUDIES_RATE_LIMITS,
        "entry": (100, 10**6),
        "api_address": (1, 10**6),
    }
    done = client.post("/study/hostile/consent/", {"entry": entry, "decision": "accept"})
    assert done.status_code == 303  # the "Try again" button's post, later, admits them
    token = parse_qs(urlsplit(done["Location"]).fragment)["t"][0]
    auth = {"HTTP_AUTHORIZATION": f"Bearer {token}"}
    assert client.get("/study/hostile/api/session", **auth).status_code == 200
    limited = client.get("/study/hostile/api/session", **auth)
    assert limited.status_code == 429 and limited.json()["error"] == "rate_limited"
    assert limited.json()["retry_after"] == int(limited["Retry-After"]) >= 1


def test_a_script_minting_sessions_from_one_address_is_told_to_wait(
    client, settings, hostile_study
):
    from studies.models import StudySession

    settings.STUDIES_RATE_LIMITS = {**settings.STUDIES_RATE_LIMITS, "start": (2, 10**6)}
    answers = []
    for n in range(4):  # anonymous links (a new person each time), then Prolific ids
        query = "" if n % 2 else f"?PROLIFIC_PID=MINT{n}"
        page = client.get(f"/study/hostile/{query}").content.decode()
        entry = re.search(r'name="entry" value="([^"]+)"', page)[1]
        answers.append(
            client.post("/study/hostile/consent/", {"entry": entry, "decision": "accept"})
        )
    assert [a.status_code for a in answers] == [303, 303, 429, 429]
    for refused in answers[2:]:
        assert "please retry in" in refused.content.decode() and int(refused["Retry-After"]) >= 1
    assert StudySession.objects.count() == 2  # the refused ones were not started
    declined = client.post(
        "/study/hostile/consent/", {"entry": entry, "decision": "decline"}
    )  # declining starts nothing, so it is not counted
    assert declined.status_code == 200
