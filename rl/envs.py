"""The games as the agent sees them: observation wrappers and the env factory.

Every game's native observation is a ``MultiDiscrete`` vector of small integers (maze
``(row, col)``, catch ``(egg_row, egg_col, cart_col)``, wobble ``(cursor, target)``). The
agent gets one of three encodings, each a Gymnasium ``ObservationWrapper``:

- :class:`OneHotObservation` -- each component one-hot, concatenated (maze: 10 + 10 = 20);
- :class:`NormalisedObservation` -- each component divided by ``n - 1`` (values in [0, 1]);
- :class:`PixelObservation` -- the rendered ``rgb_array`` frame (via Gymnasium's
  ``AddRenderObservation``), channels first, ``uint8``.

The reward models of :mod:`rl.shaping` always work on the symbolic state of a SAP, one-hot
encoded by :func:`one_hot_states`, whatever the agent observes.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import games
from games.authors_maze import AUTHORS_DEFAULT_START
from games.registration import AUTHORS_MAZE_ID
from rl.settings import Settings


def one_hot_states(states: np.ndarray, nvec: np.ndarray) -> np.ndarray:
    """One-hot encode symbolic states.

    Parameters
    ----------
    states : ndarray of int, shape (N, k)
    nvec : ndarray of int, shape (k,)
        Size of each component (the ``MultiDiscrete`` ``nvec``).

    Returns
    -------
    encoded : ndarray of float32, shape (N, sum(nvec))
    """
    states = np.asarray(states, dtype=np.int64).reshape(-1, len(nvec))
    offsets = np.concatenate([[0], np.cumsum(nvec)[:-1]]).astype(np.int64)
    out = np.zeros((states.shape[0], int(np.sum(nvec))), dtype=np.float32)
    rows = np.arange(states.shape[0])[:, None]
    out[rows, states + offsets[None, :]] = 1.0
    return out


class OneHotObservation(gym.ObservationWrapper):
    """``MultiDiscrete(nvec)`` -> concatenated one-hot ``Box(0, 1, (sum(nvec),), float32)``."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.MultiDiscrete):
            raise TypeError(f"OneHotObservation needs a MultiDiscrete space, got {space}")
        self.nvec = np.asarray(space.nvec, dtype=np.int64).reshape(-1)
        self._offsets = np.concatenate([[0], np.cumsum(self.nvec)[:-1]]).astype(np.int64)
        self.observation_space = spaces.Box(0.0, 1.0, (int(self.nvec.sum()),), np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        out = np.zeros(self.observation_space.shape, dtype=np.float32)
        out[np.asarray(observation, dtype=np.int64).reshape(-1) + self._offsets] = 1.0
        return out


class JointOneHotObservation(gym.ObservationWrapper):
    """``MultiDiscrete(nvec)`` -> one-hot of the whole state, ``Box(0, 1, (prod(nvec),))``
    (maze: one of 100 cells; catch 1000; wobble 400): a tabular input, with no similarity
    between states that share a row or a column."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.MultiDiscrete):
            raise TypeError(f"JointOneHotObservation needs a MultiDiscrete space, got {space}")
        self.nvec = np.asarray(space.nvec, dtype=np.int64).reshape(-1)
        self._strides = np.concatenate([np.cumprod(self.nvec[::-1])[::-1][1:], [1]]).astype(
            np.int64
        )
        self.observation_space = spaces.Box(0.0, 1.0, (int(np.prod(self.nvec)),), np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        out = np.zeros(self.observation_space.shape, dtype=np.float32)
        out[int(np.dot(np.asarray(observation, dtype=np.int64).reshape(-1), self._strides))] = 1.0
        return out


class NormalisedObservation(gym.ObservationWrapper):
    """``MultiDiscrete(nvec)`` -> ``Box(0, 1, (k,), float32)``, each component / (n - 1)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.MultiDiscrete):
            raise TypeError(f"NormalisedObservation needs a MultiDiscrete space, got {space}")
        self.nvec = np.asarray(space.nvec, dtype=np.int64).reshape(-1)
        self._scale = 1.0 / np.maximum(self.nvec - 1, 1).astype(np.float32)
        self.observation_space = spaces.Box(0.0, 1.0, (len(self.nvec),), np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(observation, dtype=np.float32).reshape(-1) * self._scale


class PixelObservation(gym.ObservationWrapper):
    """The rendered frame as the observation, ``(3, H, W)`` ``uint8`` (channels first).

    The env must have been made with ``render_mode="rgb_array"``; the frame comes from
    :class:`gymnasium.wrappers.AddRenderObservation` (``render_only=True``).
    """

    def __init__(self, env: gym.Env) -> None:
        if env.render_mode != "rgb_array":
            raise ValueError("PixelObservation needs an env made with render_mode='rgb_array'")
        env = gym.wrappers.AddRenderObservation(env, render_only=True)
        super().__init__(env)
        h, w, c = env.observation_space.shape
        self.observation_space = spaces.Box(0, 255, (c, h, w), np.uint8)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.transpose(observation, (2, 0, 1)))


def make_env(settings: Settings) -> gym.Env:
    """The game of ``settings`` with its step limit and the agent's observation encoding.

    The authors' protocol plays their testbed with its own observation (the 64-cell canvas)."""
    if settings.protocol == "authors":
        return gym.make(AUTHORS_MAZE_ID)
    kwargs: dict[str, Any] = dict(settings.env_kwargs)
    if settings.max_episode_steps is not None:
        kwargs["max_episode_steps"] = settings.max_episode_steps
    if settings.observation == "pixels":
        env = games.make(
            settings.game, render_mode="rgb_array", cell_px=settings.pixel_cell_px, **kwargs
        )
        return PixelObservation(env)
    env = games.make(settings.game, **kwargs)
    if settings.observation == "normalised":
        return NormalisedObservation(env)
    if settings.observation == "onehot_joint":
        return JointOneHotObservation(env)
    return OneHotObservation(env)


def make_symbolic_env(settings: Settings) -> gym.Env:
    """The game of ``settings`` with its native symbolic observations (for MCTS and D_R)."""
    if settings.protocol == "authors":
        return gym.make(AUTHORS_MAZE_ID, observation="cell")
    kwargs: dict[str, Any] = dict(settings.env_kwargs)
    if settings.max_episode_steps is not None:
        kwargs["max_episode_steps"] = settings.max_episode_steps
    return games.make(settings.game, **kwargs)


def make_mcts_env(settings: Settings) -> gym.Env:
    """The env MCTS plays to generate the labelled trajectories: the symbolic env, on the
    authors' protocol from ``Qmaze``'s default start (0, 0) (the paper's trajectories start
    where the game does; their training episodes start anywhere)."""
    if settings.protocol == "authors":
        return gym.make(AUTHORS_MAZE_ID, observation="cell", start=AUTHORS_DEFAULT_START)
    return make_symbolic_env(settings)


def state_nvec(settings: Settings) -> np.ndarray:
    """``nvec`` of the game's symbolic observation space."""
    env = make_symbolic_env(settings)
    try:
        return np.asarray(env.observation_space.nvec, dtype=np.int64).reshape(-1)
    finally:
        env.close()


def rounds_to_win(env: gym.Env) -> int:
    """Rounds an episode must win to be a success (``info["won"]`` of the rounds): maze 1
    (the target), catch every egg, wobble every target. Independent of the reward, so a
    shaped reward does not change what success means."""
    u = env.unwrapped
    if u.game == "catch":
        return int(u.n_eggs)
    if u.game == "wobble":
        return int(u.n_targets)
    return 1
