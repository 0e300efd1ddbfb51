"""The one place that registers every ErrP Lab game with Gymnasium.

``import games`` calls :func:`register_envs`, after which ``gym.make("errp/Maze-v0")`` works.
Time limits live here (``max_episode_steps``), not in the envs, as in Gymnasium's own
toy-text games.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from games import catch, maze, wobble


@dataclass(frozen=True)
class GameSpec:
    """How one game is registered with Gymnasium."""

    env_id: str
    """Its Gymnasium id, e.g. ``"errp/Maze-v0"``."""
    entry_point: str | Callable[..., gym.Env]
    """``"module:EnvClass"`` (or a callable that makes the env)."""
    max_episode_steps: int | None
    """Gymnasium's ``TimeLimit`` (None: the env ends its episodes itself)."""
    reward_threshold: float
    """The best return an episode can have, reached by always following the oracle."""
    agent_state_index: tuple[int, ...] | None = None
    """Which components of the symbolic state are the agent's position (did the agent
    move?); None: the whole state."""


GAME_SPECS: dict[str, GameSpec] = {
    "wobble": GameSpec(
        "errp/Wobble-v0",
        "games.wobble:WobbleEnv",
        wobble.MAX_EPISODE_STEPS,
        wobble.N_TARGETS * wobble.TARGET_REWARD,
        wobble.AGENT_STATE_INDEX,
    ),
    # Catch episodes last exactly n_eggs * 9 steps, so a TimeLimit would only ever fire at the
    # same step as termination; none is registered.
    "catch": GameSpec(
        "errp/Catch-v0",
        "games.catch:CatchEnv",
        None,
        catch.N_EGGS * catch.CATCH_REWARD,
        catch.AGENT_STATE_INDEX,
    ),
    "maze": GameSpec(
        "errp/Maze-v0",
        "games.maze:MazeEnv",
        maze.MAX_EPISODE_STEPS,
        maze.WIN_REWARD,
        maze.AGENT_STATE_INDEX,
    ),
}
"""Every game by the name its SAPs carry (``SAP.game``): the one table a new game joins."""

ENV_IDS: dict[str, str] = {game: spec.env_id for game, spec in GAME_SPECS.items()}
"""Gymnasium id of each game name (derived from :data:`GAME_SPECS`)."""
MAX_EPISODE_STEPS: dict[str, int | None] = {
    game: spec.max_episode_steps for game, spec in GAME_SPECS.items()
}
"""Time limit of each game (derived from :data:`GAME_SPECS`)."""


def register_game(name: str, spec: GameSpec) -> None:
    """Add a game (a plug-in, or a test's throwaway one) and register it with Gymnasium."""
    if name in GAME_SPECS:
        raise ValueError(f"a game {name!r} is registered already")
    GAME_SPECS[name] = spec
    ENV_IDS[name] = spec.env_id
    MAX_EPISODE_STEPS[name] = spec.max_episode_steps
    register_envs()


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
    for spec in GAME_SPECS.values():
        if spec.env_id in gym.registry:
            continue
        gym.register(
            id=spec.env_id,
            entry_point=spec.entry_point,
            max_episode_steps=spec.max_episode_steps,
            reward_threshold=spec.reward_threshold,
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
