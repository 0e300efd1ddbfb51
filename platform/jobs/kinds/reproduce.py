"""Kinds ``reproduce`` and ``reproduce_decoding``: the paper reproduction as a fanned-out job.

What ``errp reproduce`` (:func:`rl.reproduce.reproduce`) does in one process pool, spread over
Celery workers instead, so adding workers (on any machine) makes it faster:

1. the parent job validates its settings into a :class:`rl.reproduce.Plan` and the list of
   experiments :func:`rl.reproduce.experiments` makes of it (stored in the job's settings);
2. it fans out into one ``reproduce_decoding`` child per decoding subject (the CV and
   zero-shot table of :func:`rl.reproduce.decoding_stage`, see :func:`run_decoding`) and one
   ``rl_run`` child per batched chunk of runs (:func:`rl.sweep.plan_chunks` with
   ``share_labels``: the runs that share labelled trajectories kept together);
3. the last child to finish queues the gather, which rebuilds each experiment's
   :class:`rl.experiment.Result` from the children's runs and writes ``report.md``,
   ``results.json`` and the figures with :func:`rl.report.write_report` into the job's files,
   plus one ``episodes-*.csv`` per experiment.

The labels stage of the CLI (every observer labels its MCTS trajectories once, into a shared
cache) has no counterpart here: workers on other machines share no folder, so each ``rl_run``
child labels its runs' trajectories itself, in a cache shared by the runs it trains
(``rl.labels.shared_labels``: without it the labels are recomputed, with the same result),
and the runs that use the same labels are put in the same child.

Settings (all optional)::

    {"protocol": "authors",      # or "errp-lab" (rl.reproduce.plan_for); default "authors"
     "quick": true,              # start from the protocol's quick plan (else its full plan)
     "n_seeds": 3, "max_episodes": 300,
     "subjects": ["S02", "S04"], "robustness_subjects": ["S02", "S04"],
     "calibration": [0.6, 0.7, 0.8, 0.9],
     "decoding": true, "decoding_subjects": [...], "decoding_actions": 300, "decoding_folds": 5,
     "overrides": {...},         # rl.settings.Settings fields applied to every experiment
                                 # (e.g. a small maze for a test); merged into nested ones
     "parts": 8}                 # RL parts (batched chunks of runs), see jobs.kinds.rl.RL_CHUNKS
"""

from __future__ import annotations

import dataclasses
import json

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
from jobs.kinds.fields import bool_field, check_typed, int_field, reject_unknown
from jobs.kinds.rl import (
    RL_BOUNDS,
    RL_CHUNKS,
    RL_LENGTHS,
    check_runs,
    gathered_results,
    rl_settings_field,
    run_parts,
)
from jobs.results import ReproductionResult

PLAN_FIELDS = {
    "n_seeds": (1, 50),
    "max_episodes": (1, 5000),
    "decoding_actions": (40, 2000),
    "decoding_folds": (2, 20),
}
SUBJECT_FIELDS = ("subjects", "robustness_subjects", "decoding_subjects")
KNOWN = {
    "protocol",
    "quick",
    "calibration",
    "decoding",
    "overrides",
    "parts",
    *PLAN_FIELDS,
    *SUBJECT_FIELDS,
}


def _merge(base: dict, changes: dict) -> dict:
    """``changes`` over ``base``, recursively for nested settings (never inside env_kwargs)."""
    out = dict(base)
    for key, value in changes.items():
        nested = isinstance(value, dict) and isinstance(base.get(key), dict)
        out[key] = _merge(base[key], value) if nested and key != "env_kwargs" else value
    return out


def plan_from_settings(settings: dict):
    """The :class:`rl.reproduce.Plan` a reproduce job's settings describe."""
    from rl.reproduce import plan_for

    plan = plan_for(settings.get("protocol", "authors"), settings.get("quick", True))
    changes = {k: settings[k] for k in PLAN_FIELDS if k in settings}
    changes.update({k: tuple(settings[k]) for k in SUBJECT_FIELDS if k in settings})
    if "calibration" in settings:
        changes["calibration"] = tuple(float(p) for p in settings["calibration"])
    return dataclasses.replace(plan, **changes)


