"""The study builder as a researcher uses it (issue 25): human labels with units, broken
JSON named by line and column, a preview with one playable trial on every page load,
warnings where the texts contradict the plan, and new studies saved as drafts."""

from __future__ import annotations

import json
import re

import pytest

from studies import defaults
from studies.consistency import text_warnings
from studies.models import Study
from tests.platform.studies.test_study_builder import _form

pytestmark = pytest.mark.django_db


@pytest.fixture
def staff(client, django_user_model):
    client.force_login(django_user_model.objects.create_user("pi", password="x", is_staff=True))
    return client


def _errors(response) -> dict[str, str]:
    found = re.findall(r'data-field="([a-z_]+)">(.*?)</p>', response.content.decode(), re.S)
    return {field: message for field, message in found}


def test_labels_are_human_text_with_units(staff):
    html = staff.get("/staff/studies/new/").content.decode()
    for label in (
        "Countdown before each trial (seconds)",
        "Share of correct moves (probability, 0 to 1)",
        "Time to resume an interrupted session (minutes)",
        "Pace of the practice (seconds between moves)",
    ):
        assert f">{label}</label>" in html, label
    for raw in (">Lead in s<", ">P correct<", ">Practice interval s<", ">Survey items<"):
        assert raw not in html, raw


@pytest.mark.parametrize(
    "field, text, line, column",
    [
        ("maze", '{"layout": ["111",\n "101"\n "111"], "start": [0, 0]}', 3, 2),
        ("survey_items", '[\n {"key": "a", "type": "yesno", "text": "Q?"},\n]', 3, 1),
        ("survey_items", '[{"key": "a" "type": "yesno"}]', 1, 14),
        ("quotas", '{"prolific": 10,,}', 1, 17),
        ("maze", "{'layout': []}", 1, 2),
    ],
)
def test_broken_json_says_line_and_column(staff, field, text, line, column):
    response = staff.post("/staff/studies/new/", {**_form(**{field: text}), "save": "1"})
    assert response.status_code == 400
    message = _errors(response)[field]
    assert f"line {line}, column {column}" in message, message
    assert "Enter a valid JSON" not in message
    assert "^" in message  # a caret under the place
    assert not Study.objects.filter(slug="pace-test").exists()


def test_json_fields_are_shown_indented_for_editing(staff):
    html = staff.get("/staff/studies/new/").content.decode()
    maze = html.split('name="maze"')[1].split("</textarea>")[0]
    assert "\n" in maze and "&quot;layout&quot;" in maze


def test_a_new_study_is_a_draft_until_staff_activate_it(staff):
    html = staff.get("/staff/studies/new/").content.decode()
    checkbox = re.search(r'<input type="checkbox" name="is_active"[^>]*>', html).group(0)
    assert "checked" not in checkbox
    values = _form()
    del values["is_active"]  # as the untouched form sends it
    assert staff.post("/staff/studies/new/", {**values, "save": "1"}).status_code == 302
    study = Study.objects.get(slug="pace-test")
    assert not study.is_active
    edit = staff.get("/staff/studies/pace-test/edit/").content.decode()
    assert "Draft (inactive)" in edit and "saved: a draft (inactive)" in edit
    staff.post("/staff/studies/pace-test/edit/", {**values, "is_active": "on", "save": "1"})
    study.refresh_from_db()
    assert study.is_active
    assert "<strong>Active</strong>" in staff.get("/staff/studies/pace-test/edit/").content.decode()


def test_a_study_added_in_the_admin_starts_inactive_too(admin_client):
    html = admin_client.get("/admin/studies/study/add/").content.decode()
    checkbox = re.search(r'<input type="checkbox" name="is_active"[^>]*>', html).group(0)
    assert "checked" not in checkbox


def test_the_preview_is_there_on_load_with_one_playable_trial(staff, small_study):
    for path in ("/staff/studies/new/", "/staff/studies/small/edit/"):
        html = staff.get(path).content.decode()
        preview = html.split('id="builder-preview"')[1]
        assert "What participants will read" in preview and 'id="preview-play"' in preview
        data = json.loads(
            re.search(
                r'id="preview-trial-data" type="application/json">(.*?)</script>', html
            ).group(1)
        )
        assert 1 <= len(data["moves"]) <= 16
        assert all(set(m) == {"from", "to", "correct"} for m in data["moves"])
        assert data["maze"]["layout"] and data["keys"]["correct"] != data["keys"]["wrong"]
    edit = staff.get("/staff/studies/small/edit/").content.decode()
    data = json.loads(re.search(r'"preview-trial-data" type="application/json">(.*?)<', edit)[1])
    assert data["interval_s"] == small_study.intervals_s[0]


