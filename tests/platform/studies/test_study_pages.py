"""Participant pages: consent, crowd-platform links, preview, resume, one take per person,
cross-origin isolation headers, CSRF and privacy."""

from __future__ import annotations

import re
from urllib.parse import parse_qs, urlsplit

import pytest
from django.db import connection
from django.test import Client

from studies.models import ConsentRefusal, Participant, StudySession

pytestmark = pytest.mark.django_db

PROLIFIC = {"PROLIFIC_PID": "60b7c1d2e3f4a5b6c7d8e9f0", "STUDY_ID": "st42", "SESSION_ID": "se99"}
MTURK = {
    "workerId": "A1B2C3D4E5F6G7",
    "assignmentId": "3XYZASSIGNMENT123",
    "hitId": "3HITID456",
    "turkSubmitTo": "https://workersandbox.mturk.com",
}


def entry_blob(html: str) -> str:
    return re.search(r'name="entry" value="([^"]+)"', html).group(1)


def consent(client, slug, params=None, decision="accept"):
    page = client.get(f"/study/{slug}/", params or {})
    assert page.status_code == 200, page.content
    return client.post(
        f"/study/{slug}/consent/",
        {"entry": entry_blob(page.content.decode()), "decision": decision},
    )


def fragment(response) -> dict:
    location = response["Location"]
    assert urlsplit(location).path.endswith("/run/")
    return {k: v[0] for k, v in parse_qs(urlsplit(location).fragment).items()}


def test_the_demo_link_shows_the_consent_and_starts_a_session(client):
    page = client.get("/study/demo/")
    html = page.content.decode()
    assert page.status_code == 200
    assert "Consent" in html and "I agree to take part" in html and 'name="entry"' in html
    response = client.post(
        "/study/demo/consent/", {"entry": entry_blob(html), "decision": "accept"}
    )
    assert response.status_code == 303
    token = fragment(response)["t"]
    run = client.get("/study/demo/run/")
    assert run.status_code == 200 and b"studies/run.js" in run.content
    state = client.get("/study/demo/api/session", HTTP_AUTHORIZATION=f"Bearer {token}").json()
    assert state["study"]["slug"] == "demo"
    assert Participant.objects.get().source == "anonymous"


def test_participant_pages_are_cross_origin_isolated_and_framable_only_by_mturk(client):
    for path in ("/study/demo/", "/study/demo/run/", "/study/missing/"):
        response = client.get(path)
        assert response["Cross-Origin-Opener-Policy"] == "same-origin"
        assert response["Cross-Origin-Embedder-Policy"] == "require-corp"
        csp = response["Content-Security-Policy"]
        assert "frame-ancestors 'self' https://www.mturk.com https://workersandbox.mturk.com" in csp
        assert "script-src 'self'" in csp and "'unsafe-inline'" not in csp
        assert "X-Frame-Options" not in response  # framing is governed by the CSP
        assert "no-store" in response["Cache-Control"]
    static = client.get("/static/studies/run.js")
    assert static.status_code == 200


@pytest.mark.parametrize(
    "headers",
    [
        {"HTTP_SEC_FETCH_SITE": "cross-site"},
        {"HTTP_SEC_FETCH_SITE": "same-site"},
        {"HTTP_ORIGIN": "https://evil.example"},
        {"HTTP_ORIGIN": "null"},
        {"HTTP_SEC_FETCH_SITE": "same-origin", "HTTP_ORIGIN": "http://evil.example"},
    ],
)
def test_cross_site_form_posts_are_refused(client, headers):
    """CSRF protection without cookies (they would be third-party cookies in MTurk's iframe)."""
    blob = entry_blob(client.get("/study/demo/").content.decode())
    for path in ("/study/demo/consent/", "/study/demo/resume/"):
        response = client.post(path, {"entry": blob, "decision": "accept"}, **headers)
        assert response.status_code == 403, (path, headers)
    assert StudySession.objects.count() == 0


