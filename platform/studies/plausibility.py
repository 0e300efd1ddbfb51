"""Whether a session's stored moves could have been shown to a person: what a bot that posts
every planned move at once cannot fake without taking the study's real time.

Two clocks are read. **The server's own** (:func:`arrival_reasons`): every move is stamped
with the time its batch reached the server (``MoveEvent.received_at``, the first delivery:
a re-sent move keeps its first stamp), and a move cannot reach the server before it was
shown. The plan says the earliest a move can be shown: the session starts at consent
(``StudySession.started_at``, the server's clock too), the practice moves come one
``practice_interval_s`` apart, then each trial's moves one ``interval_s`` apart (the time
between trials, surveys and instructions is the participant's and is not counted, so the
bound is a minimum). A move that arrived before ``started_at + SCHEDULE_SLACK x`` its
earliest time came faster than any page shows it, whatever timestamps the browser claims.
Arriving *late* is never held against a session: a network outage shows as late batches,
and a session resumed after one completes. Nothing the client sends moves these stamps, so
forged onsets, many small batches sent at once, one batch at the end, or another session's
batches replayed (moves are matched to this session's own plan and stamped on arrival) all
arrive too early.

**The browser's** (:func:`implausible_reasons`): a move is shown on its schedule
(``interval_s`` after the one before, within a trial), on a page that paints frames. A
completion whose moves are much closer than their schedule, that took much less than the
planned time, or whose page reported no frames at all, is refused (no completion code) and
flagged for staff; a slow or jittery browser passes (the bounds are half the schedule).
"""

from __future__ import annotations

from collections import defaultdict

SCHEDULE_SLACK = 0.5
"""A move may come this fraction of its interval early (a late frame, a resumed trial)."""
ARRIVAL_TOLERANCE_S = 2.0
"""Seconds a move may reach the server ahead of the bound: clock steps between web hosts
(NTP keeps them within milliseconds) and the commit of the session row."""


def earliest_offsets_s(plan) -> dict[tuple[int, int, int], float]:
    """The earliest time after the session's start each main move can be shown, in seconds.

    Parameters
    ----------
    plan : studies.selectors.PlanIndex
        The session's plan.

    Returns
    -------
    dict
        ``(instance, trial, move) -> seconds``: the practice moves' intervals, then, trial by
        trial in the order shown, one interval per move before it in its trial.
    """
    elapsed = max(len(plan.practice) - 1, 0) * plan.practice_interval_s
    offsets = {}
    for instance, (interval, trials) in enumerate(plan.instances):
        for trial, moves in enumerate(trials):
            for move in range(len(moves)):
                offsets[(instance, trial, move)] = elapsed + move * interval
            elapsed += max(len(moves) - 1, 0) * interval
    return offsets


def arrival_reasons(session, plan) -> list[str]:
    """Why ``session``'s moves reached the server faster than its plan lets them be shown
    (empty when they did not); see the module docstring.

    Parameters
    ----------
    session : studies.models.StudySession
    plan : studies.selectors.PlanIndex
        The session's plan (``studies.selectors.plan_index``).
    """
    from studies.models import MoveEvent

    offsets = earliest_offsets_s(plan)
    started = session.started_at
    early, worst = 0, 0.0
    rows = MoveEvent.objects.filter(session=session, phase=MoveEvent.Phase.MAIN).values_list(
        "instance", "trial", "move", "received_at"
    )
    for instance, trial, move, received in rows:
        bound = SCHEDULE_SLACK * offsets.get((instance, trial, move), 0.0)
        ahead = bound - (received - started).total_seconds()
        if ahead > ARRIVAL_TOLERANCE_S:
            early += 1
            worst = max(worst, ahead)
    if early:
        return [
            f"{early} moves reached the server before their schedule allowed (the earliest "
            f"{worst:.1f} s ahead of half the planned pace)"
        ]
    return []


def implausible_reasons(session) -> list[str]:
    """Why ``session``'s moves cannot have been watched (empty when they can)."""
    from studies.models import MoveEvent

    reasons = []
    if not session.frames:
        reasons.append("the page reported no animation frames")
    rows = MoveEvent.objects.filter(session=session, phase=MoveEvent.Phase.MAIN).values_list(
        "instance", "trial", "move", "interval_s", "onset_ms", "time_origin_ms"
    )
    trials: dict[tuple, list] = defaultdict(list)
    for instance, trial, move, interval_s, onset, origin in rows:
        trials[(instance, trial)].append((move, float(origin) + float(onset), float(interval_s)))
    fast, pairs, shown_s, planned_s = 0, 0, 0.0, 0.0
    for moves in trials.values():
        moves.sort()
        for (m0, t0, interval), (m1, t1, _) in zip(moves, moves[1:], strict=False):
            if m1 != m0 + 1:
                continue  # a gap (an interrupted trial): nothing to compare
            pairs += 1
            planned_s += interval
            shown_s += max(t1 - t0, 0.0) / 1000.0
            if (t1 - t0) < SCHEDULE_SLACK * interval * 1000.0:
                fast += 1
    if pairs and fast > pairs // 2:
        reasons.append(f"{fast} of {pairs} moves came faster than half their schedule")
    if planned_s and shown_s < SCHEDULE_SLACK * planned_s:
        reasons.append(
            f"the moves took {shown_s:.1f} s where their schedule takes {planned_s:.1f} s"
        )
    return reasons