def test_the_preview_trial_follows_the_form(staff):
    response = staff.post("/staff/studies/new/", {**_form(intervals_s="0.75"), "preview": "1"})
    html = response.content.decode()
    data = json.loads(re.search(r'"preview-trial-data" type="application/json">(.*?)<', html)[1])
    assert data["interval_s"] == 0.75 and "at 0.75 s a move" in html


# ------------------------------------------------------------------ texts against the plan
def _study(**changes) -> Study:
    texts = {"consent_text": "", "instructions_text": "", "completion_text": ""}
    values = {"intervals_s": [1.0, 0.5], "key_correct": "j", "key_wrong": "f", **texts}
    return Study(**{**values, "practice_interval_s": 1.0, "lead_in_s": 3.0, **changes})


OLD_CONSENT = defaults.CONSENT_TEXT.replace("After each part", "After each of three parts")
"""The consent text new studies got until migration 0008 (many studies still have it)."""


def test_the_default_consent_text_fits_any_number_of_parts(staff):
    assert "three" not in defaults.CONSENT_TEXT and "After each part" in defaults.CONSENT_TEXT
    assert text_warnings(_study(consent_text=defaults.CONSENT_TEXT), parts=2, minutes=3) == []


def test_the_old_default_consent_text_is_flagged_for_a_two_part_study(staff):
    response = staff.post(
        "/staff/studies/new/",
        {**_form(consent_text=OLD_CONSENT), "preview": "1"},
    )
    warnings = response.content.decode().split('id="builder-warnings"')[1].split("</div>")[0]
    assert "“three parts”" in warnings and "the study has 2 parts" in warnings
    saved = staff.post("/staff/studies/new/", {**_form(consent_text=OLD_CONSENT), "save": "1"})
    assert saved.status_code == 302  # a warning does not stop a save, but it is repeated
    edit = staff.get(saved["Location"]).content.decode()
    assert "Check the texts: the consent text says “three parts”" in edit


@pytest.mark.parametrize(
    "text, expected",
    [
        ("After each of three parts you answer.", "the study has 2 parts"),
        ("There are 4 blocks.", "the study has 2 parts"),
        ("It takes about 45 minutes.", "takes about 3 minutes"),
        ('Press "k" for a correct move.', "names the key “K”"),
        ("Press Q when a move is wrong.", "names the key “Q”"),
        ("The agent moves every 2.5 s.", "quotes “2.5 s”"),
    ],
)
def test_a_text_that_contradicts_the_plan_is_named(text, expected):
    warnings = text_warnings(_study(instructions_text=text), parts=2, minutes=3)
    assert any(expected in w["message"] for w in warnings), warnings
    assert all(w["field"] == "instructions_text" for w in warnings)


@pytest.mark.parametrize(
    "text",
    [
        "After each of two parts you answer.",
        "It takes about 3 minutes.",
        "Press J for a correct move, F for a wrong one; press a key for every move.",
        "The agent moves every 0.5 s, then every 1 s.",
        "A short study. I hope you like it.",
    ],
)
def test_a_text_that_agrees_with_the_plan_is_not_flagged(text):
    assert text_warnings(_study(consent_text=text), parts=2, minutes=3) == []


@pytest.mark.parametrize(
    "hostile",
    [
        "<script>alert(1)</script>",
        '"><img src=x onerror=alert(1)>',
        "</script><script>alert(2)</script>",
        "{{ request.user }} {% csrf_token %}",
    ],
)
def test_texts_in_the_preview_and_its_trial_are_inert(staff, hostile):
    items = defaults.default_survey_items()[:1]
    items[0]["text"] = hostile
    values = _form(
        title=hostile, consent_text=hostile, instructions_text=hostile,
        survey_items=json.dumps(items),
    )  # fmt: skip
    html = staff.post("/staff/studies/new/", {**values, "preview": "1"}).content.decode()
    preview = html.split('id="builder-preview"')[1].split("</section>")[0]
    assert hostile not in preview or hostile.startswith("{{")
    assert "<script>alert" not in preview and "<img src=x" not in preview
    assert "request.user }}" in preview or not hostile.startswith("{{")  # not evaluated
    trial = preview.split('id="preview-trial-data"')[1].split("</script>")[0]
    assert "alert" not in trial  # the trial's data holds no text of the study
