"""What each job kind runs: settings validation and a call into the science packages.

A runner is ``run(settings: dict, progress: Progress) -> dict`` (JSON-able results). It never
touches the database itself; the task around it does (``jobs.tasks.run_job``). Add a kind by
adding a :class:`Runner` to :data:`RUNNERS` and a value to ``Job.Kind``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

from django.db import InterfaceError, OperationalError

logger = logging.getLogger(__name__)

GAME_ORDER = ("maze", "catch", "wobble")


class SettingsError(ValueError):
    """Job settings that do not validate; the message names the field and the problem."""


class Progress:
    """Progress reporter handed to runners; throttles writes to at most one per ``every`` s.

    Calling it may raise :class:`jobs.services.JobCancelled` when staff cancelled the job.
    """

    def __init__(self, job_id: int, *, every: float = 0.5, artifact_dir=None) -> None:
        self.job_id = job_id
        self.every = every
        self.artifact_dir = artifact_dir  # files written here are stored with the job
        self.started = time.monotonic()
        self._last = 0.0

    def __call__(self, fraction: float, message: str = "", log: str = "") -> None:
        from jobs.services import job_report_progress

        now = time.monotonic()
        if not log and fraction < 1.0 and now - self._last < self.every:
            return
        self._last = now
        elapsed = now - self.started
        eta = elapsed * (1 - fraction) / fraction if fraction > 0 else None
        try:
            job_report_progress(
                job_id=self.job_id, fraction=fraction, message=message, log=log, eta_seconds=eta
            )
        except (OperationalError, InterfaceError) as error:
            # A busy or blinking database must not restart a long job for a progress line;
            # the next report (or the result) is written when it answers again.
            logger.warning("job %s: progress not stored (%s)", self.job_id, error)


@dataclass(frozen=True)
class Runner:
    validate: Callable[[dict], dict]
    run: Callable[[dict, Progress], dict]


def _int_field(settings: dict, name: str, default: int, low: int, high: int) -> int:
    value = settings.get(name, default)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise SettingsError(f"settings.{name} must be an integer in [{low}, {high}], got {value!r}")
    return value


def _float_field(settings: dict, name: str, default: float, low: float, high: float) -> float:
    value = settings.get(name, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not low <= value <= high:
        raise SettingsError(f"settings.{name} must be a number in [{low}, {high}], got {value!r}")
    return float(value)


def _validate_diagnostic(settings: dict) -> dict:
    unknown = set(settings) - {"steps", "seconds_per_step", "fail_at_step"}
    if unknown:
        raise SettingsError(f"unknown settings field(s): {', '.join(sorted(unknown))}")
    clean = {
        "steps": _int_field(settings, "steps", 10, 1, 100_000),
        "seconds_per_step": _float_field(settings, "seconds_per_step", 0.1, 0.0, 60.0),
    }
    if settings.get("fail_at_step") is not None:
        clean["fail_at_step"] = _int_field(settings, "fail_at_step", 0, 1, clean["steps"])
    return clean


def _run_diagnostic(settings: dict, progress: Progress) -> dict:
    """Count through the steps, sleeping between them: exercises queue, progress, cancel,
    failure and worker-loss handling without any science in the way."""
    started = time.monotonic()
    for step in range(1, settings["steps"] + 1):
        time.sleep(settings["seconds_per_step"])
        if settings.get("fail_at_step") == step:
            raise RuntimeError(f"diagnostic job asked to fail at step {step}")
        progress(step / settings["steps"], f"step {step}/{settings['steps']}")
    return {"steps": settings["steps"], "seconds": round(time.monotonic() - started, 3)}


# --- decoding jobs: thin adapters over eeg.evaluation ------------------------------------------


def _recording_ids(settings: dict) -> list[int]:
    ids = settings.get("recordings")
    if (
        not isinstance(ids, list)
        or not ids
        or not all(isinstance(i, int) and not isinstance(i, bool) for i in ids)
    ):
        raise SettingsError("settings.recordings must be a non-empty list of recording ids")
    from recordings.models import Recording

    found = set(Recording.objects.filter(pk__in=ids).values_list("pk", flat=True))
    missing = sorted(set(ids) - found)
    if missing:
        raise SettingsError(f"settings.recordings: no recording {', '.join(map(str, missing))}")
    return sorted(set(ids))


def _validate_decoding(settings: dict) -> dict:
    unknown = set(settings) - {"recordings", "n_splits", "seed"}
    if unknown:
        raise SettingsError(f"unknown settings field(s): {', '.join(sorted(unknown))}")
    return {
        "recordings": _recording_ids(settings),
        "n_splits": _int_field(settings, "n_splits", 10, 2, 20),
        "seed": _int_field(settings, "seed", 0, 0, 2**31 - 1),
    }


def _load_sessions(ids: list[int], progress: Progress, share: float) -> tuple[dict, list[dict]]:
    """``sessions[subject][game] -> EpochSet`` of the stored recordings (several recordings of
    one subject and game are pooled), and a description of what was loaded."""
    import mne
    import numpy as np

    from core import media
    from eeg.preprocessing import EpochSet, epochs_from_raw
    from recordings.models import Recording

    sessions: dict = {}
    loaded = []
    recordings = list(
        Recording.objects.filter(pk__in=ids)
        .select_related("subject")
        .order_by("subject__code", "game", "pk")
    )
    for index, recording in enumerate(recordings, 1):
        with media.local_copy(recording.normalised.name) as path:  # a download on S3
            raw = mne.io.read_raw_fif(path, preload=True, verbose="error")
        epochs = epochs_from_raw(raw)
        subject, game = recording.subject.code, recording.game
        previous = sessions.setdefault(subject, {}).get(game)
        if previous is not None:
            if previous.ch_names != epochs.ch_names or previous.sfreq != epochs.sfreq:
                raise SettingsError(
                    f"recordings of {subject}/{game} differ in channels or sampling rate; decode them separately"
                )
            epochs = EpochSet(
                np.concatenate([previous.X, epochs.X]), np.concatenate([previous.y, epochs.y]),
                previous.saps + epochs.saps, epochs.times, epochs.ch_names, epochs.sfreq,
            )  # fmt: skip
        sessions[subject][game] = epochs
        loaded.append(
            {
                "recording": recording.pk,
                "subject": subject,
                "game": game,
                "epochs": len(epochs.saps),
                "description": raw.info.get("description") or "",
            }
        )
        progress(share * index / len(recordings), f"loaded recording {index}/{len(recordings)}")
    return sessions, loaded


def _run_decoder(settings: dict, progress: Progress) -> dict:
    """10-fold CV of the decoder per subject and game (AUC, sensitivity, specificity), the
    final models, and per game the figures the manual-vs-ErrP comparison shows."""
    from eeg.decoding import ErrPDecoder
    from eeg.evaluation import within_game
    from eeg.models import save_model
    from jobs.decoded import decode_time_ms, errp_figure, session_source

    sessions, loaded = _load_sessions(settings["recordings"], progress, 0.2)
    progress(0.25, "cross-validating")
    within = within_game(sessions, n_splits=settings["n_splits"], seed=settings["seed"])
    models = []
    decode_ms: dict[str, list[float]] = {}
    progress(0.9, "fitting the final models on all epochs")
    for subject, games in sessions.items():
        for game, epochs in games.items():
            known = epochs.y >= 0
            model = ErrPDecoder().fit(epochs.X[known], epochs.y[known])
            decode_ms.setdefault(game, []).append(decode_time_ms(model, epochs.X[known]))
            if progress.artifact_dir is not None:
                name = f"decoder-{subject}-{game}.errp.npz"
                save_model(
                    progress.artifact_dir / name, model, ch_names=epochs.ch_names, sfreq=epochs.sfreq,
                    provenance={"subject": subject, "game": game, "epochs": int(known.sum()), "job": progress.job_id},
                )  # fmt: skip
                models.append(name)
    figures = []
    for game in sorted(decode_ms, key=lambda g: (GAME_ORDER.index(g) if g in GAME_ORDER else 9, g)):
        subjects = [s for s in within["per_subject"] if game in within["per_subject"][s]]
        rates = [
            (
                within["per_subject"][s][game]["specificity"],
                within["per_subject"][s][game]["sensitivity"],
            )
            for s in subjects
        ]
        source = session_source([e["description"] for e in loaded if e["game"] == game])
        epochs = next(sessions[s][game] for s in subjects)
        figures.append(
            errp_figure(
                game=game,
                label=f"decoder job, {settings['n_splits']}-fold CV, {len(subjects)} subjects ({source})",
                source=source,
                per_subject_rates=rates,
                epoch_end_s=float(epochs.times[-1]),
                decode_ms=decode_ms[game],
            )
        )
    return {"recordings": loaded, "within_game": within, "models": models, "errp_figures": figures}


def _run_zeroshot(settings: dict, progress: Progress) -> dict:
    """The zero-shot matrix (train on one game, test on another), with the within-game CV on
    its diagonal, and the grand-average error-minus-correct waveforms per game."""
    from eeg.evaluation import grand_average, within_game, zero_shot

    sessions, loaded = _load_sessions(settings["recordings"], progress, 0.15)
    progress(0.2, "10-fold cross-validation per subject and game")
    within = within_game(sessions, n_splits=settings["n_splits"], seed=settings["seed"])
    progress(0.7, "zero-shot transfer between games")
    matrix = zero_shot(
        sessions, n_splits=settings["n_splits"], seed=settings["seed"], within=within
    )
    progress(0.95, "grand averages")
    return {
        "recordings": loaded,
        "within_game": within,
        "zero_shot": matrix,
        "grand_average": grand_average(sessions),
    }


# --- the demo lab ----------------------------------------------------------------------------


def _validate_demo(settings: dict) -> dict:
    unknown = set(settings) - {"subjects", "actions", "seed", "subjectivity_subjects"}
    if unknown:
        raise SettingsError(f"unknown settings field(s): {', '.join(sorted(unknown))}")
    return {
        "subjects": _int_field(settings, "subjects", 5, 1, 12),
        "actions": _int_field(settings, "actions", 150, 20, 2000),
        "seed": _int_field(settings, "seed", 0, 0, 2**31 - 1),
        "subjectivity_subjects": _int_field(settings, "subjectivity_subjects", 12, 0, 12),
    }


SUBJECTIVITY_COHORT_PREFIX = "c12-"
"""Subject codes of the 12-subject cohort's Maze sessions (``c12-S01``...): other simulated
people than the 5-subject cohort's ``S01``..., so they must not share its codes."""


