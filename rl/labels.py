"""Algorithm 2, lines 1-2: the complete trajectories shown to the observer and its labels,
and the folder that lets several runs share them.

MCTS (``c = 0.5``, :mod:`games.mcts`) generates the trajectories; the observer labels every
SAP on them (all the queries a trajectory method makes). :func:`labelled_trajectories` does
both for one (settings, seed). Runs that label the same trajectories (robust_10 is the first
10 of robust_20's; the ablations of a seed and subject) share them through a cache folder:
inside :func:`shared_labels` (``errp reproduce``'s labels stage, a platform job's part) the
labels are written once and read back. The folder is process configuration, not a science
setting: it travels in the environment (:data:`CACHE_ENV`), so the processes a sweep spawns
find it, and it never enters the settings saved with results.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from games.sap import SAP
from rl.envs import make_mcts_env
from rl.feedback import FeedbackSource
from rl.settings import Settings

CACHE_ENV = "ERRP_LABELS_CACHE"
"""Environment variable naming the shared labels folder (set by :func:`shared_labels`)."""


def cache_folder() -> Path | None:
    """The shared labels folder in force, or None (labels are computed, not cached)."""
    value = os.environ.get(CACHE_ENV)
    return Path(value) if value else None


@contextmanager
def shared_labels(folder: str | Path) -> Iterator[Path]:
    """Share labelled trajectories through ``folder`` (created) while the block runs, in
    this process and in the processes it starts."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    previous = os.environ.get(CACHE_ENV)
    os.environ[CACHE_ENV] = str(folder)
    try:
        yield folder
    finally:
        if previous is None:
            os.environ.pop(CACHE_ENV, None)
        else:
            os.environ[CACHE_ENV] = previous


@dataclass
class LabelledTrajectories:
    """The K trajectories shown to the observer and its labels (Algorithm 2, lines 1-2).

    Attributes
    ----------
    trajectories : list of list of SAP
    labels : list of ndarray of int64
        One label per SAP (1 = ErrP), aligned with ``trajectories``.
    n_attempted : int
        MCTS trajectories played to find these (0 for a stored session's).
    n_requested : int
        K asked for when they were made (0: not recorded). Coverage selection stops early
        when no trajectory adds a new pair, so it can hold fewer than K: it is then also the
        choice for any larger K, which the labels cache needs to know.
    """

    trajectories: list[list[SAP]]
    labels: list[np.ndarray]
    n_attempted: int = 0
    n_requested: int = 0

    def head(self, k: int) -> LabelledTrajectories:
        """The first ``k`` trajectories (MCTS generates them in order, so the first K of a
        larger set are exactly the set MCTS would have returned for K)."""
        if k > len(self.trajectories):
            raise ValueError(f"asked for {k} trajectories, have {len(self.trajectories)}")
        # A strict prefix is the choice of exactly k; the whole set keeps what it was asked for.
        requested = k if k < len(self.trajectories) else self.n_requested
        return LabelledTrajectories(
            self.trajectories[:k], self.labels[:k], self.n_attempted, requested
        )

    @property
    def n_saps(self) -> int:
        return sum(len(t) for t in self.trajectories)

    def flat(self) -> tuple[list[SAP], np.ndarray]:
        saps = [s for t in self.trajectories for s in t]
        labels = np.concatenate(self.labels) if self.labels else np.zeros(0, dtype=np.int64)
        return saps, labels

    def label_accuracy(self) -> float | None:
        """Agreement of the labels with the oracle (None when outcomes are unknown)."""
        saps, labels = self.flat()
        if not saps or any(s.outcome == "unknown" for s in saps):
            return None
        truth = np.array([int(s.is_error) for s in saps])
        return float((truth == labels).mean())

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": "errp-labelled-trajectories/v1",
            "n_attempted": self.n_attempted,
            "n_requested": self.n_requested,
            "trajectories": [
                [{"sap": s.to_dict(), "errp": int(y)} for s, y in zip(t, lab, strict=True)]
                for t, lab in zip(self.trajectories, self.labels, strict=True)
            ],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LabelledTrajectories:
        trajectories, labels = [], []
        for traj in data["trajectories"]:
            trajectories.append([SAP.from_dict(item["sap"]) for item in traj])
            labels.append(np.array([int(item["errp"]) for item in traj], dtype=np.int64))
        return cls(
            trajectories,
            labels,
            int(data.get("n_attempted", 0)),
            int(data.get("n_requested", 0)),
        )


