"""The open-loop recording protocol on a live session (``errp rig observe``).

A fixation cross for ``pause`` seconds, then the observed agent of the recording protocol
(:func:`games.observed_agent.iter_observation`: optimal with probability ``1 - p_err``, else a
uniformly random wrong action) takes one action every ``interval`` seconds, each shown with
:meth:`rig.session.ObservationSession.show` (frame + markers at the flip).
"""

from __future__ import annotations

import itertools
import logging
import sys
from dataclasses import dataclass

from games.observed_agent import ACTION_INTERVAL_S, INITIAL_PAUSE_S, P_ERR, iter_observation
from rig.session import ObservationSession

__all__ = ["ObservationResult", "run_observation"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ObservationResult:
    """What :func:`run_observation` did."""

    n_shown: int
    """SAPs shown."""
    stopped_by_observer: bool
    """The observer pressed Esc / Q or closed the window."""
    schedule_lateness: tuple[float, ...]
    """``onset - scheduled time`` of every SAP, s."""


def run_observation(
    session: ObservationSession,
    *,
    n_actions: int | None,
    duration: float | None = None,
    interval: float = ACTION_INTERVAL_S,
    pause: float = INITIAL_PAUSE_S,
    p_err: float = P_ERR,
    seed: int | None = None,
    progress: bool = True,
) -> ObservationResult:
    """Run the protocol on a started session (the caller closes it).

    Parameters
    ----------
    session : ObservationSession
        Started.
    n_actions : int or None
        Stop after this many actions (None: only ``duration`` or the observer stops it).
    duration : float or None
        Stop after this many seconds of actions.
    interval : float
        Seconds between two actions (1.5 in the paper).
    pause : float
        Seconds of fixation before the first action (10 in the paper).
    p_err : float
        Probability of a wrong action (0.2 in the paper).
    seed : int or None
        Seeds the game and the agent.
    progress : bool
        A progress bar on stderr.

    Returns
    -------
    ObservationResult
    """
    from tqdm import tqdm

    if n_actions is None and duration is None:
        total = None
    elif n_actions is None:
        total = int(duration // interval) + 1
    else:
        total = (
            int(n_actions)
            if duration is None
            else min(int(n_actions), int(duration // interval) + 1)
        )
    t0 = session.fixation("Relax and watch the agent. The game starts in a moment.") + pause
    if not session.wait_until(t0):
        return ObservationResult(0, True, ())
    lateness = []
    stopped = False
    bar = tqdm(total=total, unit="action", desc="observe", file=sys.stderr, disable=not progress)
    actions = iter_observation(session.game, p_err=p_err, seed=seed, env=None)
    for index in itertools.count() if total is None else range(total):
        sap, _ = next(actions)
        scheduled = t0 + index * interval
        if not session.wait_until(scheduled):
            stopped = True
            break
        onset = session.show(sap)
        lateness.append(onset - scheduled)
        bar.update(1)
        if sap.is_error:
            bar.set_postfix_str(f"ep {sap.episode} step {sap.step} {sap.outcome}", refresh=False)
    bar.close()
    if lateness:
        logger.info(
            "%d actions shown; onset - schedule: max %.1f ms", len(lateness), 1e3 * max(lateness)
        )
    return ObservationResult(len(lateness), stopped, tuple(lateness))
