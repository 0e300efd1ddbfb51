"""``errp reproduce``: the paper's evaluation end to end on the simulated cohort.

Stages (each with a progress bar):

1. **Decoding** (from the EEG package, :mod:`eeg.evaluation`): every subject of the 5-subject
   cohort watches an open-loop session of each game; 10-fold CV AUC per game and the
   zero-shot matrix (Catch -> Maze in particular).
2. **Labels**: for every (subject, seed) of the trajectory methods, MCTS (c = 0.5) generates
   20 trajectories and the subject's decoded EEG labels every pair on them (cached, so
   robust_10 = the first 10 of them, and robust / simple / no-baseline / no-beta share them).
3. **RL**: every experiment below as one sweep (:func:`rl.sweep.run_sweep`):

   - ``no_feedback`` (the "No ErrP" baseline);
   - ``full_access`` for each subject;
   - ``robust_10`` and ``robust_20`` for each subject;
   - ``simple_20``, ``no_baseline_20``, ``no_beta_20`` for the two robustness subjects;
   - calibration: ``full_access`` with the label-flip oracle at p = 0.6, 0.7, 0.8, 0.9.

4. **Report** (:mod:`rl.report`): ``report.md``, figures, ``results.json``.

Every method uses the same agent settings (:class:`rl.settings.BDQNSettings` defaults) and
the same shaping settings; nothing is tuned per result.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import multiprocessing as mp
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from eeg.stats import mean_std
from games.sap import PAPER_GAME_ORDER
from rl.labels import shared_labels
from rl.settings import (
    PRIMARY_METHOD,
    AuthorsAgentSettings,
    FeedbackSettings,
    Settings,
    ShapingSettings,
)
from rl.sweep import default_workers, run_sweep

logger = logging.getLogger(__name__)

COHORT = ("S01", "S02", "S03", "S04", "S05")
ROBUSTNESS_SUBJECTS = ("S02", "S04")
"""The two subjects of the robustness and ablation comparison (the paper used two of its
subjects, 02 and 07). Fixed before any run, not chosen by outcome."""
CALIBRATION_ACCURACIES = (0.6, 0.7, 0.8, 0.9)
# --------------------------------------------------------------------------- authors' protocol
AUTHORS_CALIBRATION_SEEDS = tuple(range(20))
"""Pre-registered (17 Dec 2026, before any run): seeds 0-19 for each calibration condition
of the authors' protocol."""
AUTHORS_CALIBRATION_ACCURACIES = (0.5, 0.6, 0.7, 0.8, 0.9)
"""Pre-registered flip-oracle accuracies of the calibration (full access), with no feedback
beside them: the five accuracies the paper's design facts quote. Their intermediate
conditions (0.55 ... 0.85) are in :data:`rl.published.AUTHORS_RUNS` but not re-run here (a
20-seed condition costs ~10 CPU-minutes on this 2-core machine)."""
AUTHORS_SHAPING_SUBJECTS = ("S01", "S02", "S03", "S04", "S05")
AUTHORS_SHAPING_SEEDS = tuple(range(10))
"""Pre-registered grid of Algorithm 2 and the primary variant on the authors' protocol:
seeds 0-9 x S01-S05, K = 10 and 20 (methods: full access, robust, advantage; simple,
no-baseline and no-beta at K = 20 for the robustness subjects; robust and advantage with the
flip oracle at p = 0.8). ``AUTHORS_SHAPING_RUN_SEEDS`` is the part of it run for the report
of 17 Dec 2026 (the first three seeds: the whole grid, ~35,000 run-episodes of 30-epoch fits,
did not fit the session's CPU time on 2 cores beside the 20-seed calibration)."""
AUTHORS_SHAPING_RUN_SEEDS = tuple(range(3))
AUTHORS_CAP = 1000
"""Pre-registered episode cap of the authors' protocol: above their longest published run
(931 episodes, p = 0.5); runs not complete by then are censored, never dropped."""


ROUNDS_1_2_AGENT = AuthorsAgentSettings(exploration_covariance="per_action")
"""The agent the calibration, rounds 1 and 2 of the grid and the ceiling diagnostic ran with:
the authors' in every value but the exploration term, where it had the project's per-action
covariance (the correction; the authors' is ``"first_action"``, now the default). The
functions of those rounds keep it as their default, so that they rebuild what ran."""


