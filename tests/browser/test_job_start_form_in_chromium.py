"""The job start form in Chromium: choosing a kind brings its example and its description,
what was typed by hand is never replaced, and a refused start comes back as typed."""

import json

import pytest

from tests.browser.staff_login import log_in_as_staff

pytestmark = [pytest.mark.browser, pytest.mark.integration, pytest.mark.django_db(transaction=True)]


def test_the_kind_brings_its_example_and_typed_settings_survive(page, daphne_server):
    from jobs.kinds import KINDS

    log_in_as_staff(page, daphne_server, "/jobs/", "starter")
    errors: list[str] = []  # the page's own script failing (a refused start's 400 is no error)
    page.on("pageerror", lambda error: errors.append(str(error)))

    page.select_option("#job-kind", "reproduce")
    assert json.loads(page.input_value("#job-settings")) == KINDS["reproduce"].example()
    assert page.locator("#settings-reproduce").get_attribute("open") is not None
    assert page.locator("#settings-diagnostic").get_attribute("open") is None

    page.fill("#job-settings", '{"steps": 0}')  # typed by hand: kept whatever the kind
    page.select_option("#job-kind", "diagnostic")
    assert page.input_value("#job-settings") == '{"steps": 0}'
    page.get_by_role("button", name="Start job").click()
    page.wait_for_selector("#start-problem")
    assert "settings.steps must be an integer" in page.locator("#start-problem").inner_text()
    assert page.input_value("#job-settings") == '{"steps": 0}'
    assert page.input_value("#job-kind") == "diagnostic"

    page.fill("#job-settings", '{"steps": 1, "seconds_per_step": 0}')
    page.get_by_role("button", name="Start job").click()
    page.wait_for_url(f"{daphne_server}/jobs/*/")
    assert errors == []