def _store_simulated(subject, code: str, game: str, actions: int, seed: int, folder) -> int:
    """Simulate one session, store it through the upload service; the recording's id."""
    from pathlib import Path

    from django.core.files.uploadedfile import SimpleUploadedFile

    from eeg.simulate import simulate_session
    from recordings.services import UploadRejected, recording_upload

    raw = simulate_session(subject, game, actions, seed=seed)
    path = Path(folder) / f"{code}_{game}_raw.fif"
    raw.save(path, verbose="error", overwrite=True)
    upload = SimpleUploadedFile(path.name, path.read_bytes())
    try:
        recording = recording_upload(upload=upload, subject_code=code, game=game)
    except UploadRejected as rejection:
        if rejection.code != "duplicate":  # a rerun finds what the first run stored
            raise RuntimeError(f"{path.name}: {rejection.message}") from None
        recording = rejection.existing
    return recording.pk


def _run_demo(settings: dict, progress: Progress) -> dict:
    """Simulate the cohort's observation sessions of the three games and the 12-subject
    cohort's Maze sessions, store each through the upload service the rig API uses, then
    queue the zero-shot job and the subjectivity job over them."""
    import tempfile

    from eeg.simulate import cohort, cohort12
    from jobs.services import job_create

    subjects = (
        cohort(5)[: settings["subjects"]]
        if settings["subjects"] <= 5
        else _cohort12(settings["subjects"])
    )
    games = ("maze", "catch", "wobble")
    pairs = [(s, s.subject_id, g) for s in subjects for g in games]
    maze12 = [
        (s, SUBJECTIVITY_COHORT_PREFIX + s.subject_id, "maze")
        for s in cohort12()[: settings["subjectivity_subjects"]]
    ]
    ids, ids12, total = [], [], len(pairs) + len(maze12)
    with tempfile.TemporaryDirectory() as folder:
        for index, (subject, code, game) in enumerate(pairs + maze12, 1):
            seed = settings["seed"] * 1000 + index
            pk = _store_simulated(subject, code, game, settings["actions"], seed, folder)
            (ids if index <= len(pairs) else ids12).append(pk)
            progress(index / total * 0.95, f"stored session {index}/{total} ({code} {game})")
    # One job: the zero-shot result carries the within-game CV as well, and a single long job
    # leaves the worker's second process free for short tasks.
    queued = {"zeroshot": job_create(kind="zeroshot", settings={"recordings": ids}).pk}
    if len(ids12) >= 2:
        queued["subjectivity"] = job_create(kind="subjectivity", settings={"recordings": ids12}).pk
    return {"recordings": ids, "subjectivity_recordings": ids12, "queued_jobs": queued}