def validate(settings: dict) -> dict:
    from eeg.simulate import cohort
    from rl.reproduce import experiments
    from rl.settings import PROTOCOLS, Settings

    # "plan" and "experiments" are what validation adds; given back (a copy of a stored
    # job's settings) they are recomputed from the rest, never trusted.
    settings = {k: v for k, v in settings.items() if k not in ("plan", "experiments")}
    reject_unknown(settings, KNOWN)
    clean: dict = {"parts": int_field(settings, "parts", RL_CHUNKS, 1, 256)}
    protocol = settings.get("protocol", "authors")
    if protocol not in PROTOCOLS:
        raise SettingsError(
            f"settings.protocol must be one of {', '.join(PROTOCOLS)}, got {protocol!r}"
        )
    clean["protocol"] = protocol
    for name in ("quick", "decoding"):
        clean[name] = bool_field(settings, name, True)
    for name, (low, high) in PLAN_FIELDS.items():
        if name in settings:
            clean[name] = int_field(settings, name, 0, low, high)
    known_subjects = {s.subject_id for s in cohort()}
    for name in SUBJECT_FIELDS:
        if name in settings:
            value = settings[name]
            if not isinstance(value, list) or not all(isinstance(s, str) for s in value):
                raise SettingsError(f"settings.{name} must be a list of subject ids")
            if len(value) > 50:
                raise SettingsError(f"settings.{name}: at most 50 subjects")
            bad = sorted(set(value) - known_subjects)
            if bad:
                raise SettingsError(
                    f"settings.{name}: no simulated subject {', '.join(bad)} "
                    f"(the cohort is {', '.join(sorted(known_subjects))})"
                )
            clean[name] = list(value)
    if "calibration" in settings:
        value = settings["calibration"]
        if (
            not isinstance(value, list)
            or not 1 <= len(value) <= 20
            or not all(
                isinstance(p, int | float) and not isinstance(p, bool) and 0.5 <= p <= 1.0
                for p in value
            )
        ):
            raise SettingsError(
                "settings.calibration must list 1 to 20 label accuracies in [0.5, 1]"
            )
        clean["calibration"] = [float(p) for p in value]
    overrides = settings.get("overrides", {})
    if not isinstance(overrides, dict):
        raise SettingsError("settings.overrides must be an object of rl.settings.Settings fields")
    check_typed(Settings, overrides, "settings.overrides", bounds=RL_BOUNDS, lengths=RL_LENGTHS)
    clean["overrides"] = overrides
    plan = plan_from_settings(clean)
    clean_experiments = []
    for experiment in experiments(plan):
        merged = _merge(experiment.to_dict(), overrides)
        clean_experiments.append(rl_settings_field(merged, "settings.overrides"))
    check_runs(clean_experiments, "settings.n_seeds")
    clean["plan"] = dataclasses.asdict(plan)
    clean["experiments"] = clean_experiments
    return clean


def plan(settings: dict) -> list[Part]:
    """One ``reproduce_decoding`` part per decoding subject, then the ``rl_run`` parts (the
    runs that label the same trajectories in one part: workers share no label folder)."""
    parts: list[Part] = []
    if settings["decoding"]:
        for index, subject in enumerate(settings["plan"]["decoding_subjects"]):
            parts.append(
                Part(
                    "reproduce_decoding",
                    {"plan": settings["plan"], "subject": subject, "index": index},
                )
            )
    return parts + run_parts(settings["experiments"], settings["parts"], share_labels=True)


