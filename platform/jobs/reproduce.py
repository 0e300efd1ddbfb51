"""The paper reproduction as a fanned-out job (kind ``reproduce``, on the ``rl`` queue).

What ``errp reproduce`` (:func:`rl.reproduce.reproduce`) does in one process pool, spread over
Celery workers instead, so adding workers (on any machine) makes it faster:

1. the parent job validates its settings into a :class:`rl.reproduce.Plan` and the list of
   experiments :func:`rl.reproduce.experiments` makes of it (stored in the job's settings);
2. it fans out into one ``reproduce_decoding`` child per decoding subject (the CV and
   zero-shot table of :func:`rl.reproduce.decoding_stage`, see :func:`run_decoding`) and one
   ``rl_run`` child per batched chunk of runs (:func:`reproduce_chunks`: the runs that share
   labelled trajectories kept together);
3. the last child to finish queues the gather, which rebuilds each experiment's
   :class:`rl.experiment.Result` from the children's runs and writes ``report.md``,
   ``results.json`` and the figures with :func:`rl.report.write_report` into the job's files,
   plus one ``episodes-*.csv`` per experiment.

The labels stage of the CLI (every observer labels its MCTS trajectories once, into a shared
cache) has no counterpart here: workers on other machines share no folder, so each ``rl_run``
child labels its runs' trajectories itself, in a cache shared by the runs it trains
(``rl.settings.ShapingSettings.labels_cache``: "None: ... recomputed, with the same result"),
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
     "parts": 8}                 # RL parts (batched chunks of runs), see jobs.runners.RL_CHUNKS
"""

from __future__ import annotations

import dataclasses
import json
import time

from jobs.runners import Progress, SettingsError, _int_field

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
PROTOCOLS = ("authors", "errp-lab")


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

    # "plan" and "experiments" are what validation adds; given back (a copy of a stored
    # job's settings) they are recomputed from the rest, never trusted.
    settings = {k: v for k, v in settings.items() if k not in ("plan", "experiments")}
    unknown = set(settings) - KNOWN
    if unknown:
        raise SettingsError(f"unknown settings field(s): {', '.join(sorted(unknown))}")
    from jobs.runners import RL_CHUNKS

    clean: dict = {"parts": _int_field(settings, "parts", RL_CHUNKS, 1, 256)}
    protocol = settings.get("protocol", "authors")
    if protocol not in PROTOCOLS:
        raise SettingsError(
            f"settings.protocol must be one of {', '.join(PROTOCOLS)}, got {protocol!r}"
        )
    clean["protocol"] = protocol
    for name in ("quick", "decoding"):
        value = settings.get(name, True)
        if not isinstance(value, bool):
            raise SettingsError(f"settings.{name} must be true or false, got {value!r}")
        clean[name] = value
    for name, (low, high) in PLAN_FIELDS.items():
        if name in settings:
            clean[name] = _int_field(settings, name, 0, low, high)
    known_subjects = {s.subject_id for s in cohort()}
    for name in SUBJECT_FIELDS:
        if name in settings:
            value = settings[name]
            if not isinstance(value, list) or not all(isinstance(s, str) for s in value):
                raise SettingsError(f"settings.{name} must be a list of subject ids")
            bad = sorted(set(value) - known_subjects)
            if bad:
                raise SettingsError(
                    f"settings.{name}: no simulated subject {', '.join(bad)} "
                    f"(the cohort is {', '.join(sorted(known_subjects))})"
                )
            clean[name] = list(value)
    if "calibration" in settings:
        value = settings["calibration"]
        if not isinstance(value, list) or not all(
            isinstance(p, int | float) and not isinstance(p, bool) and 0.5 <= p <= 1.0
            for p in value
        ):
            raise SettingsError("settings.calibration must list label accuracies in [0.5, 1]")
        clean["calibration"] = [float(p) for p in value]
    overrides = settings.get("overrides", {})
    if not isinstance(overrides, dict):
        raise SettingsError("settings.overrides must be an object of rl.settings.Settings fields")
    clean["overrides"] = overrides
    plan = plan_from_settings(clean)
    from rl.settings import Settings

    clean_experiments = []
    for experiment in experiments(plan, labels_cache=None):
        try:
            merged = Settings.from_dict(_merge(experiment.to_dict(), overrides))
        except (TypeError, ValueError, KeyError) as error:
            raise SettingsError(f"settings.overrides: {error}") from None
        clean_experiments.append(merged.to_dict())
    clean["plan"] = dataclasses.asdict(plan)
    clean["experiments"] = clean_experiments
    return clean


