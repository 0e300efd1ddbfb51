"""A participant's whole journey through a (short) study in real Chromium: consent,
instructions, practice, counterbalanced instances with surveys, completion - and what the
server holds afterwards."""

import time

import pytest

HIDE_JS = """
window.__visibility = "hidden";
Object.defineProperty(document, "visibilityState", {
  get: () => window.__visibility, configurable: true,
});
document.dispatchEvent(new Event("visibilitychange"));
"""
SHOW_JS = """
window.__visibility = "visible";
document.dispatchEvent(new Event("visibilitychange"));
"""

pytestmark = [pytest.mark.browser, pytest.mark.integration]


def short_study(slug="flow", **overrides):
    from studies.models import Study

    values = {
        "slug": slug,
        "title": "Flow test",
        "intervals_s": [0.6, 0.4],
        "trials_per_instance": 1,
        "max_moves_per_trial": 5,
        "practice_moves": 2,
        "practice_interval_s": 0.5,
        "lead_in_s": 0.3,
        **overrides,
    }
    return Study.objects.create(**values)


def truth_key(study_session):
    """Press the key the oracle says, for every move shown (a perfect participant)."""

    def respond(detail):
        plan = study_session().plan
        if detail["phase"] == "practice":
            move = plan["practice"][detail["move"]]
        else:
            move = plan["instances"][detail["instance"]]["trials"][detail["trial"]][detail["move"]]
        return "j" if move["outcome"] == "correct" else "f"

    return respond


@pytest.mark.django_db(transaction=True)
def test_a_participant_takes_the_whole_study(page, daphne_server):
    from studies.models import MoveEvent, StudySession, SurveyResponse
    from tests.browser.study_driver import StudyDriver

    study = short_study()
    driver = StudyDriver(page, daphne_server, study.slug)
    driver.consent()
    assert page.evaluate("window.crossOriginIsolated") is True
    assert page.evaluate("location.href").endswith("/run/")  # the token left the address bar
    assert driver.view() == "instructions"
    assert page.locator("#view-instructions .key-correct").inner_text() == "J"
    assert page.locator("#view-instructions .key-wrong").inner_text() == "F"

    session = StudySession.objects.get()
    hiding = {"step": 0, "at": 0.0}

    def switch_tabs_once():
        """Mid-trial the participant switches to another tab for a moment."""
        main = [d for d in driver.shown() if d["phase"] == "main"]
        if hiding["step"] == 0 and len(main) >= 2:
            page.evaluate(HIDE_JS)
            hiding.update(step=1, at=time.monotonic(), after=main[-1]["move"], unit=main[-1])
        elif hiding["step"] == 1 and time.monotonic() - hiding["at"] > 0.5:
            assert driver.view() == "trial"  # the trial stopped; nothing moves while hidden
            page.evaluate(SHOW_JS)
            driver.wait_view("paused")
            hiding["step"] = 2

    driver.drive(respond=truth_key(lambda: session), on_tick=switch_tabs_once, timeout=90)
    assert hiding["step"] == 2
    assert "Thank you" in page.locator("#view-done").inner_text()

    session.refresh_from_db()
    assert session.status == StudySession.Status.COMPLETED
    main = MoveEvent.objects.filter(session=session, phase="main")
    assert main.count() == session.planned_moves()
    assert MoveEvent.objects.filter(session=session, phase="practice").count() == 2
    # Every move has the driver's key, but for moves already replaced when the driver polled
    # (no key pressed) or when its key reached the page (a loaded machine; see
    # StudyDriver.missed and .misdirected).
    unanswered = {
        (e.phase, e.instance, e.trial, e.move) for e in main.filter(response__isnull=True)
    }
    # The move on screen when the tab was hidden is closed as interrupted: a key the driver
    # sent for it after the page went hidden reached no trial (a hidden tab takes no keys).
    interrupted = {(e.phase, e.instance, e.trial, e.move) for e in main.filter(interrupted=True)}
    assert len(interrupted) == 1
    assert unanswered - interrupted <= driver.missed | set(driver.misdirected)
    assert len(driver.missed) + len(driver.misdirected) <= main.count() // 10
    answered = main.filter(response__isnull=False)
    unreliable = driver.unreliable()
    assert all(  # the driver pressed the oracle's key
        e.response_correct
        for e in answered
        if (e.phase, e.instance, e.trial, e.move) not in unreliable
    )
    assert all(0 < e.latency_ms < 1000 for e in answered)
    assert SurveyResponse.objects.filter(session=session).count() == 2
    # Intervals as the server ordered them; the page showed each instance at its pace.
    for position, interval in enumerate(session.order):
        assert set(main.filter(instance=position).values_list("interval_s", flat=True)) == {
            interval
        }
    shown = [d for d in driver.shown() if d["phase"] == "main"]
    paused_at = (hiding["unit"]["instance"], hiding["unit"]["trial"], hiding["after"])
    pairs = [
        (a, b)
        for a, b in zip(shown, shown[1:], strict=False)
        if (a["instance"], a["trial"]) == (b["instance"], b["trial"])
        and (a["instance"], a["trial"], a["move"]) != paused_at  # the pause restarts the clock
    ]
    assert len(pairs) >= len(shown) - 3
    for a, b in pairs:  # an absolute schedule: exactly one interval apart, whatever the frames
        assert b["scheduled"] - a["scheduled"] == pytest.approx(b["interval"])
    assert session.cross_origin_isolated is True and session.timer_resolution_ms <= 0.1
    assert session.browser.lower().startswith(("chrom", "headless")), session.browser
    assert session.os == "Linux" and session.refresh_hz and session.frames > 0
    # The tab switch paused the trial, was counted, and flags the session's timing.
    assert session.hidden_count == 1 and session.poor_timing
    assert any("hidden" in note for note in session.timing_notes)
    assert main.filter(interrupted=True).count() == 1
    # A reload after completion shows the completion again, and the page has nothing unsent.
    page.reload()
    driver.wait_view("done")
    assert page.evaluate("document.getElementById('study').dataset.unsent") in (None, "0")
    # Back on the study's link, a finished participant is told so, never "continue".
    page.goto(f"{daphne_server}/study/{study.slug}/")
    page.wait_for_selector("#existing-session .completed", state="visible")
    assert page.locator("#existing-session .in-progress").is_hidden()
    assert page.locator("#consent-form").is_hidden()
