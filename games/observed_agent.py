"""The scripted "observed agent" of the open-loop recording protocol.

In the paper's recording sessions a person silently watches an agent that takes the optimal
action with probability 0.8 and otherwise a uniformly random wrong action, one action every
1.5 s after a 10 s pause. :class:`ObservedAgent` is that agent; :func:`observation_session`
gives the whole SAP sequence with onsets, and :func:`iter_observation` the same live, one
action at a time, for a rig that shows the game.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Iterator

import gymnasium as gym
import numpy as np

from games.registration import ENV_IDS, make
from games.sap import SAP

P_ERR = 0.2
"""Probability of a wrong action in the recording protocol."""
ACTION_INTERVAL_S = 1.5
"""Seconds between two actions."""
TRANSITION_S = 0.1
"""Seconds the display spends on the move animation of one action."""
INITIAL_PAUSE_S = 10.0
"""Seconds before the first action."""


class ObservedAgent:
    """An agent that errs on purpose with probability ``p_err``.

    Each action is drawn uniformly among the oracle's correct actions with probability
    ``1 - p_err``, otherwise uniformly among the wrong ones (every action not in
    ``correct_actions()``). Where one of the two sets is empty the other is used.

    Parameters
    ----------
    p_err : float
        Probability of a wrong action, in [0, 1].
    rng : numpy.random.Generator or None
        Source of all randomness; ``None`` draws fresh OS entropy (not reproducible).
    """

    def __init__(self, p_err: float = P_ERR, rng: np.random.Generator | None = None) -> None:
        if not 0.0 <= float(p_err) <= 1.0:
            raise ValueError(f"p_err must be in [0, 1], got {p_err}")
        self.p_err = float(p_err)
        self.rng = rng if rng is not None else np.random.default_rng()

    def act(self, env: gym.Env) -> int:
        """Choose the next action in the env's current state (the env is not changed).

        Parameters
        ----------
        env : gymnasium.Env
            One of the ErrP Lab games, wrapped or not.

        Returns
        -------
        action : int
        """
        game = env.unwrapped
        correct = game.correct_actions()
        n_actions = int(game.action_space.n)
        # One uniform draw per action, always, so that the random stream (and hence a seeded
        # session) does not depend on which branch earlier actions took.
        wants_error = self.rng.random() < self.p_err
        wrong = [a for a in range(n_actions) if a not in correct]
        pool = wrong if (wants_error and wrong) or not correct else sorted(correct)
        return int(pool[int(self.rng.integers(len(pool)))])


def _seeds(seed: int | None) -> tuple[int, np.random.Generator]:
    # Independent streams for the game (eggs, targets) and for the agent's choices.
    env_seq, agent_seq = np.random.SeedSequence(seed).spawn(2)
    return int(env_seq.generate_state(1)[0]), np.random.default_rng(agent_seq)


def iter_observation(
    game: str | None,
    *,
    p_err: float = P_ERR,
    seed: int | None = None,
    env: gym.Env | None = None,
) -> Iterator[tuple[SAP, gym.Env]]:
    """Play forever, yielding each action as a SAP together with the env after it.

    The env is yielded *after* the step, so a display can render the result of the action
    (``env.render()``, ``env.unwrapped.bumped`` for the blink) before asking for the next
    one. When an episode ends the env is reset at the next iteration and ``episode``
    increments. Onsets are left ``None``: the caller knows when it showed the action.

    Parameters
    ----------
    game : str or None
        ``"wobble"``, ``"catch"`` or ``"maze"``; may be ``None`` when ``env`` is given.
    p_err : float
        Probability of a wrong action.
    seed : int or None
        Seeds both the env (via ``reset(seed=...)``) and the agent, from independent
        streams.
    env : gymnasium.Env or None
        An env to play in (e.g. made with ``render_mode="rgb_array"``); by default
        ``games.make(game)``.

    Yields
    ------
    sap : SAP
        The action, with the oracle's outcome judged before the step.
    env : gymnasium.Env
        The env, in the state after the action.
    """
    if env is None:
        if game is None:
            raise ValueError("give a game name or an env")
        env = make(game)
    elif game is not None and env.unwrapped.game != game:
        raise ValueError(f"env plays {env.unwrapped.game!r}, not {game!r}")
    game = env.unwrapped.game
    if game not in ENV_IDS:
        raise ValueError(f"unknown game {game!r}")
    env_seed, rng = _seeds(seed)
    agent = ObservedAgent(p_err=p_err, rng=rng)
    unwrapped = env.unwrapped

    env.reset(seed=env_seed)
    for episode in itertools.count():
        for step in itertools.count():
            state = unwrapped.symbolic_state()
            action = agent.act(env)
            outcome = unwrapped.classify(action)
            _, _, terminated, truncated, _ = env.step(action)
            sap = SAP(
                game=game,
                episode=episode,
                step=step,
                state=state,
                action=action,
                next_state=unwrapped.symbolic_state(),
                outcome=outcome,
            )
            yield sap, env
            if terminated or truncated:
                env.reset()
                break


def observation_session(
    game: str,
    *,
    n_actions: int,
    p_err: float = P_ERR,
    interval: float = ACTION_INTERVAL_S,
    pause: float = INITIAL_PAUSE_S,
    seed: int | None = None,
) -> list[SAP]:
    """The SAP sequence an observer would see, onset = pause + i*interval seconds; when an
    episode ends (terminated or truncated) the env is reset and episode increments.

    Parameters
    ----------
    game : str
        ``"wobble"``, ``"catch"`` or ``"maze"``.
    n_actions : int
        Number of actions (SAPs) in the session.
    p_err : float
        Probability of a wrong action (0.2 in the paper's protocol).
    interval : float
        Seconds between two actions (1.5 s in the paper).
    pause : float
        Seconds before the first action (10 s in the paper).
    seed : int or None
        Makes the session reproducible.

    Returns
    -------
    saps : list of SAP, length n_actions
        With ``onset`` set, in seconds from the start of the session.
    """
    if int(n_actions) < 0:
        raise ValueError(f"n_actions must be >= 0, got {n_actions}")
    if not float(interval) > 0.0 or float(pause) < 0.0:
        raise ValueError(f"need interval > 0 and pause >= 0, got {interval} and {pause}")
    env = make(game)
    try:
        actions = itertools.islice(
            iter_observation(game, p_err=p_err, seed=seed, env=env), n_actions
        )
        return [
            dataclasses.replace(sap, onset=float(pause) + index * float(interval))
            for index, (sap, _) in enumerate(actions)
        ]
    finally:
        env.close()