def cache_key(settings: Settings, seed: int) -> str:
    """Hash of everything the labelled trajectories of (settings, seed) depend on."""
    data = {
        "game": settings.game,
        **({"protocol": settings.protocol} if settings.protocol != "errp-lab" else {}),
        "env_kwargs": settings.env_kwargs,
        "max_episode_steps": settings.max_episode_steps,
        "mcts_c": settings.shaping.mcts_c,
        "mcts_max_trajectories": settings.shaping.mcts_max_trajectories,
        **(
            {"selection": "coverage", "pool": settings.shaping.mcts_pool}
            if settings.shaping.trajectory_selection == "coverage"
            else {}
        ),
        "gamma": settings.bdqn.gamma,
        "feedback": settings.feedback.to_dict(),
        "seed": int(seed),
    }
    return hashlib.sha1(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]


def labelled_trajectories(
    settings: Settings,
    seed: int,
    feedback: FeedbackSource,
    rng_seed: np.random.SeedSequence,
) -> LabelledTrajectories:
    """MCTS trajectories of ``settings.game`` labelled by ``feedback`` (Algorithm 2, 1-2).

    The MCTS seed and the labelling randomness come from ``rng_seed`` only (not from the
    method), so robust, simple and the ablations of one seed and observer see the same
    trajectories and labels. A stored session's own trajectories replace MCTS. Inside
    :func:`shared_labels` the result is cached in its folder; labels are queried
    sequentially, so the first K of a cached larger set are what K alone would give.
    ``feedback.n_queries`` is set to the number of labelled SAPs either way.
    """
    k = settings.n_trajectories
    stored = feedback.session_trajectories()
    if stored is not None:
        trajectories = stored[:k]
        labels = [feedback.label(t) for t in trajectories]
        return LabelledTrajectories(trajectories, labels, 0)

    cache_dir = cache_folder()
    path = None
    if cache_dir is not None:
        path = cache_dir / f"labels-{cache_key(settings, seed)}.json"
        if path.exists():
            cached = LabelledTrajectories.from_dict(json.loads(path.read_text()))
            if len(cached.trajectories) >= k or cached.n_requested >= k:
                # Fewer than k, asked for k or more: a coverage choice that saturated, the
                # same for every larger K (select_by_coverage).
                result = cached.head(min(k, len(cached.trajectories)))
                feedback.n_queries += result.n_saps
                return result

    from games.mcts import MCTSSettings, generate_trajectories

    mcts_seed, label_seed = rng_seed.spawn(2)
    coverage = settings.shaping.trajectory_selection == "coverage"
    env = make_mcts_env(settings)
    try:
        limit = env.spec.max_episode_steps if env.spec and env.spec.max_episode_steps else 200
        mcts = generate_trajectories(
            MCTSSettings(
                game=settings.game,
                k=max(k, settings.shaping.mcts_pool) if coverage else k,
                c=settings.shaping.mcts_c,
                gamma=settings.bdqn.gamma,
                max_steps=int(limit),
                max_trajectories=settings.shaping.mcts_max_trajectories,
                seed=int(mcts_seed.generate_state(1)[0]),
            ),
            env=env,
        )
    finally:
        env.close()
    shown = mcts.trajectories
    if coverage:
        shown = [mcts.trajectories[i] for i in select_by_coverage(mcts.trajectories, k)]
    if hasattr(feedback, "rng"):
        # The labelling randomness of this seed, independent of everything else in the run.
        saved_rng = feedback.rng
        feedback.rng = np.random.default_rng(label_seed)
    saps = [s for t in shown for s in t]
    flat = feedback.label(saps)
    if hasattr(feedback, "rng"):
        feedback.rng = saved_rng
    labels, start = [], 0
    for t in shown:
        labels.append(flat[start : start + len(t)])
        start += len(t)
    result = LabelledTrajectories(shown, labels, mcts.n_attempted, n_requested=k)
    if path is not None:
        _atomic_write(path, json.dumps(result.to_dict()))
    return result


def select_by_coverage(trajectories: Sequence[Sequence[SAP]], k: int) -> list[int]:
    """Greedy choice of at most ``k`` trajectories to show, by new coverage per pair shown.

    Each pick is the trajectory whose pairs add the most distinct ``(state, action)`` pairs
    not yet covered, per pair it shows (ties: the earlier one); picking stops after ``k`` or
    when no trajectory adds a new pair. The first K of a choice of K' > K are the choice of K.

    Returns
    -------
    indices : list of int
        Into ``trajectories``, in the order chosen.
    """
    pairs = [{(s.state, s.action) for s in t} for t in trajectories]
    covered: set = set()
    chosen: list[int] = []
    while len(chosen) < k:
        best, best_gain = -1, 0.0
        for i, t in enumerate(trajectories):
            if i in chosen or not t:
                continue
            gain = len(pairs[i] - covered) / len(t)
            if gain > best_gain:
                best, best_gain = i, gain
        if best < 0:
            break
        chosen.append(best)
        covered |= pairs[best]
    return chosen


def _atomic_write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as handle:
        handle.write(text)
    os.replace(tmp, path)
