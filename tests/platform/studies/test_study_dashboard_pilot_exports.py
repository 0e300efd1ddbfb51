"""The study's staff pages as a researcher reads them (issue 25, study pages): configured
numbers shown exactly, pilot sessions behind a switch and marked wherever they appear (one
home for the pilot filter), free-text answers listed and escaped, distinct export names, a
styled refusal of a wrong withdrawal confirmation, and exports a jobs-API token may fetch
(issue 22, item 7)."""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import pytest

from studies import services
from studies.models import Study
from studies.validation import parse_batch

pytestmark = pytest.mark.django_db

STUDIES = Path(__file__).resolve().parents[3] / "platform" / "studies"

FREE_TEXT = {"key": "remarks", "type": "text", "text": "Anything else?"}


@pytest.fixture
def paced_study(db):
    """A two-part study at 0.75 s and 1.25 s (paces that one decimal would round), with a
    free-text question."""
    from studies import defaults

    return Study.objects.create(
        slug="paces", title="Paces", intervals_s=[0.75, 1.25], trials_per_instance=1,
        max_moves_per_trial=5, practice_moves=0, lead_in_s=0.5,
        survey_items=[*defaults.default_survey_items()[:2], FREE_TEXT],
    )  # fmt: skip


def _run(study, browser_records, paced, *, pilot=False, remark=None, label="truth"):
    """A whole session through the services (a pilot one with ``pilot``)."""
    session, _ = services.session_start(study=study, source="anonymous", pilot=pilot)
    paced(session)
    records = browser_records(session, label=label)
    for record in records:
        if record["type"] == "survey":
            answers = {k: v for k, v in record["answers"].items() if k in ("comfort", "able_all")}
            if remark is not None:
                answers["remarks"] = remark
            record["answers"] = answers
    _, parsed = parse_batch({"batch": 1, "records": records})
    services.records_ingest(session=session, batch=1, records=parsed)
    services.session_complete(session=session)
    return session


# ------------------------------------------------------------------ numbers shown right
def test_a_pace_of_0_75_s_reads_0_75_in_every_table_and_header(
    admin_client, paced_study, browser_records, paced
):
    _run(paced_study, browser_records, paced)
    html = admin_client.get("/staff/studies/paces/").content.decode()
    for table in ("table-all", "table-active"):
        body = html.split(f'id="{table}"')[1].split("</table>")[0]
        assert re.findall(r'data-interval="([^"]+)">([^<]+)<', body) == [
            ("0.75", "0.75"),
            ("1.25", "1.25"),
        ]
    survey = html.split('id="survey-table"')[1].split("</thead>")[0]
    assert "0.75 s (n = 1)" in survey and "1.25 s (n = 1)" in survey
    assert "0.8" not in survey and ">1.2<" not in html and ">0.8<" not in html
    sessions = html.split('id="sessions-table"')[1].split("</table>")[0]
    assert "0.75, 1.25" in sessions or "1.25, 0.75" in sessions


def test_seconds_text_is_exact():
    from studies.numbers import seconds_text

    assert [seconds_text(v) for v in (0.75, 1.0, 1.5, 0.3333, 10, 0.2)] == [
        "0.75", "1", "1.5", "0.3333", "10", "0.2",
    ]  # fmt: skip
    assert all(float(seconds_text(v)) == v for v in (0.75, 1 / 3, 0.1 + 0.2, 2.675))


# ------------------------------------------------------------------ pilot data
PILOT_SPELLED_OUT = re.compile(
    r"__pilot\b"  # through a relation: session__pilot, sessions__pilot
    r"|\b(?:filter|exclude|Q)\([^()]*\bpilot\s*=\s*(?:True|False)"  # on the session itself
)


def test_the_pilot_filter_has_one_home():
    """Every read of real data goes through ``StudySessionQuerySet.data`` / ``pilot_q``
    (``studies.models``); no other module of the app spells the filter out."""
    assert PILOT_SPELLED_OUT.search("MoveEvent.objects.filter(session__pilot=False)")
    assert PILOT_SPELLED_OUT.search("Count('sessions', filter=Q(sessions__pilot=False))")
    assert PILOT_SPELLED_OUT.search("StudySession.objects.filter(study=study, pilot=False)")
    assert PILOT_SPELLED_OUT.search(".exclude(pilot=True)")
    assert not PILOT_SPELLED_OUT.search("session_start(study=study, pilot=pilot)")
    offenders = []
    for path in sorted(STUDIES.rglob("*.py")):
        if "migrations" in path.parts or path.name == "models.py":
            continue
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if PILOT_SPELLED_OUT.search(line):
                offenders.append(f"{path.relative_to(STUDIES)}:{number}: {line.strip()}")
    assert not offenders, offenders
    home = (STUDIES / "models.py").read_text()
    assert home.count('f"{prefix}pilot"') == 1  # the one place the field is named in a query


