"""Crowd platforms in real Chromium: the study inside MTurk's ExternalQuestion iframe (preview,
then the assignment, then the externalSubmit post), framing by other sites refused, and a
participant who declines."""

from __future__ import annotations

import time
from urllib.parse import parse_qs, urlencode

import pytest

pytestmark = [pytest.mark.browser, pytest.mark.integration]

MTURK_HOST = "https://workersandbox.mturk.com"


def mturk_query(assignment: str) -> str:
    return urlencode(
        {
            "assignmentId": assignment,
            "hitId": "3HITABC",
            "workerId": "A2WORKER99",
            "turkSubmitTo": MTURK_HOST,
        }
    )


def short_study(slug: str):
    from studies.models import Study

    return Study.objects.create(
        slug=slug,
        title="Crowd test",
        intervals_s=[0.5],
        trials_per_instance=1,
        max_moves_per_trial=4,
        practice_moves=0,
        lead_in_s=0.3,
    )


@pytest.fixture
def mturk_page(browser):
    """A tab whose https MTurk pages (routed, no network) may frame the loopback server, as
    Chromium's Local Network Access lets a site do once the user allowed it."""
    context = browser.new_context()
    context.grant_permissions(["local-network-access"], origin=MTURK_HOST)
    try:
        yield context.new_page()
    finally:
        context.close()


@pytest.mark.django_db(transaction=True)
def test_mturk_external_question_in_its_iframe(mturk_page, daphne_server):
    from studies.models import StudySession
    from tests.browser.study_driver import StudyDriver

    page = mturk_page
    study = short_study("mturk")
    submitted: list[dict] = []
    frame_src = {"url": ""}

    def mturk(route):
        request = route.request
        if request.url.startswith(f"{MTURK_HOST}/mturk/externalSubmit"):
            status = StudySession.objects.get(study=study).status
            submitted.append({"form": parse_qs(request.post_data or ""), "status": status})
            route.fulfill(status=200, content_type="text/html", body="<p>HIT submitted</p>")
        else:
            html = f'<h1>HIT</h1><iframe id="q" src="{frame_src["url"]}" width="900" height="900"></iframe>'
            route.fulfill(status=200, content_type="text/html", body=html)

    page.route(f"{MTURK_HOST}/**", mturk)
    entry = f"{daphne_server}/study/{study.slug}/"

    frame_src["url"] = entry + "?" + mturk_query("ASSIGNMENT_ID_NOT_AVAILABLE")
    page.goto(f"{MTURK_HOST}/preview")
    preview = page.frame_locator("#q").locator("#preview")
    assert "Accept the HIT" in preview.inner_text()
    assert StudySession.objects.count() == 0

    frame_src["url"] = entry + "?" + mturk_query("3ASSIGN0001")
    page.goto(f"{MTURK_HOST}/task")
    frame = page.frame_locator("#q")
    frame.get_by_role("button", name="I agree to take part").click()
    study_frame = next(f for f in page.frames if f.url.startswith(daphne_server))
    driver = StudyDriver(page, daphne_server, study.slug, frame=study_frame)
    driver.wait_for("location.pathname.endsWith('/run/')")
    driver.wait_view("instructions")
    frame.locator("h1").click()  # give the iframe the keyboard focus, as a worker's click does
    driver.drive(until="done", respond=lambda d: "j", timeout=60)
    deadline = time.monotonic() + 10
    while not submitted and time.monotonic() < deadline:
        page.wait_for_timeout(100)
    assert submitted, "the HIT was not submitted"
    assert submitted[0]["form"]["assignmentId"] == ["3ASSIGN0001"]
    assert submitted[0]["status"] == StudySession.Status.COMPLETED  # only after the server had all
    session = StudySession.objects.get(study=study)
    assert session.participant.source == "mturk" and session.crowd["hit_id"] == "3HITABC"


@pytest.mark.django_db(transaction=True)
def test_other_sites_cannot_frame_the_study(browser, daphne_server):
    study = short_study("framing")
    context = browser.new_context()
    context.grant_permissions(["local-network-access"], origin="https://evil.example")
    page = context.new_page()
    page.route(
        "https://evil.example/**",
        lambda route: route.fulfill(
            status=200,
            content_type="text/html",
            body=f'<iframe id="q" src="{daphne_server}/study/{study.slug}/"></iframe>',
        ),
    )
    page.goto("https://evil.example/")
    page.wait_for_timeout(1000)
    frames = [f for f in page.frames if f != page.main_frame]
    texts = []
    for frame in frames:
        try:
            texts.append(frame.evaluate("document.body ? document.body.innerText : ''"))
        except Exception:  # noqa: BLE001 - a blocked frame may have no document to read
            texts.append("")
    assert frames and not any("I agree to take part" in text for text in texts)
    context.close()


@pytest.mark.django_db(transaction=True)
def test_declining_in_the_browser_records_only_the_refusal(page, daphne_server):
    from studies.models import ConsentRefusal, Participant

    study = short_study("decline")
    page.goto(f"{daphne_server}/study/{study.slug}/?PROLIFIC_PID=6000000000000000000000aa")
    page.get_by_role("button", name="I do not agree").click()
    page.locator("#declined").wait_for()
    assert "return your submission on Prolific" in page.locator("#declined").inner_text()
    assert ConsentRefusal.objects.filter(study=study).count() == 1
    assert Participant.objects.count() == 0