def authors_calibration_experiments(
    seeds: Sequence[int] = AUTHORS_CALIBRATION_SEEDS,
    max_episodes: int = AUTHORS_CAP,
    accuracies: Sequence[float] = AUTHORS_CALIBRATION_ACCURACIES,
    agent: AuthorsAgentSettings = ROUNDS_1_2_AGENT,
) -> list[Settings]:
    """No feedback and full access by flip-oracle accuracy on the authors' protocol, each
    beside their published runs of the same condition (:data:`rl.published.AUTHORS_RUNS`);
    ``agent``: the agent's settings (default: what the calibration ran with)."""
    base = Settings(
        protocol="authors", seeds=tuple(seeds), max_episodes=max_episodes, authors=agent
    )
    out = [base.replace(method="no_feedback", name="authors no feedback")]
    for p in accuracies:
        fb = FeedbackSettings(kind="flip_oracle", accuracy=p)
        out.append(base.replace(method="full_access", feedback=fb, name=f"authors p={p:.2f}"))
    return out


def authors_shaping_experiments(
    seeds: Sequence[int] = AUTHORS_SHAPING_SEEDS,
    subjects: Sequence[str] = AUTHORS_SHAPING_SUBJECTS,
    robustness_subjects: Sequence[str] = ROBUSTNESS_SUBJECTS,
    max_episodes: int = AUTHORS_CAP,
    oracle_accuracy: float | None = 0.8,
    trajectory_counts: Sequence[int] = (10, 20),
    agent: AuthorsAgentSettings = ROUNDS_1_2_AGENT,
) -> list[Settings]:
    """Algorithm 2 (robust, K = 10 and 20), the primary variant (advantage, K = 10 and 20) and
    full access on the authors' protocol, every simulated subject; the ablations at K = 20
    for the robustness subjects; robust and advantage from the flip oracle. The shaping
    settings are the defaults for every method (fixed before any result); the agent is
    ``agent`` (default :data:`ROUNDS_1_2_AGENT`, what round 1 ran with)."""
    shaping = ShapingSettings()
    base = Settings(
        protocol="authors",
        seeds=tuple(seeds),
        max_episodes=max_episodes,
        shaping=shaping,
        authors=agent,
    )
    out = []
    for subject in subjects:
        fb = FeedbackSettings(kind="simulated_subject", subject=subject)
        out.append(base.replace(method="full_access", feedback=fb, name=f"full access {subject}"))
        for method in ("robust", PRIMARY_METHOD):
            for k in trajectory_counts:
                out.append(
                    base.replace(
                        method=method, n_trajectories=k, feedback=fb, name=f"{method} {subject}"
                    )
                )
        # Fewer queries (beyond the paper): the primary variant shown K = 20 trajectories
        # chosen by coverage from a pool of 60 won ones.
        out.append(
            base.replace(
                method=PRIMARY_METHOD,
                n_trajectories=20,
                feedback=fb,
                shaping=dataclasses.replace(shaping, trajectory_selection="coverage"),
                name=f"{PRIMARY_METHOD} coverage {subject}",
            )
        )
    for subject in robustness_subjects:
        fb = FeedbackSettings(kind="simulated_subject", subject=subject)
        for method in ("simple", "no_baseline", "no_beta"):
            out.append(
                base.replace(
                    method=method, n_trajectories=20, feedback=fb, name=f"{method} {subject}"
                )
            )
    if oracle_accuracy is not None:
        fb = FeedbackSettings(kind="flip_oracle", accuracy=oracle_accuracy)
        for method in ("robust", PRIMARY_METHOD):
            out.append(
                base.replace(
                    method=method,
                    n_trajectories=20,
                    feedback=fb,
                    name=f"{method} oracle p={oracle_accuracy}",
                )
            )
    return out


LABEL_NOISE_ROUND = 0.2
"""epsilon of the label-noise round (:func:`authors_label_noise_experiments`)."""