def reproduce_chunks(settings: dict) -> list[list[list[int]]]:
    """The RL parts of a reproduction: chunks of ``[experiment index, seed]``.

    Like :func:`rl.sweep.plan_chunks` (runs that can share a batched computation, at most
    ``settings.parts`` chunks per batch group and :data:`rl.sweep.MAX_MEMBERS` runs per
    chunk), but the runs of the trajectory methods that share labelled trajectories (one
    observer and seed: robust_10, robust_20, simple, no-baseline, no-beta) stay in one chunk,
    so each part labels them once (the CLI's labels stage does this in a shared folder,
    which workers on other machines do not have). Chunks are filled greedily, largest
    label group first, into the chunk with the fewest runs.
    """
    from rl.settings import TRAJECTORY_METHODS, Settings
    from rl.sweep import MAX_MEMBERS

    experiments = [Settings.from_dict(d) for d in settings["experiments"]]
    groups: dict[str, dict[tuple, list[list[int]]]] = {}
    for index, experiment in enumerate(experiments):
        for seed in experiment.seeds:
            if experiment.method in TRAJECTORY_METHODS:
                key = ("labels", json.dumps(experiment.feedback.to_dict(), sort_keys=True), seed)
            else:
                key = ("own", index, seed)
            groups.setdefault(experiment.batch_key(), {}).setdefault(key, []).append([index, seed])
    chunks: list[list[list[int]]] = []
    for by_labels in groups.values():
        total = sum(len(runs) for runs in by_labels.values())
        n = min(max(settings["parts"], -(-total // MAX_MEMBERS)), len(by_labels))
        bins: list[list[list[int]]] = [[] for _ in range(n)]
        for _key, runs in sorted(by_labels.items(), key=lambda kv: (-len(kv[1]), str(kv[0]))):
            min(bins, key=len).extend(runs)
        chunks.extend(sorted(b) for b in bins if b)
    return chunks


def fan_out_specs(settings: dict) -> list[tuple[str, dict]]:
    """The children of a reproduce job: ``(kind, settings)`` each."""
    specs: list[tuple[str, dict]] = []
    if settings["decoding"]:
        for index, subject in enumerate(settings["plan"]["decoding_subjects"]):
            specs.append(
                (
                    "reproduce_decoding",
                    {"plan": settings["plan"], "subject": subject, "index": index},
                )
            )
    experiments = settings["experiments"]
    for chunk in reproduce_chunks(settings):
        specs.append(
            (
                "rl_run",
                {
                    "runs": [[experiments[i], seed] for i, seed in chunk],
                    "indices": [i for i, _ in chunk],
                    "share_labels": True,
                },
            )
        )
    return specs


def validate_decoding(settings: dict) -> dict:
    if (
        set(settings) != {"plan", "subject", "index"}
        or not isinstance(settings["plan"], dict)
        or not isinstance(settings["subject"], str)
        or not isinstance(settings["index"], int)
    ):
        raise SettingsError(
            "settings must be {'plan': <rl.reproduce.Plan as JSON>, 'subject': id, 'index': i}"
        )
    return settings


def run_decoding(settings: dict, progress: Progress) -> dict:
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
        progress=progress,
    )
    return {"subject": settings["subject"], **part}


def decoding_summary(plan: dict, per_subject: dict, wall_time_s: float) -> dict:
    """The decoding stage's result from the subjects' parts (see
    :func:`rl.reproduce.decoding_summary`)."""
    from rl.reproduce import decoding_summary as summary

    return summary(per_subject, plan["decoding_actions"], plan["decoding_folds"], wall_time_s)


def gather(parent, children) -> tuple[dict, object]:
    """Write the report of a finished reproduction; its result and the folder of its files."""
    from jobs.services import job_artifact_dir
    from rl.experiment import Result, RunResult, write_episodes_csv
    from rl.report import write_report
    from rl.settings import Settings

    settings = parent.settings
    experiments = [Settings.from_dict(d) for d in settings["experiments"]]
    runs: dict[int, list[RunResult]] = {i: [] for i in range(len(experiments))}
    decoding_parts: dict = {}
    timings = {"decoding": 0.0, "rl": 0.0}
    workers = set()
    for child in children:
        workers.add(child.worker)  # host:pid of the process that ran the part
        wall = (
            (child.finished_at - child.started_at).total_seconds()
            if child.finished_at and child.started_at
            else 0.0
        )
        if child.kind == "reproduce_decoding":
            decoding_parts[child.result["subject"]] = child.result
            timings["decoding"] += wall
            continue
        timings["rl"] += wall
        for index, run in child.result["runs"]:
            runs[index].append(RunResult.from_dict(run))
    order = settings["plan"]["decoding_subjects"]
    decoding = (
        decoding_summary(
            settings["plan"],
            {
                s: {k: decoding_parts[s][k] for k in ("within", "zero_shot")}
                for s in order
                if s in decoding_parts
            },
            timings["decoding"],
        )
        if decoding_parts
        else {"available": False, "reason": "skipped (settings.decoding is false)"}
    )
    results = [
        Result(s, sorted(runs[i], key=lambda r: r.seed), sum(r.wall_time_s for r in runs[i]))
        for i, s in enumerate(experiments)
    ]
    started = parent.started_at or parent.created_at
    timings["total"] = time.time() - started.timestamp()
    meta = {
        "plan": settings["plan"],
        "workers": len(workers),
        "timings_s": timings,
        "labels": [],
        "platform": {
            "job": parent.pk,
            "parts": len(children),
            "celery_workers": sorted(w for w in workers if w),
            "timings_note": "decoding and rl are the summed wall times of the parts (they "
            "ran in parallel); total is the job's wall time",
        },
    }
    out = job_artifact_dir(job=parent)
    write_report(out, results, decoding, meta)
    for result in results:
        s = result.settings
        name = f"episodes-{s.label}-{s.feedback.label}".replace(":", "_").replace("/", "_")
        write_episodes_csv(result.runs, out / f"{name}.csv", s.label)
    data = json.loads((out / "results.json").read_text())
    return data, out
