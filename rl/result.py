"""The results of RL runs: one run's per-episode metrics (:class:`RunResult`), an
experiment's runs and summary (:class:`Result`), and their files.

Kept apart from the training code (:mod:`rl.experiment`, :mod:`rl.authors_bdqn`) so that
every trainer, the sweep, the report and the platform share one definition.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from eeg.stats import mean_and_std
from rl.settings import Settings
from rl.survival import complete_episode_summary

RESULT_FORMAT = "errp-rl-result/v1"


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


def run_stats(values: Sequence[float]) -> dict[str, float | None]:
    """Mean and SD over runs (population SD, ``ddof=0``)."""
    return mean_and_std(values, ddof=0)


def summarise_runs(runs: Sequence[RunResult], cap: int) -> dict[str, Any]:
    """The complete episode of ``runs`` as survival data, and means over them (``ddof=0``):
    the one summary of a group of runs (:meth:`Result.summary`, :mod:`rl.report`).

    ``complete_episode``: ``median`` is the Kaplan-Meier median (runs not complete by
    ``cap`` are censored there, :mod:`rl.survival`), ``median_low`` / ``median_high`` its
    bootstrap 95 % interval (None: beyond the cap); ``mean`` / ``std`` count censored runs
    at the cap (a lower bound, flagged by ``n_censored``). ``completion_rate``: share of runs
    complete within the cap. ``complete_episode_completed_only`` averages the completed runs.
    """
    complete = [r.complete_episode if r.completed else cap for r in runs]
    survival = complete_episode_summary([r.complete_episode for r in runs], cap)
    return {
        "complete_episode": {
            **run_stats(complete),
            "median": survival["median"],
            "median_low": survival["median_low"],
            "median_high": survival["median_high"],
        },
        "completion_rate": survival["completion_rate"],
        "complete_episode_completed_only": run_stats(
            [r.complete_episode for r in runs if r.completed]
        ),
        "queries": run_stats([r.queries for r in runs]),
        "queries_before_training": run_stats([r.queries_before_training for r in runs]),
        "env_steps": run_stats([r.env_steps for r in runs]),
        "n_runs": len(runs),
        "n_completed": sum(r.completed for r in runs),
        "n_censored": sum(not r.completed for r in runs),
        "cap": cap,
    }


@dataclass
class Result:
    """The runs of one :class:`~rl.settings.Settings` (one per seed) and their summary."""

    settings: Settings
    runs: list[RunResult]
    wall_time_s: float = 0.0

    def summary(self) -> dict[str, Any]:
        """:func:`summarise_runs` of the runs (``complete_episode_completed`` is its
        ``complete_episode_completed_only``, under the name older results carry), with the
        first won episode (runs that never won count at the cap), the final success rate and
        the wall time."""
        cap = self.settings.max_episodes
        runs = summarise_runs(self.runs, cap)
        completed_only = runs.pop("complete_episode_completed_only")
        first_wins = [r.first_win_episode or cap for r in self.runs]
        return {
            "label": self.settings.label,
            "protocol": self.settings.protocol,
            "feedback": self.settings.feedback.label,
            **runs,
            "complete_episode_completed": completed_only,
            "first_win_episode": {
                **run_stats(first_wins),
                "median": float(np.median(first_wins)) if first_wins else None,
            },
            "final_success_rate": run_stats(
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
    def gather(
        cls, settings_list: Sequence[Settings], runs: Iterable[tuple[int, RunResult]]
    ) -> list[Result]:
        """One :class:`Result` per experiment from runs trained anywhere (processes of
        :func:`rl.sweep.run_sweep`, parts of a platform job), in any order.

        Parameters
        ----------
        settings_list : sequence of Settings
            The experiments, in their order.
        runs : iterable of (int, RunResult)
            ``(experiment index, run)`` pairs.

        Returns
        -------
        list of Result
            In the order of ``settings_list``; each experiment's runs sorted by seed, its wall
            time the sum of theirs.
        """
        by_index: dict[int, list[RunResult]] = {i: [] for i in range(len(settings_list))}
        for index, run in runs:
            by_index[index].append(run)
        out = []
        for index, settings in enumerate(settings_list):
            mine = sorted(by_index[index], key=lambda r: r.seed)
            out.append(cls(settings, mine, sum(r.wall_time_s for r in mine)))
        return out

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
