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

import csv
import dataclasses
import json
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from games.sap import SAP
from rl.bdqn import BDQN
from rl.buffers import BatchedReplayBuffer
from rl.envs import make_env, rounds_to_win, state_nvec
from rl.feedback import FeedbackSource, make_feedback
from rl.settings import TRAJECTORY_METHODS, Settings
from rl.shaping import (
    FullAccessShaper,
    NoShaping,
    RewardModelShaper,
    Shaper,
    SimpleModel,
    fit_robust,
    labelled_trajectories,
    random_transitions,
    terminal_states,
)
from rl.survival import complete_episode_summary

logger = logging.getLogger(__name__)

RESULT_FORMAT = "errp-rl-result/v1"
FULL_ACCESS_FRESH_EPOCHS = 16
"""Full access with a simulated subject: fresh EEG epochs per distinct pair before its
decoded labels are re-drawn (see :class:`rl.feedback.SimulatedSubjectFeedback`)."""

ProgressFn = Callable[[int], None]


# --------------------------------------------------------------------------- results
@dataclass
class RunResult:
    """What one seed of one experiment measured.

    Attributes
    ----------
    seed : int
    returns, successes, steps, success_rate, queries : list
        Per episode: environment return, success (bool), steps, success rate after it,
        cumulative queries after it (before-training queries included).
    complete_episode : int or None
        First episode (1-based) with success rate 1; None when the run did not complete.
    queries : int
        Every label asked of the observer (trajectory labels + queries during training).
    queries_before_training : int
        Labels of the trajectories given before training (trajectory methods).
    env_steps : int
    wall_time_s : float
        Wall time of this run's share (labelling + reward fitting + its training steps).
    info : dict
        Method details: label accuracy, reward model losses, MCTS attempts, ...
    """

    seed: int
    returns: list[float] = field(default_factory=list)
    successes: list[bool] = field(default_factory=list)
    steps: list[int] = field(default_factory=list)
    success_rate: list[float] = field(default_factory=list)
    queries_per_episode: list[int] = field(default_factory=list)
    complete_episode: int | None = None
    queries: int = 0
    queries_before_training: int = 0
    env_steps: int = 0
    wall_time_s: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def completed(self) -> bool:
        return self.complete_episode is not None

    @property
    def n_episodes(self) -> int:
        return len(self.returns)

    @property
    def first_win_episode(self) -> int | None:
        """First episode (1-based) that was a success; None if none was."""
        return next((e + 1 for e, won in enumerate(self.successes) if won), None)

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data["completed"] = self.completed
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunResult:
        data = {k: v for k, v in data.items() if k != "completed"}
        return cls(**data)


def _stats(values: Sequence[float]) -> dict[str, float | None]:
    if not values:
        return {"mean": None, "std": None}
    arr = np.asarray(values, dtype=float)
    return {"mean": float(arr.mean()), "std": float(arr.std())}