def test_same_origin_form_posts_pass_and_participant_pages_set_no_cookies():
    browser_like = Client(HTTP_SEC_FETCH_SITE="same-origin", HTTP_ORIGIN="http://testserver")
    page = browser_like.get("/study/demo/")
    assert not page.cookies
    response = browser_like.post(
        "/study/demo/consent/", {"entry": entry_blob(page.content.decode()), "decision": "accept"}
    )
    assert response.status_code == 303 and not response.cookies
    assert not browser_like.get("/study/demo/run/").cookies
    assert StudySession.objects.count() == 1


def test_a_forged_or_stale_entry_is_refused(client):
    response = client.post("/study/demo/consent/", {"entry": "forged", "decision": "accept"})
    assert response.status_code == 400 and StudySession.objects.count() == 0


def test_declining_records_only_the_refusal(client):
    response = consent(client, "demo", PROLIFIC, decision="decline")
    assert response.status_code == 200
    html = response.content.decode()
    assert "nothing about you has been recorded" in html and "return your submission" in html
    assert ConsentRefusal.objects.get().source == "prolific"
    assert Participant.objects.count() == 0 and StudySession.objects.count() == 0


def _all_stored_text() -> str:
    """Every row of every table, as text (to look for ids that must not be stored)."""
    chunks = []
    with connection.cursor() as cursor:
        for table in connection.introspection.table_names():
            cursor.execute(f'SELECT * FROM "{table}"')  # noqa: S608 - table names from Django
            chunks.append(repr(cursor.fetchall()))
    return "\n".join(chunks)


def test_prolific_ids_are_stored_only_as_hmacs_and_a_second_take_is_refused(client):
    response = consent(client, "demo", PROLIFIC)
    assert response.status_code == 303
    stored = _all_stored_text()
    for raw in (PROLIFIC["PROLIFIC_PID"], PROLIFIC["SESSION_ID"]):
        assert raw not in stored
    session = StudySession.objects.get()
    assert session.participant.source == "prolific"
    assert session.crowd["study_id"] == "st42" and len(session.crowd["session_key"]) == 64

    again = client.get("/study/demo/", PROLIFIC)
    assert again.status_code == 200 and b"already started" in again.content
    StudySession.objects.update(status="completed")
    done = client.get("/study/demo/", PROLIFIC)
    assert b"already completed" in done.content
    assert Participant.objects.count() == 1


def test_a_returning_worker_resumes_with_a_new_token_on_any_device(client):
    first = fragment(consent(client, "demo", PROLIFIC))["t"]
    state = client.get("/study/demo/api/session", HTTP_AUTHORIZATION=f"Bearer {first}").json()
    code = state["resume_code"]  # shown on the participant's study page
    other_device = Client()
    page = other_device.get("/study/demo/", PROLIFIC)
    assert b"Continue the study" in page.content
    blob = entry_blob(page.content.decode())
    resumed = other_device.post("/study/demo/resume/", {"entry": blob, "code": code.lower()})
    assert resumed.status_code == 303
    second = fragment(resumed)["t"]
    assert second != first
    old = client.get("/study/demo/api/session", HTTP_AUTHORIZATION=f"Bearer {first}")
    new = other_device.get("/study/demo/api/session", HTTP_AUTHORIZATION=f"Bearer {second}")
    assert old.status_code == 401 and new.status_code == 200
    assert StudySession.objects.get().resumes >= 1


def test_a_worker_id_alone_cannot_take_over_someone_elses_session(client):
    victim = fragment(consent(client, "demo", PROLIFIC))["t"]
    attacker = Client()
    page = attacker.get("/study/demo/", PROLIFIC)  # the victim's PROLIFIC_PID, typed in
    blob = entry_blob(page.content.decode())
    without = attacker.post("/study/demo/resume/", {"entry": blob})
    assert without.status_code == 400 and b"open in another browser" in without.content
    wrong = attacker.post("/study/demo/resume/", {"entry": blob, "code": "AAAA-AAAA"})
    assert wrong.status_code == 403 and b"not the resume code" in wrong.content
    still = client.get("/study/demo/api/session", HTTP_AUTHORIZATION=f"Bearer {victim}")
    assert still.status_code == 200  # the victim is not locked out
    assert StudySession.objects.get().resumes == 0