def _cohort12(n: int):
    from eeg.simulate import cohort12

    return cohort12()[:n]


# --- RL: an experiment fans out into one child job per chunk of runs ---------------------------

RL_CHUNKS = 8
"""Default number of child jobs an RL experiment is split into (``settings.parts``): enough
to keep several workers busy. Each part trains its runs in one batched computation, and a
batch of many runs costs little more per step than a batch of few, so fewer parts are
faster on one worker and more parts on many (benchmarks/bench_rl_sweep.py)."""


def _validate_rl(settings: dict) -> dict:
    from rl.settings import Settings

    unknown = set(settings) - {"experiments", "parts"}
    if unknown:
        raise SettingsError(f"unknown settings field(s): {', '.join(sorted(unknown))}")
    parts = _int_field(settings, "parts", RL_CHUNKS, 1, 256)
    experiments = settings.get("experiments")
    if not isinstance(experiments, list) or not experiments:
        raise SettingsError("settings.experiments must be a non-empty list of RL settings")
    clean = []
    for index, data in enumerate(experiments):
        try:
            clean.append(Settings.from_dict(data).to_dict())
        except (TypeError, ValueError, KeyError) as error:
            raise SettingsError(f"settings.experiments[{index}]: {error}") from None
    return {"experiments": clean, "parts": parts}