def authors_label_noise_experiments(
    seeds: Sequence[int] = AUTHORS_SHAPING_SEEDS,
    subjects: Sequence[str] = AUTHORS_SHAPING_SUBJECTS,
    max_episodes: int = AUTHORS_CAP,
    oracle_accuracy: float = 0.8,
    agent: AuthorsAgentSettings = ROUNDS_1_2_AGENT,
) -> list[Settings]:
    """The second pre-registered round of the authors' grid: the primary variant with J1's
    label-noise model, epsilon = :data:`LABEL_NOISE_ROUND`.

    Fixed on 17 Dec 2026, after the first round (the grid of
    :func:`authors_shaping_experiments`) and the perfect-label diagnostic
    (``scripts/authors_ceiling.py``) had run, and before any run of this round. Why: with
    perfect labels primary_20_coverage completes at 48 [39, 54], with the decoders' labels
    (accuracy ~0.83) at 67, so label errors cost the goals; J1 as printed reads every label as
    the truth. epsilon = 0.2 is a round figure near the decoders' error measured in the
    decoding stage (mean label accuracy 0.83), not a value tried on RL results.

    The round: for every subject, primary_20_coverage (the headline of this round) and
    primary_20, both with epsilon = 0.2, on the same labelled trajectories as the first round
    (the same seeds, subjects and cap; the labels cache key ignores epsilon); and both from
    the flip oracle at ``oracle_accuracy``. Everything else at its default, as in round 1.
    Decision rule: goal 2 of issue 14 is met if the headline's median is at most the same
    run's no-feedback median / 2.25 (its queries are coverage's, >= 80 % fewer than full
    access's); goal 1 if at most / 3. Reported beside round 1's same-labels counterparts,
    whatever they are.
    """
    shaping = ShapingSettings(label_noise=LABEL_NOISE_ROUND)
    base = Settings(
        protocol="authors",
        seeds=tuple(seeds),
        max_episodes=max_episodes,
        n_trajectories=20,
        authors=agent,
    )
    coverage = dataclasses.replace(shaping, trajectory_selection="coverage")
    observers = [(FeedbackSettings(kind="simulated_subject", subject=s), s) for s in subjects] + [
        (
            FeedbackSettings(kind="flip_oracle", accuracy=oracle_accuracy),
            f"oracle p={oracle_accuracy}",
        )
    ]
    out = []
    for fb, who in observers:
        for chosen, label in ((coverage, "coverage noise"), (shaping, "noise")):
            out.append(
                base.replace(
                    method=PRIMARY_METHOD,
                    feedback=fb,
                    shaping=chosen,
                    name=f"{PRIMARY_METHOD} {label} {who}",
                )
            )
    return out


@dataclass(frozen=True)
class Plan:
    """What one reproduction runs."""

    n_seeds: int = 10
    subjects: tuple[str, ...] = COHORT
    robustness_subjects: tuple[str, ...] = ROBUSTNESS_SUBJECTS
    calibration: tuple[float, ...] = CALIBRATION_ACCURACIES
    decoding_subjects: tuple[str, ...] = COHORT
    decoding_actions: int = 500
    decoding_folds: int = 10
    max_episodes: int = 500
    quick: bool = False
    protocol: str = "errp-lab"
    """``"errp-lab"`` or ``"authors"`` (:data:`rl.settings.PROTOCOLS`)."""
    calibration_seeds: int | None = None
    """Authors' protocol: seeds of the calibration conditions (None: ``n_seeds``)."""
    oracle_accuracy: float | None = None
    """Authors' protocol: also run robust and the primary variant (K = 20) on flip-oracle
    labels of this accuracy (None: not)."""
    trajectory_counts: tuple[int, ...] = (10, 20)
    """Authors' protocol: the K of robust and the primary variant."""
    exploration_covariance: str = "first_action"
    """Authors' protocol: the agent's exploration term
    (:attr:`rl.settings.AuthorsAgentSettings.exploration_covariance`): the authors' own,
    ``"first_action"``, by default; ``"per_action"`` is the project's correction, what the
    committed rounds 1 and 2 ran with (``scripts/authors_grid.py`` rebuilds those)."""


FULL_PLAN = Plan()
QUICK_PLAN = Plan(
    n_seeds=3,
    subjects=ROBUSTNESS_SUBJECTS,
    decoding_actions=300,
    decoding_folds=5,
    max_episodes=300,
    quick=True,
)
"""3 seeds, the two robustness subjects for every method, a 300-episode cap (runs that
never complete set the wall time: 300 x 200 steps), a lighter decoding evaluation."""