def gather(settings: dict, parts: list[FinishedPart], context: GatherContext) -> ReproductionResult:
    """Write the reproduction's report (``report.md``, ``results.json``, figures, one
    ``episodes-*.csv`` per experiment) into the job's files; the result is ``results.json``."""
    import time

    from rl.report import write_report
    from rl.reproduce import decoding_summary
    from rl.result import write_episodes_csv

    plan = settings["plan"]
    decoding_parts = {
        p.result["subject"]: p.result for p in parts if p.kind == "reproduce_decoding"
    }
    timings = {
        "decoding": sum(p.wall_s for p in parts if p.kind == "reproduce_decoding"),
        "rl": sum(p.wall_s for p in parts if p.kind == "rl_run"),
    }
    workers = {p.worker for p in parts}  # host:pid of the processes that ran the parts
    if decoding_parts:
        per_subject = {
            s: {k: decoding_parts[s][k] for k in ("within", "zero_shot")}
            for s in plan["decoding_subjects"]
            if s in decoding_parts
        }
        decoding = decoding_summary(
            per_subject, plan["decoding_actions"], plan["decoding_folds"], timings["decoding"]
        )
    else:
        decoding = {"available": False, "reason": "skipped (settings.decoding is false)"}
    results = gathered_results(settings["experiments"], parts)
    timings["total"] = time.time() - context.started_at
    meta = {
        "plan": plan,
        "workers": len(workers),
        "timings_s": timings,
        "labels": [],
        "platform": {
            "job": context.job_id,
            "parts": len(parts),
            "celery_workers": sorted(w for w in workers if w),
            "timings_note": "decoding and rl are the summed wall times of the parts (they "
            "ran in parallel); total is the job's wall time",
        },
    }
    out = context.artifact_dir
    write_report(out, results, decoding, meta)
    for result in results:
        s = result.settings
        name = f"episodes-{s.label}-{s.feedback.label}".replace(":", "_").replace("/", "_")
        write_episodes_csv(result.runs, out / f"{name}.csv", s.label)
    return json.loads((out / "results.json").read_text())


# --- the decoding part ---------------------------------------------------------------------


def validate_decoding(settings: dict) -> dict:
    if (
        set(settings) != {"plan", "subject", "index"}
        or not isinstance(settings["plan"], dict)
        or not isinstance(settings["subject"], str)
        or isinstance(settings["index"], bool)
        or not isinstance(settings["index"], int)
    ):
        raise SettingsError(
            "settings must be {'plan': <rl.reproduce.Plan as JSON>, 'subject': id, 'index': i}"
        )
    return settings


def run_decoding(settings: dict, context: RunContext) -> dict:
    """One subject's part of the reproduction's decoding stage
    (:func:`rl.reproduce.decoding_subject`), run in the worker itself: ``decoding_stage``
    runs its subjects in a process pool, which a Celery worker's (daemonic) process may not
    start."""
    from rl.reproduce import decoding_subject

    plan = settings["plan"]
    part = decoding_subject(
        settings["subject"],
        settings["index"],
        plan["decoding_actions"],
        plan["decoding_folds"],
        progress=context.progress,
    )
    return {"subject": settings["subject"], **part}


SETTINGS = (
    Setting("protocol", "'authors' (the authors' 8x8 testbed and agent) or 'errp-lab'",
            default="authors"),
    Setting("quick", "start from the protocol's quick plan (minutes) instead of its full plan "
            "(hours)", default=True, example=True),
    Setting("n_seeds", "RL seeds per method and subject (1-50; default: the plan's)"),
    Setting("max_episodes", "episode cap of a run (1-5000; default: the plan's)"),
    Setting("subjects", "simulated subjects whose decoded labels train the agents "
            "(e.g. ['S02', 'S04']; default: the plan's)"),
    Setting("robustness_subjects", "subjects of the robustness comparison (default: the plan's)"),
    Setting("calibration", "label accuracies of the calibration curve, each in [0.5, 1]"),
    Setting("decoding", "reproduce the decoding results too (simulated sessions, 10-fold CV "
            "and zero-shot)", default=True),
    Setting("decoding_subjects", "subjects of the decoding part (default: the plan's)"),
    Setting("decoding_actions", "SAPs per simulated session of the decoding part (40-2000)"),
    Setting("decoding_folds", "folds of the decoding cross-validation (2-20)"),
    Setting("overrides", "rl.settings.Settings fields applied to every experiment (e.g. a "
            "small maze for a test)", default={}),
    Setting("parts", "RL parts, for several workers (1-256)", default=RL_CHUNKS),
)  # fmt: skip
KIND = JobKind("reproduce", validate, plan=plan, gather=gather, queue=RL_QUEUE, settings=SETTINGS)
DECODING_PART = JobKind(
    "reproduce_decoding", validate_decoding, run_decoding, queue=RL_QUEUE, is_part=True
)
