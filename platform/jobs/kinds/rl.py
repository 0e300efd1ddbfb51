"""Kinds ``rl`` and ``rl_run``: an RL experiment fans out into parts of batched runs.

``rl`` settings: ``{"experiments": [rl.settings.Settings as JSON, ...], "parts": 8}``. Its
plan is :func:`rl.sweep.plan_chunks` (the same chunks ``errp rl`` trains in its processes);
each ``rl_run`` part trains its runs in one batched computation
(:func:`rl.experiment.train_runs`); the gather rebuilds each experiment's
:class:`rl.experiment.Result` (:meth:`~rl.experiment.Result.gather`).
"""

from __future__ import annotations

import tempfile

from jobs.broker import RL_QUEUE
from jobs.kinds.base import (
    FinishedPart,
    GatherContext,
    JobKind,
    Part,
    RunContext,
    Setting,
    SettingsError,
)
from jobs.kinds.fields import (
    bool_field,
    check_typed,
    dataclass_settings,
    int_field,
    reject_unknown,
)
from jobs.results import RlResult

RL_CHUNKS = 8
"""Default number of parts an RL experiment is split into (``settings.parts``): enough to
keep several workers busy. Each part trains its runs in one batched computation, and a batch
of many runs costs little more per step than a batch of few, so fewer parts are faster on one
worker and more parts on many (benchmarks/bench_rl_sweep.py)."""


RL_BOUNDS: dict[str, tuple[float, float]] = {
    # the run
    "n_trajectories": (1, 200),
    "max_episodes": (1, 5000),
    "success_window": (1, 1000),
    "max_episode_steps": (1, 10_000),
    "pixel_cell_px": (1, 16),
    "seeds": (0, 2**31 - 1),
    # the observer
    "feedback.accuracy": (0.0, 1.0),
    "feedback.cohort_size": (1, 50),
    "feedback.cohort_seed": (0, 2**31 - 1),
    "feedback.decoder_actions": (20, 5000),
    "feedback.decoder_seed": (0, 2**31 - 1),
    # the shaping's reward models and trajectories
    "shaping.mcts_max_trajectories": (1, 100_000),
    "shaping.mcts_pool": (1, 1000),
    "shaping.hidden": (1, 1024),
    "shaping.epochs": (1, 10_000),
    "shaping.n_random_transitions": (0, 100_000),
    "shaping.simple_heads": (1, 50),
    # the errp-lab agent
    "bdqn.hidden": (1, 1024),
    "bdqn.batch_size": (1, 4096),
    "bdqn.buffer_size": (1, 1_000_000),
    "bdqn.learning_starts": (0, 1_000_000),
    "bdqn.train_frequency": (1, 10_000),
    "bdqn.target_update_period": (1, 1_000_000),
    "bdqn.posterior_update_period": (1, 1_000_000),
    "bdqn.thompson_period": (1, 1_000_000),
    "bdqn.conv_channels": (1, 256),
    "bdqn.learning_rate": (1e-8, 1.0),
    # the authors' agent
    "authors.hidden": (1, 1024),
    "authors.n_features": (1, 1024),
    "authors.replay_size": (1, 1_000_000),
    "authors.posterior_batch": (1, 100_000),
    "authors.fit_samples": (1, 1_000_000),
    "authors.fit_epochs": (1, 1000),
    "authors.fit_batch": (1, 100_000),
    "authors.fit_min_memory": (0, 1_000_000),
    "authors.learning_rate": (1e-8, 1.0),
}
"""What a platform job may ask of :class:`rl.settings.Settings`: each integer field's range
(a list field: each item's), and numbers narrower than the default (within 1e6). Larger work
is for ``errp rl`` on a machine of one's own."""
RL_LENGTHS = {
    "seeds": 100,
    "bdqn.hidden": 8,
    "shaping.hidden": 8,
    "authors.hidden": 8,
    "bdqn.conv_channels": 6,
    "env_kwargs": 20_000,
}
"""Most items of each list field (``env_kwargs``: characters of its JSON)."""
MAX_EXPERIMENTS = 64
MAX_RUNS = 1000
"""Most runs (seeds summed over the experiments) of one RL job."""


