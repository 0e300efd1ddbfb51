"""Latency accuracy in real Chromium: keys pressed at known delays after each move, compared
with what the server stored.

Ground truth comes from outside the study's code:

- the onset of each move is found by an independent observer that samples the rendered
  canvas after every frame (``tests.browser.study_driver.OBSERVER_JS``) - the first frame whose pixels
  show the move;
- each key is sent through the DevTools protocol with its ``timestamp`` set to that onset
  plus a known delay, so the browser's keydown ``event.timeStamp`` is the intended press time
  whatever the delivery delay of the test harness;
- the press time the test holds the study to is that ``event.timeStamp`` as the test's own
  capture listener saw it. Chromium maps CDP's wall-clock ``timestamp`` onto its monotonic
  clock with the offset of the moment it dispatches, so a wall-clock step on the machine (NTP)
  moves the stamp off the intended time by the step; the offset is reported, never assumed.

The error of a stored latency is ``latency_ms - (keydown timeStamp - observed onset)``:
everything the study adds (onset capture, key assignment, rounding, storage). The goal from the issue (after Bridges et al.
2020, PsychoJS < 3.5 ms SD): SD below 3.5 ms and no error above one frame. The same presses
timed the naive way (``performance.now()`` in the key handler) are reported beside it.
"""

from __future__ import annotations

import random
import statistics
import time

import pytest

pytestmark = [pytest.mark.browser, pytest.mark.integration, pytest.mark.slow]


@pytest.mark.django_db(transaction=True)
def test_stored_latencies_match_known_key_delays(page, daphne_server):
    from studies.models import MoveEvent, Study, StudySession
    from studies.move_plans import maze_spec
    from tests.browser.study_driver import StudyDriver, press_at

    study = Study.objects.create(
        slug="timing",
        title="Timing",
        intervals_s=[1.0, 0.5],
        trials_per_instance=1,
        max_moves_per_trial=16,
        practice_moves=0,
        lead_in_s=1.0,
    )
    driver = StudyDriver(page, daphne_server, study.slug)
    driver.consent()
    driver.set_colours(maze_spec()["colours"])
    cdp = page.context.new_cdp_session(page)
    origin = page.evaluate("performance.timeOrigin")
    rng = random.Random(20200)
    planned: dict[tuple, float] = {}  # move -> delay (ms)
    pressed: dict[tuple, float] = {}  # move -> the keydown's timeStamp (page ms)
    intervals: dict[tuple, float] = {}  # move -> its interval (ms)

    def press_due_keys() -> None:
        observed = page.evaluate("window.__studyTest.observed")
        now_page = time.time() * 1000 - origin
        for item in observed:
            ident = (item["instance"], item["trial"], item["move"])
            if ident not in planned:
                shown = next(
                    d for d in driver.shown() if (d["instance"], d["trial"], d["move"]) == ident
                )
                planned[ident] = rng.uniform(150.0, shown["interval"] - 150.0)
                intervals[ident] = shown["interval"]
            target = item["observed"] + planned[ident]
            if ident not in pressed and now_page >= target:
                pressed[ident] = target
                key = "j" if len(pressed) % 2 else "f"
                press_at(cdp, key=key, epoch_ms=origin + target)

    driver.drive(on_tick=press_due_keys, timeout=120)

    session = StudySession.objects.get(study=study)
    events = {
        (e.instance, e.trial, e.move): e
        for e in MoveEvent.objects.filter(session=session, phase="main")
    }
    observed = {
        (o["instance"], o["trial"], o["move"]): o
        for o in page.evaluate("window.__studyTest.observed")
    }
    keys = page.evaluate("window.__studyTest.keys")
    assert len(events) == session.planned_moves() == len(observed) == len(pressed)

    # The test's capture listener saw every letter key it sent, in the order it sent them
    # (the driver's Space presses on other screens are not letters): pair them up in order.
    letters = [k for k in keys if k["key"] in ("f", "j")]
    assert len(letters) == len(pressed), (len(letters), len(pressed))
    keydown = dict(zip(pressed, letters, strict=True))
    clock_offsets = [keydown[ident]["ts"] - target for ident, target in pressed.items()]

    # A key the page handled after the move's window and its 100 ms grace had closed cannot
    # be assigned (trial.js): on a loaded machine the harness can send a press that late.
    # Such presses are told apart by when the page handled them, counted, and left out.
    grace_ms = 100.0
    late = {
        ident
        for ident, key in keydown.items()
        if key["handled"] > observed[ident]["observed"] + intervals[ident] + grace_ms
    }
    assert len(late) <= len(events) // 10, late
    errors, onset_errors, naive_errors = [], [], []
    for ident, event in events.items():
        if ident in late:
            continue
        key = keydown[ident]
        delay = key["ts"] - observed[ident]["observed"]
        assert event.response is not None, ident
        errors.append(float(event.latency_ms) - delay)
        onset_errors.append(event.onset_ms - observed[ident]["observed"])
        naive_errors.append(key["handled"] - observed[ident]["observed"] - delay)
    frame = 1000.0 / session.refresh_hz
    figures = {
        "moves": len(errors),
        "late_presses_left_out": len(late),
        "cdp_clock_offset_max_abs_ms": max(abs(o) for o in clock_offsets),
        "error_mean_ms": statistics.fmean(errors),
        "error_sd_ms": statistics.stdev(errors),
        "error_max_abs_ms": max(abs(e) for e in errors),
        "onset_error_max_abs_ms": max(abs(e) for e in onset_errors),
        "naive_error_mean_ms": statistics.fmean(naive_errors),
        "naive_error_sd_ms": statistics.stdev(naive_errors),
        "naive_error_max_abs_ms": max(abs(e) for e in naive_errors),
        "frame_ms": frame,
        "frame_sd_ms": session.frame_interval_sd_ms,
        "dropped_frames": session.dropped_frames,
        "late_onsets": session.late_onsets,
        "cross_origin_isolated": session.cross_origin_isolated,
        "timer_resolution_ms": session.timer_resolution_ms,
    }
    rounded = {k: round(v, 3) if isinstance(v, float) else v for k, v in figures.items()}
    print("\nstudy latency accuracy:", rounded)
    assert session.cross_origin_isolated is True
    assert figures["error_sd_ms"] < 3.5
    assert figures["error_max_abs_ms"] < frame
    assert figures["onset_error_max_abs_ms"] < frame