AUTHORS_FULL_PLAN = Plan(
    protocol="authors",
    n_seeds=len(AUTHORS_SHAPING_SEEDS),
    subjects=AUTHORS_SHAPING_SUBJECTS,
    calibration=AUTHORS_CALIBRATION_ACCURACIES,
    calibration_seeds=len(AUTHORS_CALIBRATION_SEEDS),
    max_episodes=AUTHORS_CAP,
    oracle_accuracy=0.8,
)
"""The pre-registered grid of the authors' protocol (``errp reproduce``'s default)."""
AUTHORS_QUICK_PLAN = Plan(
    protocol="authors",
    n_seeds=3,
    subjects=ROBUSTNESS_SUBJECTS,
    robustness_subjects=(),
    calibration=(0.8,),
    decoding_subjects=ROBUSTNESS_SUBJECTS,
    decoding_actions=300,
    decoding_folds=5,
    max_episodes=300,
    quick=True,
    trajectory_counts=(20,),
)
"""``errp reproduce --quick``: 3 seeds x S02, S04 (full access, robust and the primary
variant at K = 20, the primary with trajectories chosen by coverage), no feedback and full
access at p = 0.8 beside the authors' runs, a 300-episode cap, the decoding table of the
same two subjects."""


def plan_for(protocol: str, quick: bool) -> Plan:
    """The pre-registered plan of a protocol, quick or full."""
    if protocol == "authors":
        return AUTHORS_QUICK_PLAN if quick else AUTHORS_FULL_PLAN
    if protocol == "errp-lab":
        return QUICK_PLAN if quick else FULL_PLAN
    raise ValueError(f"unknown protocol {protocol!r}; expected 'authors' or 'errp-lab'")


def experiments(plan: Plan) -> list[Settings]:
    """The RL experiments of ``plan`` (every method, the same agent settings)."""
    if plan.protocol == "authors":
        agent = AuthorsAgentSettings(exploration_covariance=plan.exploration_covariance)
        return authors_calibration_experiments(
            seeds=range(plan.calibration_seeds or plan.n_seeds),
            max_episodes=plan.max_episodes,
            accuracies=plan.calibration,
            agent=agent,
        ) + authors_shaping_experiments(
            seeds=range(plan.n_seeds),
            subjects=plan.subjects,
            robustness_subjects=plan.robustness_subjects,
            max_episodes=plan.max_episodes,
            oracle_accuracy=plan.oracle_accuracy,
            trajectory_counts=plan.trajectory_counts,
            agent=agent,
        )
    seeds = tuple(range(plan.n_seeds))
    shaping = ShapingSettings()
    base = Settings(seeds=seeds, shaping=shaping, max_episodes=plan.max_episodes)
    out = [base.replace(method="no_feedback", name="no feedback")]
    for subject in plan.subjects:
        fb = FeedbackSettings(kind="simulated_subject", subject=subject)
        out.append(base.replace(method="full_access", feedback=fb, name=f"full access {subject}"))
        for k in (10, 20):
            out.append(
                base.replace(
                    method="robust", n_trajectories=k, feedback=fb, name=f"robust {subject}"
                )
            )
    for subject in plan.robustness_subjects:
        fb = FeedbackSettings(kind="simulated_subject", subject=subject)
        for method in ("simple", "no_baseline", "no_beta"):
            out.append(
                base.replace(
                    method=method, n_trajectories=20, feedback=fb, name=f"{method} {subject}"
                )
            )
    for p in plan.calibration:
        fb = FeedbackSettings(kind="flip_oracle", accuracy=p)
        out.append(base.replace(method="full_access", feedback=fb, name=f"calibration p={p}"))
    return out


# --------------------------------------------------------------------------- decoding
DECODING_GAMES = PAPER_GAME_ORDER


def decoding_subject(
    subject_id: str,
    index: int,
    n_actions: int,
    folds: int,
    progress: Callable[[float, str], None] | None = None,
) -> dict[str, Any]:
    """One subject's part of the decoding stage: an open-loop session of each game simulated,
    10-fold CV per game and the zero-shot transfers (:mod:`eeg.evaluation`).

    Subject ``index`` of the plan uses seed ``100 + index`` and game ``i`` of
    :data:`DECODING_GAMES` the session seed ``100 + index + i``, so a part computed anywhere
    (a process of :func:`decoding_stage`, a Celery worker) is the same. ``progress(fraction,
    message)`` is told each step. Returns ``{"within": ..., "zero_shot": ...}``.
    """
    from eeg.evaluation import within_game, zero_shot
    from eeg.preprocessing import epochs_from_raw
    from eeg.simulate import cohort, simulate_session

    seed = 100 + index
    subject = next(s for s in cohort() if s.subject_id == subject_id)
    games = {}
    for i, game in enumerate(DECODING_GAMES):
        if progress is not None:
            progress(0.1 + 0.2 * i, f"{subject_id}: simulating the {game} session")
        games[game] = epochs_from_raw(simulate_session(subject, game, n_actions, seed=seed + i))
    if progress is not None:
        progress(0.7, f"{subject_id}: {folds}-fold CV and zero-shot transfer")
    sessions = {subject_id: games}
    within = within_game(sessions, n_splits=folds, seed=seed)
    zs = zero_shot(sessions, n_splits=folds, seed=seed, within=within)
    return {"within": within["per_subject"][subject_id], "zero_shot": zs["per_subject"][subject_id]}