def test_pilot_sessions_are_left_out_then_shown_and_marked_behind_the_switch(
    admin_client, paced_study, browser_records, paced
):
    pilot = _run(paced_study, browser_records, paced, pilot=True)
    off = admin_client.get("/staff/studies/paces/").content.decode()
    live = admin_client.get("/staff/studies/paces/live.json").json()
    assert live["completed"] == 0 and live["moves"] == 0 and live["pilot_sessions"] == 1
    assert "1 pilot session (from the pilot link) is left out" in off
    assert pilot.participant.key[:10] not in off
    assert 'href="?pilot=1"' in off

    on = admin_client.get("/staff/studies/paces/?pilot=1").content.decode()
    live = admin_client.get("/staff/studies/paces/live.json?pilot=1").json()
    assert live["completed"] == 1 and live["moves"] == pilot.planned_moves()
    assert 'id="pilot-note"' in on and "Pilot sessions included" in on
    row = on.split(pilot.participant.key[:10] + "…")[1].split("</tr>")[0]
    assert 'class="pilot-badge">pilot<' in row
    assert 'data-url="/staff/studies/paces/live.json?pilot=1"' in on
    assert 'href="/staff/studies/paces/export.csv?pilot=1"' in on
    table = on.split('id="table-all"')[1].split("</table>")[0]
    assert "<td>100.0</td>" in table  # the pilot's answers are counted now
    index = admin_client.get("/staff/studies/").content.decode()
    row = index.split('href="/staff/studies/paces/"')[1].split("</tr>")[0]
    assert 'href="/staff/studies/paces/?pilot=1">1</a>' in index and "pilot-badge" in row
    people = admin_client.get("/staff/studies/paces/participants/").content.decode()
    assert 'class="pilot-badge">pilot<' in people.split('id="participants"')[1]
    comparison = admin_client.get("/staff/studies/paces/comparison/?pilot=1").content.decode()
    assert "Pilot sessions included" in comparison and "with pilot" in comparison


def test_a_real_session_beside_a_pilot_one_counts_alone(
    admin_client, paced_study, browser_records, paced
):
    _run(paced_study, browser_records, paced, pilot=True, label=None)
    real = _run(paced_study, browser_records, paced)
    live = admin_client.get("/staff/studies/paces/live.json").json()
    assert live["completed"] == 1 and live["moves"] == real.planned_moves()
    html = admin_client.get("/staff/studies/paces/").content.decode()
    assert "<td>100.0</td>" in html.split('id="table-all"')[1].split("</table>")[0]
    both = admin_client.get("/staff/studies/paces/?pilot=1").content.decode()
    assert "<td>50.0</td>" in both.split('id="table-all"')[1].split("</table>")[0]


# ------------------------------------------------------------------ free-text answers
@pytest.mark.parametrize(
    "remark",
    [
        "<script>alert(1)</script>",
        '"><img src=x onerror=alert(1)>',
        '=HYPERLINK("http://evil")',
        "fine & <b>bold</b>",
    ],
)
def test_free_text_answers_are_listed_escaped(
    admin_client, paced_study, browser_records, paced, remark
):
    from django.utils.html import escape

    _run(paced_study, browser_records, paced, remark=remark)
    _run(paced_study, browser_records, paced, remark="the second one")
    html = admin_client.get("/staff/studies/paces/").content.decode()
    survey = html.split('id="survey-table"')[1].split("</table>")[0]
    assert f"<li>{escape(remark)}</li>" in survey and "<li>the second one</li>" in survey
    assert remark not in survey or escape(remark) == remark
    assert "2 of 2 answered" in survey


# ------------------------------------------------------------------ exports
@pytest.mark.parametrize(
    "path, plain, with_pilot",
    [
        ("export.csv", "paces-long.csv", "paces-long-with-pilot.csv"),
        ("export.json", "paces-long.json", "paces-long-with-pilot.json"),
        ("sessions.csv", "paces-sessions.csv", "paces-sessions-with-pilot.csv"),
    ],
)
def test_export_names_differ_with_and_without_pilot_sessions(
    admin_client, paced_study, path, plain, with_pilot
):
    def name(query):
        response = admin_client.get(f"/staff/studies/paces/{path}{query}")
        assert response.status_code == 200
        return re.search(r'filename="([^"]+)"', response["Content-Disposition"]).group(1)

    assert name("") == plain and name("?pilot=1") == with_pilot
    if path != "sessions.csv":
        assert name("?practice=1&pilot=1") == with_pilot.replace("long", "long-with-practice")


