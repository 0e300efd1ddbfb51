"""The staff study builder: a study made from a form (checked as the model checks it), a
preview of what participants read without saving, and a pilot link whose sessions stay out
of the real data."""

from __future__ import annotations

import re

import pytest

from studies.models import Study, StudySession
from tests.platform.studies.test_study_pages import consent

pytestmark = pytest.mark.django_db


def _form(**changes) -> dict:
    values = {
        "slug": "pace-test", "title": "Pace test", "is_active": "on", "intervals_s": "1, 0.5",
        "trials_per_instance": "2", "max_moves_per_trial": "6", "p_correct": "0.7",
        "lead_in_s": "0.5", "practice_moves": "2", "practice_interval_s": "1",
        "key_correct": "j", "key_wrong": "f", "resume_window_minutes": "30",
        "consent_text": "You watch an agent.\n\nYou may stop at any time.",
        "instructions_text": "Press a key for every move.", "completion_text": "Thanks.",
        "prolific_completion_code": "", "completion_url": "", "quotas": '{"prolific": 50}',
    }  # fmt: skip
    import json

    from studies import defaults

    values["maze"] = json.dumps(Study._meta.get_field("maze").default())
    values["survey_items"] = json.dumps(defaults.default_survey_items())
    values.update(changes)
    return values


@pytest.fixture
def staff(client, django_user_model):
    client.force_login(django_user_model.objects.create_user("pi", password="x", is_staff=True))
    return client


def test_preview_shows_what_participants_read_and_saves_nothing(staff):
    response = staff.post("/staff/studies/new/", {**_form(), "preview": "1"})
    assert response.status_code == 200
    page = response.content.decode()
    preview = page.split('id="builder-preview"')[1]
    assert "<p>You watch an agent.</p>" in preview and "You may stop at any time." in preview
    assert "2 parts of about" in preview and "1 s or 0.5 s" in preview
    assert not Study.objects.filter(slug="pace-test").exists()


def test_save_makes_a_study_that_runs(staff, client):
    response = staff.post("/staff/studies/new/", {**_form(), "save": "1"})
    assert response.status_code == 302 and response["Location"] == "/staff/studies/pace-test/edit/"
    study = Study.objects.get(slug="pace-test")
    assert study.intervals_s == [1.0, 0.5] and study.quotas == {"prolific": 50}
    assert consent(client, "pace-test").status_code == 303  # a participant can start it


@pytest.mark.parametrize(
    "field, value, problem",
    [
        ("intervals_s", "fast, slow", "seconds separated by commas"),
        ("intervals_s", "0.01", "between 0.2 and 10"),
        ("quotas", '{"facebook": 3}', "unknown source"),
        ("key_wrong", "j", "must differ"),
        ("maze", '{"layout": ["111"]}', ""),
        ("survey_items", "[{}]", ""),
    ],
)
def test_a_bad_setting_is_named_and_nothing_is_saved(staff, field, value, problem):
    response = staff.post("/staff/studies/new/", {**_form(**{field: value}), "save": "1"})
    assert response.status_code == 400
    errors = re.findall(r'data-field="([a-z_]+)">([^<]*)<', response.content.decode())
    named = {f for f, _ in errors}
    assert field in named or "__all__" in named, errors
    assert problem in " ".join(message for _, message in errors)
    assert not Study.objects.filter(slug="pace-test").exists()


def test_pilot_sessions_are_kept_apart_from_real_data(staff, client, small_study, browser_records):
    from studies.selectors import study_export_rows, study_live_counts

    small_study.is_active = False  # a draft: only the pilot link opens it
    small_study.save()
    page = staff.get(f"/staff/studies/{small_study.slug}/edit/").content.decode()
    import html
    from urllib.parse import parse_qsl, urlsplit

    pilot = html.unescape(re.search(r'id="pilot-link">([^<]+)<', page).group(1))
    params = dict(parse_qsl(urlsplit(pilot).query))
    assert client.get(f"/study/{small_study.slug}/").status_code in (404, 410)  # not active
    started = consent(client, small_study.slug, params)
    assert started.status_code == 303
    session = StudySession.objects.get()
    assert session.pilot
    closed = client.get(f"/study/{small_study.slug}/").status_code
    forged = client.get(f"/study/{small_study.slug}/", {"pilot": "made-up"})
    assert forged.status_code == closed  # a draft does not tell a forged link it exists
    small_study.is_active = True
    small_study.save()
    forged = client.get(f"/study/{small_study.slug}/", {"pilot": "made-up"})
    assert forged.status_code == 400 and "pilot link is not valid" in forged.content.decode()
    assert study_live_counts(small_study)["completed"] == 0
    assert study_live_counts(small_study)["pilot_sessions"] == 1
    assert list(study_export_rows(small_study)) == []
    assert staff.get(f"/staff/studies/{small_study.slug}/sessions.csv?pilot=1").status_code == 200


def test_the_builder_is_for_staff_only(client):
    response = client.get("/staff/studies/new/")
    assert response.status_code == 302 and "/accounts/login/" in response["Location"]