def decoding_stage(plan: Plan, workers: int, show_progress: bool) -> dict[str, Any]:
    """10-fold CV AUC per game and the zero-shot AUC matrix over the cohort (EEG package).

    Returns ``{"available": False, "reason": ...}`` when the EEG evaluation cannot run."""
    try:
        import eeg.evaluation  # noqa: F401
    except ImportError as error:
        return {"available": False, "reason": f"eeg.evaluation is not importable: {error}"}
    started = time.perf_counter()
    per_subject: dict[str, Any] = {}
    bar = _bar(len(plan.decoding_subjects), "decoding (cv + zero-shot)", show_progress)
    try:
        with ProcessPoolExecutor(
            max_workers=max(1, min(workers, len(plan.decoding_subjects))),
            mp_context=mp.get_context("spawn"),
        ) as pool:
            futures = {
                s: pool.submit(decoding_subject, s, i, plan.decoding_actions, plan.decoding_folds)
                for i, s in enumerate(plan.decoding_subjects)
            }
            for s, future in futures.items():
                per_subject[s] = future.result()
                if bar is not None:
                    bar.update(1)
    except Exception as error:  # the EEG side may still be changing: report, do not crash
        logger.exception("decoding stage failed")
        return {"available": False, "reason": f"{type(error).__name__}: {error}"}
    finally:
        if bar is not None:
            bar.close()
    return decoding_summary(
        per_subject, plan.decoding_actions, plan.decoding_folds, time.perf_counter() - started
    )


def decoding_summary(
    per_subject: dict[str, Any], n_actions: int, n_splits: int, wall_time_s: float
) -> dict[str, Any]:
    """The decoding stage's result (what :func:`rl.report.write_report` reads) from the
    subjects' parts of :func:`decoding_subject`: mean +/- std over subjects of the CV
    metrics per game and of each zero-shot transfer."""
    games = DECODING_GAMES
    cv = {
        g: {
            m: mean_std([per_subject[s]["within"][g][m] for s in per_subject])
            for m in ("auc", "sensitivity", "specificity")
        }
        for g in games
    }
    zs = {
        f"{a}->{b}": mean_std([per_subject[s]["zero_shot"][a][b] for s in per_subject])
        for a in games
        for b in games
        if a != b
    }
    return {
        "available": True,
        "n_subjects": len(per_subject),
        "n_actions": n_actions,
        "n_splits": n_splits,
        "cv": cv,
        "cv_auc": {g: cv[g]["auc"] for g in games},
        "zeroshot_auc": zs,
        "per_subject": per_subject,
        "wall_time_s": wall_time_s,
    }


# --------------------------------------------------------------------------- labels
def _labels_worker(
    settings_dicts: list[dict[str, Any]], progress_queue: Any | None = None
) -> list[dict[str, Any]]:
    import torch

    from rl.feedback import make_feedback
    from rl.labels import labelled_trajectories
    from rl.methods import seed_streams

    torch.set_num_threads(1)
    out = []
    for data in settings_dicts:
        settings = Settings.from_dict(data)
        seed = settings.seeds[0]
        streams = seed_streams(seed)
        import numpy as np

        feedback = make_feedback(settings.feedback, np.random.default_rng(streams["feedback"]))
        started = time.perf_counter()
        lt = labelled_trajectories(settings, seed, feedback, streams["labels"])
        out.append(
            {
                "subject": settings.feedback.label,
                "selection": settings.shaping.trajectory_selection,
                "seed": seed,
                "n_saps": lt.n_saps,
                "label_accuracy": lt.label_accuracy(),
                "wall_time_s": time.perf_counter() - started,
            }
        )
        if progress_queue is not None:
            progress_queue.put(1)
    return out