def test_the_dashboard_numbers_match_the_export(admin_client, paced_study, browser_records, paced):
    _run(paced_study, browser_records, paced, label="mixed")
    rows = list(csv.DictReader(io.StringIO(b"".join(
        admin_client.get("/staff/studies/paces/export.csv?record=move").streaming_content
    ).decode())))  # fmt: skip
    html = admin_client.get("/staff/studies/paces/").content.decode()
    table = html.split('id="table-all"')[1].split("</table>")[0]
    for interval in ("0.75", "1.25"):
        moves = [r for r in rows if r["instance_interval_s"] == interval]
        correct = [r for r in moves if r["move_correct"] == "true"]
        hits = sum(r["response"] == "correct" for r in correct)
        row = table.split(f'data-interval="{interval}">')[1].split("</tr>")[0]
        cells = re.findall(r"<td>([^<]*)</td>", row)
        assert cells[0] == "1"  # one participant-instance
        assert cells[1] == f"{100 * hits / len(correct):.1f}"
        assert cells[-1] == str(len(moves))


# ------------------------------------------------------------------ exports with a jobs token
@pytest.fixture
def token_of(django_user_model):
    from jobs.services import api_token_create

    def make(name, **flags):
        user = django_user_model.objects.create_user(name, password="x", is_staff=True, **flags)
        return user, api_token_create(user=user, name="notebook")

    return make


EXPORTS = ["export.csv", "export.json", "sessions.csv"]


@pytest.mark.parametrize("path", EXPORTS)
def test_a_jobs_token_downloads_a_study_export(client, paced_study, token_of, path):
    _, (_, token) = token_of("analyst")
    response = client.get(f"/staff/studies/paces/{path}", HTTP_AUTHORIZATION=f"Token {token}")
    assert response.status_code == 200
    body = b"".join(response.streaming_content).decode()
    assert (
        body.startswith("{")
        if path.endswith(".json")
        else body.startswith("record,") or (body.startswith("participant_key,"))
    )


@pytest.mark.parametrize(
    "case",
    ["no token", "unknown token", "not a token scheme", "empty token", "revoked", "no longer staff",
     "inactive user", "query string"],
)  # fmt: skip
def test_a_bad_or_absent_token_gets_no_export(client, paced_study, token_of, case):
    from jobs.models import ApiToken

    user, (row, token) = token_of("analyst")
    headers, query = {}, ""
    if case == "unknown token":
        headers = {"HTTP_AUTHORIZATION": f"Token {token[:-4]}abcd"}
    elif case == "not a token scheme":
        headers = {"HTTP_AUTHORIZATION": f"Basic {token}"}
    elif case == "empty token":
        headers = {"HTTP_AUTHORIZATION": "Token "}
    elif case == "revoked":
        ApiToken.objects.filter(pk=row.pk).update(active=False)
        headers = {"HTTP_AUTHORIZATION": f"Token {token}"}
    elif case == "no longer staff":
        user.is_staff = False
        user.save()
        headers = {"HTTP_AUTHORIZATION": f"Token {token}"}
    elif case == "inactive user":
        user.is_active = False
        user.save()
        headers = {"HTTP_AUTHORIZATION": f"Bearer {token}"}
    elif case == "query string":
        query = f"?token={token}&api_token={token}"
    for path in EXPORTS:
        response = client.get(f"/staff/studies/paces/{path}{query}", **headers)
        if headers:  # a script's request: a JSON 401, never the login page
            assert response.status_code == 401, (case, path)
            assert response.json()["error"] == "unauthorised"
        else:  # a browser's: the staff login, and nothing of the data
            assert response.status_code == 302 and "/accounts/login/" in response["Location"]


def test_a_token_opens_the_exports_only_not_the_staff_pages(client, paced_study, token_of):
    _, (_, token) = token_of("analyst")
    for path in ("", "participants/", "edit/", "comparison/"):
        response = client.get(f"/staff/studies/paces/{path}", HTTP_AUTHORIZATION=f"Token {token}")
        assert response.status_code == 302 and "/accounts/login/" in response["Location"]