def rl_plan(settings: dict) -> list[list[list]]:
    """The chunks of ``[experiment index, seed]`` the experiment's child jobs run."""
    from rl.settings import Settings
    from rl.sweep import plan_chunks

    experiments = [Settings.from_dict(d) for d in settings["experiments"]]
    parts = settings.get("parts", RL_CHUNKS)
    return [[[i, seed] for i, seed in chunk] for chunk in plan_chunks(experiments, parts)]


def _validate_rl_run(settings: dict) -> dict:
    if not isinstance(settings.get("runs"), list) or not settings["runs"]:
        raise SettingsError("settings.runs must list [settings, seed] pairs")
    return settings


def _run_rl_runs(settings: dict, progress: Progress) -> dict:
    """Train one chunk of runs (batched, as ``rl.sweep`` does in a process) and return them."""
    import dataclasses

    import torch

    from rl.experiment import train_runs
    from rl.settings import Settings

    torch.set_num_threads(1)
    runs = [(Settings.from_dict(data), int(seed)) for data, seed in settings["runs"]]
    total = sum(s.max_episodes for s, _ in runs)
    done = 0

    def on_episodes(units: int) -> None:
        nonlocal done
        done += units
        progress(min(done / total, 0.99), f"{done} episodes of at most {total}")

    if settings.get("share_labels"):
        # The runs of this part share their labelled trajectories (a reproduction's robust_10
        # is the first 10 of robust_20's); the labels are the same without the cache.
        import tempfile

        with tempfile.TemporaryDirectory(prefix="errp-labels-") as cache:
            runs = [
                (s.replace(shaping=dataclasses.replace(s.shaping, labels_cache=cache)), seed)
                for s, seed in runs
            ]
            results = train_runs(runs, on_episodes)
    else:
        results = train_runs(runs, on_episodes)
    return {
        "runs": [
            [index, r.to_dict()] for index, r in zip(settings["indices"], results, strict=True)
        ]
    }


