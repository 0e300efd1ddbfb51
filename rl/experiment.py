"""One experiment: ``train(settings) -> Result``, the seeds of one method trained together.

A run is (settings, seed): its own env, BDQN agent, replay buffer, observer randomness and
shaping. :func:`train_runs` trains any list of runs that share the agent's network shapes
and hyperparameters (:meth:`rl.settings.Settings.batch_key`) in lockstep, each run a member
of one batched computation (:mod:`rl.networks`): each lockstep, every unfinished run takes
one environment step, then every run takes one gradient step on its own minibatch. A run's
numbers depend only on its own seed and settings, not on the runs it shares a batch with.

Metrics per run and episode (the paper's evaluation): the environment **return** (without
shaping), **success** (every round of the episode won: the maze target reached, every Catch egg
caught, every Wobble target reached), its
**steps**, the **success rate** (wins over the last 32 episodes, counting missing episodes
before the 32nd as losses) and the cumulative **queries** (labels asked of the observer).
The **complete episode** is the first episode (1-based) at which the success rate reaches
1; a run then stops (the paper: "training converges and terminates at complete episode"). A
run that has not completed after ``max_episodes`` is reported as not completed.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from games.sap import SAP
from rl.bdqn import BDQN
from rl.buffers import BatchedReplayBuffer
from rl.envs import make_env, rounds_to_win
from rl.feedback import FeedbackSource
from rl.methods import FULL_ACCESS_FRESH_EPOCHS, make_shaper, seed_streams
from rl.result import RESULT_FORMAT, Result, RunResult, write_episodes_csv
from rl.settings import Settings
from rl.shaping import Shaper

# Re-exported: what callers of rl.experiment have always found here (one definition each,
# in rl.result and rl.methods).
__all__ = [
    "FULL_ACCESS_FRESH_EPOCHS",
    "RESULT_FORMAT",
    "Result",
    "RunResult",
    "make_shaper",
    "seed_streams",
    "train",
    "train_runs",
    "write_episodes_csv",
]

logger = logging.getLogger(__name__)


ProgressFn = Callable[[int], None]


@dataclass
class _Run:
    settings: Settings
    seed: int
    env: Any
    shaper: Shaper
    result: RunResult
    rounds_needed: int
    rounds_won: int = 0
    wins: list[bool] = field(default_factory=list)
    episode: int = 0
    ep_return: float = 0.0
    ep_steps: int = 0
    steps_since_sample: int = 0
    done: bool = False
    started: float = 0.0


# --------------------------------------------------------------------------- training
def train_runs(
    specs: Sequence[tuple[Settings, int]],
    progress: ProgressFn | None = None,
    feedback: FeedbackSource | None = None,
) -> list[RunResult]:
    """Train runs ``(settings, seed)`` together; they must share ``Settings.batch_key()``.

    Parameters
    ----------
    specs : sequence of (Settings, int)
    progress : callable, optional
        Called with a number of episode units done: 1 per finished episode, plus the rest of
        a run's ``max_episodes`` budget when it completes early (so the total is the sum of
        ``max_episodes``).
    feedback : FeedbackSource, optional
        The observer of a single run (``len(specs) == 1``), instead of the one its settings
        describe: a live rig observer, who can watch one agent at a time.

    Returns
    -------
    results : list of RunResult, in the order of ``specs``
    """
    if not specs:
        return []
    keys = {s.batch_key() for s, _ in specs}
    if len(keys) != 1:
        raise ValueError("runs trained together must share the agent settings (batch_key)")
    if feedback is not None and len(specs) != 1:
        raise ValueError("an explicit feedback source observes one run, not a batch")
    if specs[0][0].protocol == "authors":
        from rl.authors_bdqn import train_runs_authors

        return train_runs_authors(specs, progress, feedback)
    torch.set_num_threads(1)
    base = specs[0][0]
    bdqn_settings = base.bdqn

    runs: list[_Run] = []
    obs_list = []
    for settings, seed in specs:
        started = time.perf_counter()
        env = make_env(settings)
        n_actions = int(env.action_space.n)
        shaper = make_shaper(settings, seed, n_actions, feedback)
        result = RunResult(seed=int(seed))
        result.queries_before_training = shaper.n_queries
        result.info = dict(shaper.info)
        streams = seed_streams(seed)
        obs, _ = env.reset(seed=int(streams["env"].generate_state(1)[0]))
        run = _Run(settings, int(seed), env, shaper, result, rounds_to_win(env))
        run.started = time.perf_counter() - started
        runs.append(run)
        obs_list.append(obs)

    n = len(runs)
    obs_shape = runs[0].env.observation_space.shape
    obs_dtype = runs[0].env.observation_space.dtype
    n_actions = int(runs[0].env.action_space.n)
    agent = BDQN(obs_shape, n_actions, bdqn_settings, [r.seed for r in runs])
    buffer = BatchedReplayBuffer(
        n,
        bdqn_settings.buffer_size,
        obs_shape,
        [np.random.default_rng(seed_streams(r.seed)["buffer"]) for r in runs],
        obs_dtype=obs_dtype,
    )
    for j, run in enumerate(runs):  # beta at replay time: the weight at episode 0
        buffer.aux_weight[j] = run.shaper.replay_weight(run.episode)
    obs = np.stack(obs_list)
    # Agent/buffer slot j holds run members[j]; finished runs are compacted away, which
    # leaves the other runs' computations exactly as they were (members never mix).
    members = list(range(n))
    active = np.ones(n, dtype=bool)  # per slot
    step_time = np.zeros(n)  # per run
    t = 0
    t0 = time.perf_counter()
    while active.any():
        tick = time.perf_counter()
        was_active = [members[j] for j in np.flatnonzero(active)]
        actions = agent.act(obs)
        to_resample = []
        for j in np.flatnonzero(active):
            run = runs[members[j]]
            u = run.env.unwrapped
            action = int(actions[j])
            if run.shaper.needs_sap:
                state = u.symbolic_state()
                outcome = u.classify(action)
                next_obs, r_env, terminated, truncated, step_info = run.env.step(action)
                sap = SAP(
                    run.settings.game,
                    run.episode,
                    run.ep_steps,
                    state,
                    action,
                    u.symbolic_state(),
                    outcome,
                )
                reward, aux = run.shaper.reward_parts(
                    sap, float(r_env), bool(terminated), run.episode
                )
            else:
                next_obs, r_env, terminated, truncated, step_info = run.env.step(action)
                reward, aux = float(r_env), 0.0
            run.rounds_won += bool(step_info.get("won", False))
            buffer.add(j, obs[j], action, reward, next_obs, bool(terminated), aux)
            run.ep_return += float(r_env)
            run.ep_steps += 1
            run.steps_since_sample += 1
            run.result.env_steps += 1
            if terminated or truncated:
                finished = _end_episode(run, progress)
                buffer.aux_weight[j] = run.shaper.replay_weight(run.episode)
                next_obs, _ = run.env.reset()
                to_resample.append(int(j))
                if finished:
                    active[j] = False
            elif run.steps_since_sample >= bdqn_settings.thompson_period:
                to_resample.append(int(j))
            obs[j] = next_obs
        if to_resample:
            agent.resample(to_resample)
            for j in to_resample:
                runs[members[j]].steps_since_sample = 0
        t += 1
        if t >= bdqn_settings.learning_starts:
            if t % bdqn_settings.train_frequency == 0:
                agent.train_step(buffer.sample(bdqn_settings.batch_size), active)
            if t % bdqn_settings.target_update_period == 0:
                agent.update_target()
            if t % bdqn_settings.posterior_update_period == 0:
                agent.update_posterior(buffer)
        n_done = int((~active).sum())
        if n_done and active.any() and n_done * 4 >= len(members):
            keep = [int(j) for j in np.flatnonzero(active)]
            agent.keep_members(keep)
            buffer.keep_members(keep)
            obs = np.ascontiguousarray(obs[keep])
            members = [members[j] for j in keep]
            active = np.ones(len(members), dtype=bool)
        # Each run active in this lockstep is charged an equal share of its time.
        step_time[was_active] += (time.perf_counter() - tick) / len(was_active)
    total = time.perf_counter() - t0
    logger.info("trained %d runs in %.1f s (%d locksteps)", n, total, t)
    out = []
    for i, run in enumerate(runs):
        run.result.queries = run.shaper.n_queries
        run.result.wall_time_s = run.started + float(step_time[i])
        if hasattr(run.shaper, "n_errp"):
            run.result.info["n_errp"] = run.shaper.n_errp
        if hasattr(run.shaper, "diagnostics"):
            run.result.info.update(run.shaper.diagnostics())
        run.env.close()
        out.append(run.result)
    return out


def _end_episode(run: _Run, progress: ProgressFn | None) -> bool:
    """Record a finished episode; True when the run is over (completed or capped)."""
    s = run.settings
    success = run.rounds_won >= run.rounds_needed
    run.rounds_won = 0
    run.wins.append(success)
    window = run.wins[-s.success_window :]
    rate = sum(window) / s.success_window
    res = run.result
    res.returns.append(run.ep_return)
    res.successes.append(bool(success))
    res.steps.append(run.ep_steps)
    res.success_rate.append(rate)
    res.queries_per_episode.append(run.shaper.n_queries)
    run.episode += 1
    run.ep_return = 0.0
    run.ep_steps = 0
    finished = False
    if rate >= 1.0 and res.complete_episode is None:
        res.complete_episode = run.episode
        finished = s.stop_at_complete
    if run.episode >= s.max_episodes:
        finished = True
    if progress is not None:
        progress(1 + (s.max_episodes - run.episode if finished else 0))
    return finished


def train(
    settings: Settings,
    progress: ProgressFn | None = None,
    *,
    feedback: FeedbackSource | None = None,
) -> Result:
    """Train every seed of ``settings`` (together, batched) and return the :class:`Result`.

    Callable from tests, the CLI and a Celery task alike: ``settings`` is JSON-able
    (:meth:`Settings.to_dict`), the result too (:meth:`Result.to_dict`). ``feedback``
    replaces the observer ``settings.feedback`` describes, for a single seed (a live rig).
    """
    logger.info("train %s: %s", settings.label, settings.to_json())
    started = time.perf_counter()
    runs = train_runs([(settings, seed) for seed in settings.seeds], progress, feedback)
    return Result(settings, runs, time.perf_counter() - started)