@dataclass
class Result:
    """The runs of one :class:`~rl.settings.Settings` (one per seed) and their summary."""

    settings: Settings
    runs: list[RunResult]
    wall_time_s: float = 0.0

    def summary(self) -> dict[str, Any]:
        """The complete episode as survival data, and means over seeds (``ddof=0``).

        ``complete_episode``: ``median`` is the Kaplan-Meier median (runs not complete by the
        cap are censored there, :mod:`rl.survival`), ``median_low`` / ``median_high`` its
        bootstrap 95 % interval (None: beyond the cap); ``mean`` / ``std`` count censored runs
        at the cap (a lower bound, flagged by ``n_censored``). ``completion_rate``: share of
        runs complete within the cap. ``complete_episode_completed`` averages the completed
        runs only. ``first_win_episode``: the first won episode (runs that never won count
        at the cap).
        """
        cap = self.settings.max_episodes
        complete = [r.complete_episode if r.completed else cap for r in self.runs]
        done = [r.complete_episode for r in self.runs if r.completed]
        survival = complete_episode_summary([r.complete_episode for r in self.runs], cap)
        first_wins = [r.first_win_episode or cap for r in self.runs]
        return {
            "label": self.settings.label,
            "protocol": self.settings.protocol,
            "feedback": self.settings.feedback.label,
            "n_runs": len(self.runs),
            "n_completed": len(done),
            "n_censored": len(self.runs) - len(done),
            "cap": cap,
            "completion_rate": survival["completion_rate"],
            "complete_episode": {
                **_stats(complete),
                "median": survival["median"],
                "median_low": survival["median_low"],
                "median_high": survival["median_high"],
            },
            "complete_episode_completed": _stats(done),
            "first_win_episode": {
                **_stats(first_wins),
                "median": float(np.median(first_wins)) if first_wins else None,
            },
            "queries": _stats([r.queries for r in self.runs]),
            "queries_before_training": _stats([r.queries_before_training for r in self.runs]),
            "env_steps": _stats([r.env_steps for r in self.runs]),
            "final_success_rate": _stats(
                [r.success_rate[-1] if r.success_rate else 0.0 for r in self.runs]
            ),
            "wall_time_s": self.wall_time_s,
        }

    def curves(self, length: int | None = None) -> dict[str, np.ndarray]:
        """Success-rate curves (n_runs, length); a run that stopped at its complete
        episode keeps its final success rate (1) afterwards, a censored run its last value."""
        length = length or max((r.n_episodes for r in self.runs), default=0)
        out = np.zeros((len(self.runs), length))
        for i, r in enumerate(self.runs):
            sr = np.asarray(r.success_rate[:length], dtype=float)
            out[i, : len(sr)] = sr
            if len(sr) < length:
                out[i, len(sr) :] = sr[-1] if len(sr) else 0.0
        return {"success_rate": out}

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": RESULT_FORMAT,
            "settings": self.settings.to_dict(),
            "summary": self.summary(),
            "runs": [r.to_dict() for r in self.runs],
            "wall_time_s": self.wall_time_s,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Result:
        if data.get("format") != RESULT_FORMAT:
            raise ValueError(f"not an RL result (format={data.get('format')!r})")
        return cls(
            Settings.from_dict(data["settings"]),
            [RunResult.from_dict(r) for r in data["runs"]],
            float(data.get("wall_time_s", 0.0)),
        )

    def write(self, out_dir: str | Path) -> Path:
        """Write ``settings.json``, ``result.json`` (summary + every run) and
        ``episodes.csv`` (one row per seed and episode) into ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "settings.json").write_text(self.settings.to_json())
        (out / "result.json").write_text(json.dumps(self.to_dict()))
        write_episodes_csv(self.runs, out / "episodes.csv", self.settings.label)
        return out


def write_episodes_csv(runs: Sequence[RunResult], path: Path, label: str) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            ["method", "seed", "episode", "return", "success", "steps", "success_rate", "queries"]
        )
        for r in runs:
            for e in range(r.n_episodes):
                writer.writerow(
                    [
                        label,
                        r.seed,
                        e + 1,
                        f"{r.returns[e]:.6g}",
                        int(r.successes[e]),
                        r.steps[e],
                        f"{r.success_rate[e]:.6g}",
                        r.queries_per_episode[e],
                    ]
                )


# --------------------------------------------------------------------------- set-up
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


def seed_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    names = ("env", "buffer", "feedback", "labels", "random_transitions", "reward_model", "simple")
    return dict(
        zip(names, np.random.SeedSequence([int(seed), 20210]).spawn(len(names)), strict=True)
    )


AUTHORS_ERRP_REWARD = -0.75
"""Full access on the authors' protocol: the reward of a step whose label is an ErrP (their
``reward = -0.75``, the value of their invalid move)."""


_NO_RANDOM_TRANSITIONS = (
    np.zeros((0, 2), np.int64),
    np.zeros(0, np.int64),
    np.zeros((0, 2), np.int64),
    np.zeros(0, np.float32),
)


def _gamma(settings: Settings) -> float:
    """The agent's discount under the settings' protocol (r_a and J2 use it)."""
    return settings.authors.gamma if settings.protocol == "authors" else settings.bdqn.gamma


def make_shaper(
    settings: Settings, seed: int, n_actions: int, feedback: FeedbackSource | None = None
) -> Shaper:
    """The shaping of ``settings.method`` for one seed (labelling and reward fitting
    included, for the trajectory methods).

    ``feedback``, when given, is the observer instead of the one ``settings.feedback``
    describes (a live rig source: :mod:`rig.live_train`)."""
    streams = seed_streams(seed)
    method = settings.method
    if method == "no_feedback":
        return NoShaping()
    fresh = FULL_ACCESS_FRESH_EPOCHS if method == "full_access" else None
    if feedback is None:
        feedback = make_feedback(
            settings.feedback,
            np.random.default_rng(streams["feedback"]),
            fresh_epochs_per_pair=fresh,
        )
    if method == "full_access":
        if settings.protocol == "authors":
            return FullAccessShaper(
                feedback,
                settings.shaping.full_access_penalty,
                replace_with=AUTHORS_ERRP_REWARD,
                label_terminal=settings.shaping.full_access_terminal,
            )
        return FullAccessShaper(feedback, settings.shaping.full_access_penalty)
    assert method in TRAJECTORY_METHODS
    data = labelled_trajectories(settings, seed, feedback, streams["labels"])
    nvec = state_nvec(settings)
    model_seed = int(streams["reward_model"].generate_state(1)[0])
    info: dict[str, Any] = {
        "n_trajectories": len(data.trajectories),
        "n_labelled": data.n_saps,
        "label_accuracy": data.label_accuracy(),
        "mcts_attempted": data.n_attempted,
    }
    if method == "simple":
        model = SimpleModel(nvec, n_actions, settings.shaping, model_seed).fit(
            data, np.random.default_rng(streams["simple"])
        )
        info.update(model.info)
        shaper: Shaper = RewardModelShaper(model.aux_reward, settings.shaping, True, feedback)
    elif method == "advantage":
        robust = fit_robust(
            data,
            _NO_RANDOM_TRANSITIONS,  # t cancels in the advantage: J2 is not fitted
            nvec,
            n_actions,
            settings.shaping,
            _gamma(settings),
            model_seed,
            use_baseline=False,
            terminal=terminal_states(settings),
        )
        info.update(robust.info)
        shaper = RewardModelShaper(robust.advantage_reward, settings.shaping, True, feedback)
    else:
        d_r = random_transitions(
            settings,
            settings.shaping.n_random_transitions,
            np.random.default_rng(streams["random_transitions"]),
        )
        robust = fit_robust(
            data,
            d_r,
            nvec,
            n_actions,
            settings.shaping,
            _gamma(settings),
            model_seed,
            use_baseline=method != "no_baseline",
            terminal=terminal_states(settings),
        )
        info.update(robust.info)
        shaper = RewardModelShaper(
            robust.aux_reward, settings.shaping, method != "no_beta", feedback
        )
    shaper.info = info
    return shaper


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
                reward = run.shaper.reward(sap, float(r_env), bool(terminated), run.episode)
            else:
                next_obs, r_env, terminated, truncated, step_info = run.env.step(action)
                reward = float(r_env)
            run.rounds_won += bool(step_info.get("won", False))
            buffer.add(j, obs[j], action, reward, next_obs, bool(terminated))
            run.ep_return += float(r_env)
            run.ep_steps += 1
            run.steps_since_sample += 1
            run.result.env_steps += 1
            if terminated or truncated:
                finished = _end_episode(run, progress)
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


def train_json(
    settings: dict[str, Any],
    out_dir: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """JSON in, JSON out: what a Celery task calls.

    Parameters
    ----------
    settings : dict
        :meth:`Settings.to_dict` output (unknown keys are refused).
    out_dir : path, optional
        Where to write ``settings.json``, ``result.json`` and ``episodes.csv``.
    progress : callable, optional
        ``progress(done, total)`` in episode units (total = seeds x max_episodes).

    Returns
    -------
    result : dict
        :meth:`Result.to_dict`.
    """
    parsed = Settings.from_dict(settings)
    total = parsed.max_episodes * len(parsed.seeds)
    done = 0

    def advance(units: int) -> None:
        nonlocal done
        done += units
        if progress is not None:
            progress(done, total)

    result = train(parsed, advance)
    if out_dir is not None:
        result.write(out_dir)
    return result.to_dict()
