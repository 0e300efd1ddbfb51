"""Staff build a study from the form in Chromium: preview it, save it, then take it through
its pilot link as a participant would; the pilot session is kept apart from real data."""

import pytest

from tests.browser.staff_login import log_in_as_staff

pytestmark = [pytest.mark.browser, pytest.mark.integration, pytest.mark.django_db(transaction=True)]


def test_build_preview_save_and_pilot_a_study(page, daphne_server):
    from studies.models import Study, StudySession

    log_in_as_staff(page, daphne_server, "/staff/studies/new/", "builder")
    page.fill("input[name=slug]", "pilot-me")
    page.fill("input[name=title]", "Pilot me")
    page.fill("input[name=intervals_s]", "0.8, 0.4")
    page.uncheck("input[name=is_active]")  # a draft: only the pilot link opens it
    page.fill("textarea[name=consent_text]", "First paragraph.\n\nSecond paragraph.")
    # the preview follows the typing (no click), and says what is wrong while it is wrong
    preview = page.locator("#builder-preview")
    page.wait_for_function(
        "() => (document.getElementById('builder-preview') || {}).innerText?.includes('Second paragraph.')"
    )
    assert "0.8 s or 0.4 s" in preview.inner_text()
    page.fill("input[name=intervals_s]", "0.8, fast")
    page.wait_for_function(
        "() => (document.getElementById('builder-preview') || {}).innerText?.includes('waits for valid settings')"
    )
    page.fill("input[name=intervals_s]", "0.8, 0.4")
    page.get_by_role("button", name="Preview").click()  # the button works without the script too
    preview.wait_for()
    assert "Second paragraph." in preview.inner_text() and "0.8 s or 0.4 s" in preview.inner_text()
    assert not Study.objects.filter(slug="pilot-me").exists()
    page.get_by_role("button", name="Save").click()
    page.wait_for_url(f"{daphne_server}/staff/studies/pilot-me/edit/")
    pilot = page.locator("#pilot-link").get_attribute("href")
    page.goto(pilot)
    page.get_by_role("button", name="I agree to take part").click()
    page.wait_for_url(f"{daphne_server}/study/pilot-me/run/")
    session = StudySession.objects.get(study__slug="pilot-me")
    assert session.pilot
