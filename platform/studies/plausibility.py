"""Whether a session's stored moves could have been shown to a person: what a bot that posts
every planned move at once cannot fake without taking the study's real time.

A move is shown on its schedule (``interval_s`` after the one before, within a trial), on a
page that paints frames. A completion whose moves are much closer than their schedule, that
took much less than the planned time, or whose page reported no frames at all, is refused
(no completion code) and flagged for staff; a slow or jittery browser passes (the bounds are
half the schedule).
"""

from __future__ import annotations

from collections import defaultdict

SCHEDULE_SLACK = 0.5
"""A move may come this fraction of its interval early (a late frame, a resumed trial)."""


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
