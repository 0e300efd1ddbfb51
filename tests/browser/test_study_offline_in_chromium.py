"""Data is never lost: a real 30-second network outage in the middle of an instance (the
browser context offline), then an outage at the very end - the Prolific redirect waits until
the server confirms it holds everything."""

from __future__ import annotations

import time

import pytest

pytestmark = [pytest.mark.browser, pytest.mark.integration, pytest.mark.slow]

PROLIFIC = "PROLIFIC_PID=5f0a1b2c3d4e5f6a7b8c9d0e&STUDY_ID=offline-study&SESSION_ID=abc123"
OUTAGE_S = 30.0


@pytest.mark.django_db(transaction=True)
def test_a_30_second_outage_mid_instance_loses_nothing(page, daphne_server):
    from studies.models import BatchReceipt, MoveEvent, Study, StudySession
    from tests.browser.study_driver import StudyDriver

    study = Study.objects.create(
        slug="offline",
        title="Offline",
        intervals_s=[0.5],
        trials_per_instance=2,  # two trials of >= 30 moves: the outage spans both
        max_moves_per_trial=40,
        practice_moves=0,
        lead_in_s=0.5,
        prolific_completion_code="OFFLINE1",
    )
    redirects: list[str] = []
    page.route(
        "https://app.prolific.com/**",
        lambda route: (
            redirects.append(route.request.url),
            route.fulfill(status=200, content_type="text/html", body="<h1>Prolific</h1>"),
        ),
    )
    driver = StudyDriver(page, daphne_server, study.slug)
    driver.consent(PROLIFIC)
    session = StudySession.objects.get(study=study)
    state = {"offline_at": None, "online_at": None, "checked": False, "during": set()}

    def outage() -> None:
        shown = [d for d in driver.shown() if d["phase"] == "main"]
        now = time.monotonic()
        if state["offline_at"] is None and len(shown) >= 4:
            page.context.set_offline(True)
            state["offline_at"] = now
        elif state["offline_at"] and state["online_at"] is None:
            state["during"].update((d["trial"], d["move"]) for d in shown)
            if not state["checked"] and now - state["offline_at"] > OUTAGE_S - 8:
                # Half-way: the page says so, and the records wait in localStorage.
                status = page.locator("#save-status").inner_text()
                assert "No connection" in status, status
                unsent = int(page.evaluate("document.getElementById('study').dataset.unsent"))
                stored = page.evaluate(
                    "Object.keys(localStorage).filter(k => !k.endsWith(':current'))"
                    ".map(k => JSON.parse(localStorage[k]).records.length)"
                )
                assert unsent >= 10 and sum(stored) >= unsent
                state["checked"] = True
            if now - state["offline_at"] >= OUTAGE_S:
                page.context.set_offline(False)
                state["online_at"] = now

    driver.drive(until="survey", respond=lambda d: "j", on_tick=outage, timeout=150)
    shown_total = len(driver.shown())
    assert state["checked"] and state["online_at"] - state["offline_at"] >= OUTAGE_S
    shown_during = state["during"]
    assert len(shown_during) >= 40  # 30 s at a move every 0.5 s, across the trial boundary
    assert {trial for trial, _ in shown_during} == {0, 1}

    # The end: offline again while the last survey is sent. No redirect before the server
    # confirms; then everything arrives once and the participant goes to Prolific.
    page.context.set_offline(True)
    driver.drive(until="saving", timeout=20)
    page.wait_for_timeout(4000)
    assert driver.view() == "saving" and not redirects
    session.refresh_from_db()
    assert session.status == StudySession.Status.IN_PROGRESS
    page.context.set_offline(False)
    deadline = time.monotonic() + 40
    while not redirects and time.monotonic() < deadline:
        page.wait_for_timeout(100)
    assert redirects == ["https://app.prolific.com/submissions/complete?cc=OFFLINE1"]

    session.refresh_from_db()
    assert session.status == StudySession.Status.COMPLETED
    moves = MoveEvent.objects.filter(session=session, phase="main")
    assert moves.count() == session.planned_moves() == shown_total
    # Every key pressed arrived, even offline: a move without a response is one the driver
    # never pressed for, or pressed for after it had gone (a loaded machine).
    unanswered = {
        (m.phase, m.instance, m.trial, m.move) for m in moves.filter(response__isnull=True)
    }
    late = driver.missed | set(driver.misdirected)
    assert unanswered <= late, unanswered - late
    assert len(late) <= shown_total // 10
    missed = {(trial, move) for _, _, trial, move in driver.unreliable()}
    for trial, move in shown_during:
        if (trial, move) not in missed:
            assert moves.get(trial=trial, move=move).response == "correct"
    assert BatchReceipt.objects.filter(session=session).count() >= 2