def test_the_browser_that_holds_the_token_resumes_without_a_code(client):
    token = fragment(consent(client, "demo", PROLIFIC))["t"]
    page = client.get("/study/demo/", PROLIFIC)
    resumed = client.post(
        "/study/demo/resume/", {"entry": entry_blob(page.content.decode()), "token": token}
    )
    assert resumed.status_code == 303


def test_mturk_preview_collects_nothing(client):
    page = client.get("/study/demo/", {**MTURK, "assignmentId": "ASSIGNMENT_ID_NOT_AVAILABLE"})
    assert page.status_code == 200
    html = page.content.decode()
    assert "Preview" in html and "Accept the HIT" in html and 'name="entry"' not in html
    assert Participant.objects.count() == 0


def test_mturk_workers_get_a_session_and_their_assignment_back_but_not_stored(client):
    response = consent(client, "demo", MTURK)
    assert response.status_code == 303
    assert fragment(response)["a"] == MTURK["assignmentId"]  # for the externalSubmit form
    stored = _all_stored_text()
    assert MTURK["workerId"] not in stored and MTURK["assignmentId"] not in stored
    crowd = StudySession.objects.get().crowd
    assert crowd["hit_id"] == "3HITID456"
    assert crowd["turk_submit_to"] == "https://workersandbox.mturk.com"


@pytest.mark.parametrize(
    "submit_to",
    ["https://evil.example", "javascript:alert(1)", "https://www.mturk.com.evil.example", ""],
)
def test_mturk_submit_addresses_outside_mturk_are_refused(client, submit_to):
    response = client.get("/study/demo/", {**MTURK, "turkSubmitTo": submit_to})
    assert response.status_code == 400
    assert b"Amazon Mechanical Turk" in response.content
    assert Participant.objects.count() == 0


def test_malformed_crowd_ids_are_refused(client):
    response = client.get("/study/demo/", {"PROLIFIC_PID": "<script>"})
    assert response.status_code == 400 and b"malformed" in response.content


def test_inactive_or_unknown_studies_are_closed(client, small_study):
    small_study.is_active = False
    small_study.save()
    assert client.get("/study/small/").status_code == 404
    assert client.get("/study/nope/").status_code == 404


def test_entry_and_consent_are_rate_limited_per_address(client, settings):
    settings.STUDIES_RATE_LIMITS = {**settings.STUDIES_RATE_LIMITS, "entry": (3, 60)}
    codes = [client.get("/study/demo/").status_code for _ in range(4)]
    assert codes == [200, 200, 200, 429]
    assert int(client.get("/study/demo/")["Retry-After"]) >= 1


def test_the_consent_page_shows_paragraphs_and_the_duration_of_this_study(client, small_study):
    from studies import selectors

    small_study.consent_text = "One line\nwrapped by an editor.\n\nA second paragraph."
    small_study.save()
    page = client.get("/study/small/").content.decode()
    assert "<p>One line wrapped by an editor.</p>" in page and "<br" not in page
    duration = selectors.study_duration(small_study)
    # 2 parts x 2 trials of at most 6 moves, instructions and two surveys: minutes, not fifteen
    assert duration["parts"] == 2 and 2 <= duration["minutes"] <= 5
    assert duration["paces"] == "1 s or 0.5 s"
    assert f"It takes about {duration['minutes']} minute" in page
    assert f"{duration['moves_per_part']} moves each, at one move every 1 s or 0.5 s" in page


def test_the_duration_grows_with_the_moves_and_paces_of_the_study(small_study):
    from studies import selectors
    from studies.models import Study

    longer = Study.objects.create(
        slug="longer", title="Longer", intervals_s=[2.0, 1.5], trials_per_instance=6,
        max_moves_per_trial=40, practice_moves=2, lead_in_s=3.0,
    )  # fmt: skip
    assert (
        selectors.study_duration(longer)["minutes"]
        > selectors.study_duration(small_study)["minutes"]
    )
