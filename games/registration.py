"""The one place that registers every ErrP Lab game with Gymnasium.

``import games`` calls :func:`register_envs`, after which ``gym.make("errp/Maze-v0")`` works.
Time limits live here (``max_episode_steps``), not in the envs, as in Gymnasium's own
toy-text games.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from games import catch, maze, wobble

ENV_IDS: dict[str, str] = {
    "wobble": "errp/Wobble-v0",
    "catch": "errp/Catch-v0",
    "maze": "errp/Maze-v0",
}
"""Gymnasium id of each game name used in SAPs (``SAP.game``)."""

MAX_EPISODE_STEPS: dict[str, int | None] = {
    "wobble": wobble.MAX_EPISODE_STEPS,
    # Catch episodes last exactly n_eggs * 9 steps, so a TimeLimit would only ever fire at the
    # same step as termination; none is registered.
    "catch": None,
    "maze": maze.MAX_EPISODE_STEPS,
}

_ENTRY_POINTS: dict[str, str] = {
    "wobble": "games.wobble:WobbleEnv",
    "catch": "games.catch:CatchEnv",
    "maze": "games.maze:MazeEnv",
}

# The best return an episode can have, reached by always following the oracle.
_REWARD_THRESHOLDS: dict[str, float] = {
    "wobble": wobble.N_TARGETS * wobble.TARGET_REWARD,
    "catch": catch.N_EGGS * catch.CATCH_REWARD,
    "maze": maze.WIN_REWARD,
}


AUTHORS_MAZE_ID = "errp/AuthorsMaze-v0"
"""The authors' 8x8 RL testbed (:mod:`games.authors_maze`); its SAPs are ``"maze"`` SAPs. No
time limit: their episodes end by winning or by the total reward falling below -32."""


def register_envs() -> None:
    """Register ``errp/Wobble-v0``, ``errp/Catch-v0``, ``errp/Maze-v0`` and the authors'
    ``errp/AuthorsMaze-v0`` (idempotent)."""
    if AUTHORS_MAZE_ID not in gym.registry:
        gym.register(
            id=AUTHORS_MAZE_ID,
            entry_point="games.authors_maze:AuthorsMazeEnv",
            max_episode_steps=None,
            reward_threshold=1.0,
        )
    for game, env_id in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=_ENTRY_POINTS[game],
            max_episode_steps=MAX_EPISODE_STEPS[game],
            reward_threshold=_REWARD_THRESHOLDS[game],
        )


def env_id(game: str) -> str:
    """The Gymnasium id of ``game`` (``"wobble"``, ``"catch"`` or ``"maze"``).

    Raises
    ------
    ValueError
        For an unknown game name.
    """
    try:
        return ENV_IDS[game]
    except KeyError:
        raise ValueError(f"unknown game {game!r}; expected one of {tuple(ENV_IDS)}") from None


def make(game: str, **kwargs: Any) -> gym.Env:
    """``gym.make`` by game name, e.g. ``make("maze", render_mode="rgb_array")``.

    Parameters
    ----------
    game : str
        ``"wobble"``, ``"catch"`` or ``"maze"``.
    **kwargs
        Passed to :func:`gymnasium.make` (``render_mode``, ``max_episode_steps``, env
        arguments such as ``shaped=True``).
    """
    register_envs()
    return gym.make(env_id(game), **kwargs)