def rl_settings_field(data, where: str) -> dict:
    """One :class:`rl.settings.Settings` as given (JSON) -> clean JSON, with the platform's
    bounds (:data:`RL_BOUNDS`) checked before the dataclass sees it; raises
    :class:`SettingsError` naming the field. Feedback that reads a file of the server
    (``stored_session``) or needs a rig (``live``) is not a platform job's."""
    from rl.settings import Settings

    check_typed(Settings, data, where, bounds=RL_BOUNDS, lengths=RL_LENGTHS)
    feedback = data.get("feedback") or {}
    if feedback.get("session_path") is not None:
        raise SettingsError(
            f"{where}.feedback.session_path: a platform job reads no file of the server; "
            "stored_session feedback is for errp rl on a lab machine",
            field=f"{where}.feedback.session_path",
        )
    if feedback.get("kind") in ("stored_session", "live"):
        raise SettingsError(
            f"{where}.feedback.kind: {feedback['kind']!r} feedback is not a platform job's "
            "(it reads a file of the server, or needs a rig); use errp rl",
            field=f"{where}.feedback.kind",
        )
    try:
        return Settings.from_dict(data).to_dict()
    except (TypeError, ValueError, KeyError) as error:
        raise SettingsError(f"{where}: {error}", field=where) from None


def experiments_field(settings: dict) -> list[dict]:
    """``settings.experiments`` validated as :class:`rl.settings.Settings`, as clean JSON."""
    experiments = settings.get("experiments")
    if not isinstance(experiments, list) or not experiments:
        raise SettingsError("settings.experiments must be a non-empty list of RL settings")
    if len(experiments) > MAX_EXPERIMENTS:
        raise SettingsError(f"settings.experiments: at most {MAX_EXPERIMENTS} experiments")
    clean = [
        rl_settings_field(data, f"settings.experiments[{index}]")
        for index, data in enumerate(experiments)
    ]
    check_runs(clean, "settings.experiments")
    return clean


def check_runs(experiments: list[dict], where: str) -> None:
    """At most :data:`MAX_RUNS` runs over ``experiments`` (clean Settings JSON)."""
    runs = sum(len(e["seeds"]) for e in experiments)
    if runs > MAX_RUNS:
        raise SettingsError(
            f"{where}: {runs} runs (seeds summed over the experiments), at most {MAX_RUNS}",
            field=where,
        )


def validate(settings: dict) -> dict:
    reject_unknown(settings, {"experiments", "parts"})
    parts = int_field(settings, "parts", RL_CHUNKS, 1, 256)
    return {"experiments": experiments_field(settings), "parts": parts}


def run_parts(experiments: list[dict], parts: int, *, share_labels: bool = False) -> list[Part]:
    """``rl_run`` parts for the runs of ``experiments`` (Settings as JSON), as
    :func:`rl.sweep.plan_chunks` chunks them."""
    from rl.settings import Settings
    from rl.sweep import plan_chunks

    typed = [Settings.from_dict(d) for d in experiments]
    out = []
    for chunk in plan_chunks(typed, parts, share_labels=share_labels):
        settings = {
            "runs": [[experiments[i], seed] for i, seed in chunk],
            "indices": [i for i, _ in chunk],
        }
        if share_labels:
            settings["share_labels"] = True
        out.append(Part("rl_run", settings))
    return out


def plan(settings: dict) -> list[Part]:
    return run_parts(settings["experiments"], settings["parts"])


def gathered_results(experiments: list[dict], parts: list[FinishedPart]) -> list:
    """Each experiment's :class:`rl.experiment.Result` from the ``rl_run`` parts' runs."""
    from rl.result import Result, RunResult
    from rl.settings import Settings

    runs = (
        (index, RunResult.from_dict(run))
        for part in parts
        if part.kind == "rl_run"
        for index, run in part.result["runs"]
    )
    return Result.gather([Settings.from_dict(d) for d in experiments], runs)