def labels_stage(
    settings_list: Sequence[Settings], workers: int, show_progress: bool
) -> list[dict[str, Any]]:
    """Label the MCTS trajectories of every entry of the labels cache the runs will read
    (:func:`rl.labels.cache_key`: observer, seed, trajectory selection, ...) once, into the
    shared labels folder (call it inside :func:`rl.labels.shared_labels`), so that the runs
    only read them."""
    from rl.labels import cache_folder, cache_key

    if cache_folder() is None:
        raise RuntimeError(
            "labels_stage writes into a shared labels folder: call it inside rl.labels.shared_labels"
        )
    jobs: dict[tuple[str, str], Settings] = {}
    for s in settings_list:
        if s.method in ("no_feedback", "full_access"):
            continue
        for seed in s.seeds:
            # One job per cache entry (the key holds everything labels depend on, trajectory
            # selection included), the observer first so that sorting groups its jobs.
            key = (json.dumps(s.feedback.to_dict(), sort_keys=True), cache_key(s, seed))
            k_max = max(jobs[key].n_trajectories if key in jobs else 0, s.n_trajectories)
            jobs[key] = s.replace(seeds=(seed,), n_trajectories=k_max)
    if not jobs:
        return []
    # One chunk per worker, grouped by observer so each process trains few decoders.
    ordered = sorted(jobs.items(), key=lambda kv: kv[0])
    n_chunks = max(1, min(workers, len(ordered)))
    size = -(-len(ordered) // n_chunks)
    chunks = [[s.to_dict() for _, s in ordered[i : i + size]] for i in range(0, len(ordered), size)]
    bar = _bar(len(ordered), "labels (MCTS + observer)", show_progress)
    results: list[dict[str, Any]] = []
    if len(chunks) == 1:
        results = _labels_worker(chunks[0])
        if bar is not None:
            bar.update(len(results))
    else:
        from rl.sweep import progress_from_workers

        # Each (observer, seed) labelled moves the bar, not each chunk: a chunk is a
        # worker's whole share.
        with (
            progress_from_workers(bar.update if bar is not None else lambda _: None) as q,
            ProcessPoolExecutor(
                max_workers=len(chunks), mp_context=mp.get_context("spawn")
            ) as pool,
        ):
            for future in [pool.submit(_labels_worker, c, q) for c in chunks]:
                results.extend(future.result())
    if bar is not None:
        bar.close()
    return results


def _bar(total: int, desc: str, show: bool):
    if not show:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, dynamic_ncols=True)


# --------------------------------------------------------------------------- entry point
def reproduce(
    out: Path,
    *,
    quick: bool = False,
    workers: int | None = None,
    n_seeds: int | None = None,
    show_progress: bool = True,
    plan: Plan | None = None,
    skip_decoding: bool = False,
    protocol: str = "authors",
    seed_list: Sequence[int] | None = None,
) -> dict[str, Any]:
    """Run the reproduction into ``out``; returns the ``results.json`` content.

    ``protocol`` picks the pre-registered plan (:func:`plan_for`): the authors' testbed (the
    default: the only one with published baselines) or ErrP Lab's own; ``plan`` overrides it.
    ``seed_list`` replaces the plan's seeds 0..n-1 by these (every experiment)."""
    from rl.report import write_report

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plan = plan or plan_for(protocol, quick)
    if n_seeds is not None:
        plan = dataclasses.replace(plan, n_seeds=n_seeds)
    workers = workers or default_workers()
    started = time.perf_counter()
    timings: dict[str, float] = {}

    t = time.perf_counter()
    decoding = (
        {"available": False, "reason": "skipped"}
        if skip_decoding
        else decoding_stage(plan, workers, show_progress)
    )
    timings["decoding"] = time.perf_counter() - t

    settings_list = experiments(plan)
    if seed_list is not None:
        settings_list = [s.with_seeds(tuple(seed_list)) for s in settings_list]
    # Every observer labels its trajectories once; the RL runs read them from the folder.
    with shared_labels(out / "labels-cache"):
        t = time.perf_counter()
        labels = labels_stage(settings_list, workers, show_progress)
        timings["labels"] = time.perf_counter() - t

        t = time.perf_counter()
        results = run_sweep(settings_list, workers, show_progress=show_progress, description="rl")
        timings["rl"] = time.perf_counter() - t

    runs_dir = out / "runs"
    for result in results:
        s = result.settings
        result.write(runs_dir / f"{s.label}-{s.feedback.label}".replace(":", "_"))
    timings["total"] = time.perf_counter() - started
    meta = {
        "plan": dataclasses.asdict(plan),
        "seed_list": list(seed_list) if seed_list is not None else None,
        "workers": workers,
        "timings_s": timings,
        "labels": labels,
    }
    return write_report(out, results, decoding, meta)