def rl_gather(settings: dict, children_results: list[dict]) -> dict:
    """The experiment's result from its children's runs: per experiment, the summary and the
    per-episode success-rate curve (mean and std over seeds)."""
    import numpy as np

    from rl.experiment import Result, RunResult
    from rl.settings import Settings

    experiments = [Settings.from_dict(d) for d in settings["experiments"]]
    runs: dict[int, list[RunResult]] = {i: [] for i in range(len(experiments))}
    for child in children_results:
        for index, run in child["runs"]:
            runs[index].append(RunResult.from_dict(run))
    out = []
    for index, experiment in enumerate(experiments):
        result = Result(experiment, sorted(runs[index], key=lambda r: r.seed))
        curves = result.curves()["success_rate"]
        out.append(
            {
                "settings": experiment.to_dict(),
                "summary": result.summary(),
                "success_rate_mean": np.round(curves.mean(axis=0), 4).tolist()
                if curves.size
                else [],
                "success_rate_std": np.round(curves.std(axis=0), 4).tolist() if curves.size else [],
                "complete_episodes": [r.complete_episode for r in result.runs],
                "queries": [r.queries for r in result.runs],
            }
        )
    return {"experiments": out}


def _validate_subjectivity(settings: dict) -> dict:
    from jobs.subjectivity import validate

    return validate(settings)


def _run_subjectivity(settings: dict, progress: Progress) -> dict:
    from jobs.subjectivity import run

    return run(settings, progress)


def _validate_reproduce(settings: dict) -> dict:
    from jobs.reproduce import validate

    return validate(settings)


def _validate_reproduce_decoding(settings: dict) -> dict:
    from jobs.reproduce import validate_decoding

    return validate_decoding(settings)


def _run_reproduce_decoding(settings: dict, progress: Progress) -> dict:
    from jobs.reproduce import run_decoding

    return run_decoding(settings, progress)


RUNNERS: dict[str, Runner] = {
    "reproduce": Runner(_validate_reproduce, lambda settings, progress: {}),  # fans out
    "reproduce_decoding": Runner(_validate_reproduce_decoding, _run_reproduce_decoding),
    "subjectivity": Runner(_validate_subjectivity, _run_subjectivity),
    "rl": Runner(_validate_rl, lambda settings, progress: {}),  # fans out: see jobs.tasks
    "rl_run": Runner(_validate_rl_run, _run_rl_runs),
    "demo_lab": Runner(_validate_demo, _run_demo),
    "diagnostic": Runner(_validate_diagnostic, _run_diagnostic),
    "decoder": Runner(_validate_decoding, _run_decoder),
    "zeroshot": Runner(_validate_decoding, _run_zeroshot),
}


def validate_settings(kind: str, settings: dict) -> dict:
    if not isinstance(settings, dict):
        raise SettingsError(f"settings must be a JSON object, got {type(settings).__name__}")
    runner = RUNNERS.get(kind)
    if runner is None:
        raise SettingsError(f"job kind {kind!r} cannot run in this version (no runner for it)")
    return runner.validate(settings)