def gather(settings: dict, parts: list[FinishedPart], context: GatherContext) -> RlResult:
    """Per experiment: the summary and the per-episode success-rate curve (mean and std over
    seeds)."""
    import numpy as np

    from rl.report import summaries_with_ratios

    out = []
    results = gathered_results(settings["experiments"], parts)
    # summaries with speedup_vs_no_feedback / queries_saved_vs_full_access intervals
    for result, summary in zip(results, summaries_with_ratios(results), strict=True):
        curves = result.curves()["success_rate"]
        out.append(
            {
                "settings": result.settings.to_dict(),
                "summary": summary,
                "success_rate_mean": np.round(curves.mean(axis=0), 4).tolist()
                if curves.size
                else [],
                "success_rate_std": np.round(curves.std(axis=0), 4).tolist() if curves.size else [],
                "complete_episodes": [r.complete_episode for r in result.runs],
                "queries": [r.queries for r in result.runs],
            }
        )
    return {"experiments": out}


# --- the part ------------------------------------------------------------------------------


def validate_part(settings: dict) -> dict:
    """Parts are made by :func:`run_parts`; checked again, since settings are stored JSON."""

    reject_unknown(settings, {"runs", "indices", "share_labels"})
    runs, indices = settings.get("runs"), settings.get("indices")
    if not isinstance(runs, list) or not runs:
        raise SettingsError("settings.runs must list [settings, seed] pairs")
    if not isinstance(indices, list) or len(indices) != len(runs):
        raise SettingsError("settings.indices must give one experiment index per run")
    clean_runs = []
    for position, pair in enumerate(runs):
        if not isinstance(pair, list) or len(pair) != 2:
            raise SettingsError(f"settings.runs[{position}] must be [settings, seed]")
        data, seed = pair
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**31:
            raise SettingsError(f"settings.runs[{position}]: the seed must be in [0, 2**31)")
        clean_runs.append([rl_settings_field(data, f"settings.runs[{position}][0]"), seed])
    if not all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in indices):
        raise SettingsError("settings.indices must be integers >= 0")
    clean = {"runs": clean_runs, "indices": list(indices)}
    if bool_field(settings, "share_labels", False):
        clean["share_labels"] = True
    return clean


def run_part(settings: dict, context: RunContext) -> dict:
    """Train one chunk of runs (batched, as ``rl.sweep`` does in a process) and return them."""
    import torch

    from rl.experiment import train_runs
    from rl.labels import shared_labels
    from rl.settings import Settings

    torch.set_num_threads(1)
    runs = [(Settings.from_dict(data), int(seed)) for data, seed in settings["runs"]]
    total = sum(s.max_episodes for s, _ in runs)
    done = 0

    def on_episodes(units: int) -> None:
        nonlocal done
        done += units
        context.progress(min(done / total, 0.99), f"{done} episodes of at most {total}")

    if settings.get("share_labels"):
        # The runs of this part share their labelled trajectories (a reproduction's robust_10
        # is the first 10 of robust_20's); the labels are the same without the folder.
        with tempfile.TemporaryDirectory(prefix="errp-labels-") as cache, shared_labels(cache):
            results = train_runs(runs, on_episodes)
    else:
        results = train_runs(runs, on_episodes)
    return {
        "runs": [
            [index, r.to_dict()] for index, r in zip(settings["indices"], results, strict=True)
        ]
    }


def _settings() -> tuple[Setting, ...]:
    from rl.settings import Settings

    return (
        Setting(
            "experiments", "a list of experiments, each rl.settings.Settings (fields below; "
            "left-out fields take their defaults)",
            example=[
                {"protocol": "authors", "method": "full_access", "seeds": [0, 1],
                 "max_episodes": 150, "feedback": {"kind": "flip_oracle", "accuracy": 0.8}},
            ],
            nested=dataclass_settings(Settings),
        ),
        Setting("parts", "parts the runs are split into, for several workers (1-256)",
                default=RL_CHUNKS),
    )  # fmt: skip


KIND = JobKind("rl", validate, plan=plan, gather=gather, queue=RL_QUEUE, settings=_settings())
PART = JobKind("rl_run", validate_part, run_part, queue=RL_QUEUE, is_part=True)
