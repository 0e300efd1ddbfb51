"""The three grid games of the paper (Wobble, Catch, Maze) as Gymnasium environments.

Importing this package registers ``errp/Wobble-v0``, ``errp/Catch-v0`` and ``errp/Maze-v0``::

    import gymnasium as gym
    import games

    env = gym.make("errp/Maze-v0", render_mode="rgb_array")
    obs, info = env.reset(seed=0)
    env.unwrapped.correct_actions()   # the oracle: frozenset of correct actions
    env.unwrapped.classify(1)         # "correct" | "commission" | "omission"

Besides the envs: :mod:`games.observed_agent` (the scripted agent of the recording
protocol), :mod:`games.mcts` (trajectories for ErrP labelling), :mod:`games.specs` (each
game's rules as JSON for the browser study) and :mod:`games.sap` (the state-action pair).
"""

from games.registration import ENV_IDS, MAX_EPISODE_STEPS, env_id, make, register_envs
from games.sap import GAMES, OUTCOMES, SAP

register_envs()

__all__ = [
    "ENV_IDS",
    "GAMES",
    "MAX_EPISODE_STEPS",
    "OUTCOMES",
    "SAP",
    "env_id",
    "make",
    "register_envs",
]
