"""Resume: a reload mid-trial continues at the next move; the same worker on a second device
continues the same session (and cannot start another)."""

from __future__ import annotations

import pytest

pytestmark = [pytest.mark.browser, pytest.mark.integration]

PROLIFIC = "PROLIFIC_PID=60c0ffee0000000000000042&STUDY_ID=resume&SESSION_ID=s1"


@pytest.mark.django_db(transaction=True)
def test_reload_mid_trial_and_second_device_resume(browser, daphne_server):
    from studies.models import MoveEvent, Participant, Study, StudySession
    from tests.browser.study_driver import StudyDriver

    study = Study.objects.create(
        slug="resume",
        title="Resume",
        intervals_s=[0.6, 0.4],
        trials_per_instance=1,
        max_moves_per_trial=8,
        practice_moves=2,
        practice_interval_s=0.4,
        lead_in_s=0.3,
    )
    first_device = browser.new_context()
    page = first_device.new_page()
    driver = StudyDriver(page, daphne_server, study.slug)
    driver.consent(PROLIFIC)
    session = StudySession.objects.get(study=study)

    # Reload while the fifth move of the first instance is on screen.
    def reload_mid_trial():
        shown = [d for d in driver.shown() if d["phase"] == "main"]
        if len(shown) >= 5:
            raise StopIteration

    with pytest.raises(StopIteration):
        driver.drive(respond=lambda d: "j", on_tick=reload_mid_trial, timeout=60)
    answered = max(a for a in driver.answered if a[0] == "main")  # the last key pressed
    page.reload()
    driver.wait_view("welcome-back")
    driver.answered.clear()
    page.keyboard.press("Space")
    driver.wait_view("ready")
    page.keyboard.press("Space")
    driver.wait_view("trial")
    driver.wait_for("window.__studyTest.shown.length > 0")
    resumed = driver.shown()[0]
    assert (resumed["instance"], resumed["trial"]) == answered[1:3]
    assert resumed["move"] >= answered[3] + 1  # continues after the move on screen

    # Halfway through the second instance the worker moves to another device.
    def leave_in_second_instance():
        if any(d["phase"] == "main" and d["instance"] == 1 for d in driver.shown()):
            raise StopIteration

    with pytest.raises(StopIteration):
        driver.drive(respond=lambda d: "j", on_tick=leave_in_second_instance, timeout=60)
    code = page.locator("#view-welcome-back .resume-code").inner_text()  # what they noted
    assert len(code) == 9 and code[4] == "-"
    first_device.close()

    second_device = browser.new_context()
    page2 = second_device.new_page()
    driver2 = StudyDriver(page2, daphne_server, study.slug)
    page2.goto(driver2.url() + "?" + PROLIFIC)
    assert "already started" in page2.locator("#resume").inner_text()
    page2.get_by_label("Resume code").fill(code)
    page2.get_by_role("button", name="Continue the study").click()
    driver2.wait_for("location.pathname.endsWith('/run/')")
    driver2.wait_view("welcome-back")
    driver2.drive(respond=lambda d: "j", timeout=60)
    second_device.close()

    session.refresh_from_db()
    assert session.status == StudySession.Status.COMPLETED
    assert session.resumes >= 2  # the reload and the second device
    moves = MoveEvent.objects.filter(session=session, phase="main")
    assert moves.count() == session.planned_moves()
    # The move on screen at the reload is kept and marked interrupted - unless the page went
    # away within the same instant it was drawn, in which case it was shown again after the
    # reload. Either way nothing else is interrupted, and the key pressed just before the
    # reload is there.
    reloaded_trial = moves.filter(instance=resumed["instance"], trial=resumed["trial"])
    for move in reloaded_trial.filter(interrupted=True):
        assert move.move == resumed["move"] - 1
    pressed = moves.get(instance=answered[1], trial=answered[2], move=answered[3])
    assert pressed.response == "correct"
    assert Participant.objects.filter(study=study).count() == 1
