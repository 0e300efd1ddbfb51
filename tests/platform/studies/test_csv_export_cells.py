"""CSV exports never hand a spreadsheet a formula: text a participant controls (the browser
and OS names their page reports) is exported with a leading apostrophe whenever its first
character could start one, whatever disguise it wears (``core.csv_cells``)."""

from __future__ import annotations

import csv
import io
import json

import pytest

from core.csv_cells import spreadsheet_safe

FORMULA = 'HYPERLINK("http://evil.example/?"&A1,"x")'
DISGUISED_STARTS = {
    "equals": "=",
    "plus": "+",
    "minus": "-",
    "at": "@",
    "tab": "\t",
    "carriage return": "\r",
    "line feed": "\n",
    "space": " ",
    "no-break space": "\u00a0",
    "ideographic space": "\u3000",
    "byte-order mark": "\ufeff",
    "zero-width space": "\u200b",
    "full-width equals": "\uff1d",
    "full-width plus": "\uff0b",
    "full-width minus": "\uff0d",
    "full-width at": "\uff20",
    "small equals": "\ufe66",
    "minus sign": "\u2212",
    "en dash": "\u2013",
}


@pytest.mark.parametrize("name", DISGUISED_STARTS)
def test_a_cell_starting_with_a_formula_character_in_any_disguise_is_text(name):
    value = DISGUISED_STARTS[name] + FORMULA
    assert spreadsheet_safe(value) == "'" + value


@pytest.mark.parametrize("value", ["Chrome 120", "macOS", "3.5", "", "a=b", "x-y", "naïve", "日本"])
def test_ordinary_text_is_left_as_it_is(value):
    assert spreadsheet_safe(value) == value


@pytest.mark.parametrize("value", [-5, 3.25, 0, None, True])
def test_numbers_and_other_values_stay_what_they_are(value):
    assert spreadsheet_safe(value) is value


@pytest.mark.django_db
def test_the_sessions_export_neutralises_every_disguise_a_browser_report_can_carry(
    client, admin_client, small_study
):
    from studies.services import session_start

    sent = {}
    for name, start in DISGUISED_STARTS.items():
        session, token = session_start(study=small_study, source="anonymous")
        browser = (start + "cmd|' /C calc'!A0")[:60]
        env = {
            "type": "env", "seq": 1, "user_agent": "x", "browser": browser, "os": start + "1+1",
            "coi": True, "timer_res_ms": 0.1, "refresh_hz": 60, "screen_w": 1, "screen_h": 1,
        }  # fmt: skip
        answer = client.post(
            "/study/small/api/records",
            data=json.dumps({"batch": 1, "records": [env]}),
            content_type="application/json",
            HTTP_AUTHORIZATION=f"Bearer {token}",
        )
        assert answer.status_code == 200, (name, answer.content)
        sent[str(session.public_id)] = (name, browser, start + "1+1")
    export = admin_client.get("/staff/studies/small/sessions.csv")
    assert export.status_code == 200
    rows = list(csv.DictReader(io.StringIO(b"".join(export.streaming_content).decode())))
    assert len(rows) == len(DISGUISED_STARTS)
    for row in rows:
        name, browser, os_name = sent[row["session"]]
        assert row["browser"] == "'" + browser, name  # kept whole, behind the apostrophe
        assert row["os"] == "'" + os_name, name
