"""A phone or a tablet without a keyboard is told before consent that the study needs a
keyboard (the task is judged with two keys), and may go on when it has one attached; a
computer sees no such notice."""

import pytest

pytestmark = [pytest.mark.browser, pytest.mark.integration, pytest.mark.django_db(transaction=True)]


def _study():
    from studies.models import Study

    return Study.objects.create(
        slug="touch", title="Touch test", intervals_s=[0.6], trials_per_instance=1,
        max_moves_per_trial=3, practice_moves=2, lead_in_s=0.3,
    )  # fmt: skip


def test_a_touch_only_device_is_told_it_needs_a_keyboard(browser, daphne_server):
    study = _study()
    phone = browser.new_context(
        has_touch=True, is_mobile=True, viewport={"width": 390, "height": 800}
    )
    try:
        tab = phone.new_page()
        tab.goto(f"{daphne_server}/study/{study.slug}/")
        tab.wait_for_selector("#needs-keyboard", state="visible")
        assert "needs a keyboard" in tab.locator("#needs-keyboard").inner_text()
        agree = tab.locator("button[value=accept]")
        assert agree.is_disabled()
        tab.click("#has-keyboard")  # a keyboard attached: the participant's word goes
        assert agree.is_enabled() and tab.locator("#needs-keyboard").is_hidden()
    finally:
        phone.close()


def test_a_computer_sees_no_notice(page, daphne_server):
    study = _study()
    page.goto(f"{daphne_server}/study/{study.slug}/")
    page.wait_for_selector("#consent-form")
    page.wait_for_timeout(200)  # the page's script has run
    assert page.locator("#needs-keyboard").is_hidden()
    assert page.locator("button[value=accept]").is_enabled()
