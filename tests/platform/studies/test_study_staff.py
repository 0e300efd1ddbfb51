"""Staff pages: login required, the dashboard's tables and charts, live counts, exports and the
manual-versus-ErrP page."""

from __future__ import annotations

import csv
import io
import json

import pytest
from django.contrib.auth import get_user_model

from studies import services
from studies.validation import parse_batch

pytestmark = pytest.mark.django_db

STAFF_PATHS = [
    "/staff/studies/",
    "/staff/studies/small/",
    "/staff/studies/small/live.json",
    "/staff/studies/small/comparison/",
    "/staff/studies/small/export.csv",
    "/staff/studies/small/export.json",
    "/staff/studies/small/sessions.csv",
]


@pytest.fixture
def with_data(started, browser_records, paced):
    session, _ = paced(started[0]), None
    _, parsed = parse_batch({"batch": 1, "records": browser_records(session)})
    services.records_ingest(session=session, batch=1, records=parsed)
    services.session_complete(session=session)
    return session


@pytest.mark.parametrize("path", STAFF_PATHS)
def test_staff_pages_need_a_staff_login(client, small_study, path):
    anonymous = client.get(path)
    assert anonymous.status_code == 302 and "/accounts/login/" in anonymous["Location"]
    get_user_model().objects.create_user("someone", password="a-long-passphrase")
    client.login(username="someone", password="a-long-passphrase")
    assert client.get(path).status_code == 302


@pytest.mark.parametrize("path", STAFF_PATHS)
def test_staff_reach_every_page(admin_client, with_data, path):
    assert admin_client.get(path).status_code == 200


def test_unknown_studies_are_404_for_staff(admin_client):
    assert admin_client.get("/staff/studies/nope/").status_code == 404


def test_the_dashboard_shows_both_tables_the_survey_charts_and_sessions(admin_client, with_data):
    html = admin_client.get("/staff/studies/small/").content.decode()
    for needle in (
        'id="table-all"',
        'id="table-active"',
        "Without participants who labelled under 50 %",
        'id="survey-table"',
        'class="chart radar"',
        "True-positive rates per interval",
        'id="sessions-table"',
        "PROLIFIC_PID={{%PROLIFIC_PID%}}",
        "ExternalQuestion",
        "100.0",  # labels were all right: TPR 100 %
    ):
        assert needle in html, needle
    assert with_data.participant.key[:10] in html


def test_live_counts(admin_client, with_data, small_study):
    services.consent_refusal_record(study=small_study, source="anonymous")
    services.session_start(study=small_study, source="anonymous")
    live = admin_client.get("/staff/studies/small/live.json").json()
    assert live["completed"] == 1 and live["in_progress"] == 1 and live["active_now"] == 1
    assert live["declined"] == 1 and live["moves"] == with_data.planned_moves()


def test_the_long_csv_has_every_move_and_survey_answer(admin_client, with_data):
    response = admin_client.get("/staff/studies/small/export.csv")
    assert response["Content-Type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(b"".join(response.streaming_content).decode())))
    for column in (
        "participant_key",
        "instance_interval_s",
        "trial",
        "move_index",
        "move_correct",
        "response",
        "latency_ms",
    ):
        assert column in rows[0]
    moves = [r for r in rows if r["record"] == "move"]
    answers = [r for r in rows if r["record"] == "survey"]
    assert len(moves) == with_data.planned_moves()
    assert len(answers) == with_data.n_instances * len(with_data.study.survey_items)
    assert {r["participant_key"] for r in rows} == {with_data.participant.key}
    assert {r["latency_ms"] for r in moves} == {"300.0"}
    assert {r["response_correct"] for r in moves} == {"true"}
    assert {float(r["instance_interval_s"]) for r in moves} == {1.0, 0.5}
    only_surveys = admin_client.get("/staff/studies/small/export.csv?record=survey")
    body = b"".join(only_surveys.streaming_content).decode()
    assert body.count("\n") == len(answers) + 1
    practice = admin_client.get("/staff/studies/small/export.csv?practice=1")
    assert b"practice" in b"".join(practice.streaming_content)


def test_the_json_export_matches_the_csv(admin_client, with_data):
    response = admin_client.get("/staff/studies/small/export.json")
    data = json.loads(b"".join(response.streaming_content))
    assert data["study"]["slug"] == "small" and data["study"]["intervals_s"] == [1.0, 0.5]
    moves = [r for r in data["rows"] if r["record"] == "move"]
    assert len(moves) == with_data.planned_moves()
    assert all(r["latency_ms"] == 300.0 for r in moves)


def test_the_sessions_export_has_the_timing_quality(admin_client, with_data):
    response = admin_client.get("/staff/studies/small/sessions.csv")
    (row,) = list(csv.DictReader(io.StringIO(b"".join(response.streaming_content).decode())))
    assert row["status"] == "completed" and row["poor_timing"] == "false"
    assert float(row["frame_interval_mean_ms"]) == pytest.approx(16.67)


def test_participant_text_cannot_become_a_spreadsheet_formula(admin_client, with_data):
    # what a hostile page could report as its browser, stored as sent
    type(with_data).objects.filter(pk=with_data.pk).update(
        browser='=HYPERLINK("http://evil.example","x")', os="@SUM(1+1)"
    )
    response = admin_client.get("/staff/studies/small/sessions.csv")
    (row,) = list(csv.DictReader(io.StringIO(b"".join(response.streaming_content).decode())))
    assert row["browser"] == '\'=HYPERLINK("http://evil.example","x")'
    assert row["os"] == "'@SUM(1+1)"
    assert float(row["frame_interval_mean_ms"]) == pytest.approx(16.67)  # numbers stay numbers


def test_the_comparison_says_honestly_that_no_errp_evaluations_are_stored(admin_client, with_data):
    html = admin_client.get("/staff/studies/small/comparison/").content.decode()
    assert "No ErrP evaluations stored yet" in html
    assert "manual, 1 s interval" in html and "manual, 0.5 s interval" in html


def test_staff_can_create_a_study_in_the_admin(admin_client):
    from studies import defaults
    from studies.models import Study

    form = {
        "slug": "paper",
        "title": "The paper's design",
        "is_active": "on",
        "intervals_s": "[1.5, 1.0, 0.5]",
        "trials_per_instance": "3",
        "p_correct": "0.8",
        "max_moves_per_trial": "100",
        "lead_in_s": "3",
        "practice_moves": "8",
        "practice_interval_s": "1.5",
        "key_correct": "j",
        "key_wrong": "f",
        "maze": json.dumps(defaults.default_maze()),
        "consent_text": "consent",
        "instructions_text": "instructions",
        "completion_text": "thanks",
        "survey_items": json.dumps(defaults.default_survey_items()),
        "resume_window_minutes": "60",
        "prolific_completion_code": "",
        "completion_url": "",
    }
    response = admin_client.post("/admin/studies/study/add/", form)
    assert response.status_code == 302, response.content.decode()[:2000]
    assert Study.objects.get(slug="paper").intervals_s == [1.5, 1.0, 0.5]
    bad = admin_client.post("/admin/studies/study/add/", {**form, "slug": "bad", "key_wrong": "j"})
    assert bad.status_code == 200 and b"must differ" in bad.content
    assert not Study.objects.filter(slug="bad").exists()
