"""Round 3 of the authors' protocol, PRE-REGISTERED: the round that settles Algorithm 2.

    .venv/bin/python scripts/authors_round3.py --out rl/results/authors-round3            # resume
    .venv/bin/python scripts/authors_round3.py --out rl/results/authors-round3 --report-only
    .venv/bin/python scripts/authors_round3.py --list                                     # the plan

Everything below (methods, seeds, decision rules, the order of the work and the report's
headline) was written and committed on 23 Dec 2026 before any run of this round (issue 23).
Nothing is tuned on its results. Changed after runs had started, and only in the report: the
wait diagnostic (23 Dec, recording only; stage B's block 0 ran before it), and on 24 Dec the
report's columns on where the episodes go, the verdicts in words, the figure and the
descriptive placing of decoded labels between stage C's oracles (:data:`DECODED_COUNTERPARTS`).
No condition, seed, rule or headline changed (``git log -p scripts/authors_round3.py``).

Seeds
-----
:data:`SEEDS`, 3000-3049, never used before (earlier rounds used 0-19). Seed ``3000 + 10 j + i``
is played with simulated subject ``S0{j+1}`` (i = 0..9): every method that needs an observer
has 50 runs on 50 distinct seeds, 10 per subject, and no feedback has the same 50 seeds, so
every comparison is **paired by seed** (:func:`rl.survival.median_ratio_interval` resamples
seeds jointly). Cap :data:`rl.reproduce.AUTHORS_CAP` (1000); runs not complete by it are
censored. The agent is the authors' exactly (:class:`rl.settings.AuthorsAgentSettings` at its
defaults: ``exploration_covariance = "first_action"``, their ``Cov_W[0]`` for every action)
unless a condition says otherwise. Shaping at the defaults of round 1 unless stated.

Stages (run in this order: B is the headline)
---------------------------------------------
**B, the primary on the authors' exact agent**: no feedback, full access (decoded labels),
primary_20 (the pre-registered primary variant, advantage-only r_a, K = 20) and
primary_20_coverage, 50 seeds each. *Rule*: the primary is **confirmed** if primary_20's
paired 95 % interval of ``speedup_vs_no_feedback`` has its lower bound above 1.5. The goal
(reported, not a rule): a median of at least 2.25x with that lower bound above 1.5 and at least
80 % fewer queries than full access (``queries_saved_vs_full_access``, paired), for primary_20
or primary_20_coverage.

**A, Algorithm 2's sensitivity**: robust_20 (Algorithm 2 as printed) at alpha = 0.1, 0.03, 0.01,
each with J1 both ways (``log_likelihood``, the project's, and ``likelihood_sum``, the printed),
the completion check through the network's readout (theirs); robust_20 at the three alphas with
J1 ``log_likelihood`` and no feedback, through the posterior mean
(``completion_policy = "posterior_mean"``). 50 seeds each. *Rule*: under the network check,
"Algorithm 2 is slower than no feedback" **stands** only if robust_20's interval of
``speedup_vs_no_feedback`` (paired against stage B's no feedback) lies below 1 (high < 1) at
every alpha, for each J1; otherwise it is **restated** with the alphas (and J1) it holds for; a
condition whose interval lies above 1 is reported as faster. Under the posterior-mean check the
same rule, against no feedback under that check.

**C, the error structure**: robust_20 and primary_20 from a flip oracle at the decoded labels'
accuracy (:data:`P_DECODED` = 0.83, the mean label accuracy of round 1's decoded labels, 0.827,
measured before this round), once with errors fixed per state-action pair
(``flip_errors = "per_pair"``) and once with independent flips; 50 seeds each. *Rule*, per
method: the hypothesis "decoder errors that depend on the state-action pair are what slow
Algorithm 2 on decoded labels" is **supported** if the ratio ``median(per_pair) /
median(independent)`` (paired) has its lower bound above 1, **contradicted** if its upper bound
is below 1, otherwise **undecided**.

Resumable
---------
The work is cut into units (one condition x one block of 10 seeds); a unit's runs are saved in
``OUT/runs/<unit>.json`` as soon as its sweep ends (a sweep trains :data:`UNITS_PER_SWEEP` units
together, batched), and a unit already saved is never run again: an interrupted session resumes
with the same command. The report (``report.md``, ``results.json``, ``fig_speedups.png``) covers
the units saved so far; a stage's verdict is given only when all its units are saved.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

logger = logging.getLogger("authors_round3")

SEEDS = tuple(range(3000, 3050))
"""The round's RL seeds (never used before this round)."""
BLOCK = 10
"""Seeds per block; block j is played with subject ``COHORT[j]``."""
ALPHAS = (0.1, 0.03, 0.01)
"""Stage A's soft-Q temperatures (0.1: the default every earlier round used)."""
J1_FORMS = ("log_likelihood", "likelihood_sum")
P_DECODED = 0.83
"""Stage C's oracle accuracy: round 1's decoded labels were right 0.827 of the time (mean)."""
SPEEDUP_FLOOR = 1.5
"""Stage B's rule: primary_20's lower bound of ``speedup_vs_no_feedback`` above this."""
GOAL_SPEEDUP, GOAL_QUERIES_SAVED = 2.25, 0.80
UNITS_PER_SWEEP = 4
"""Units trained together in one sweep (batched), then saved."""
STAGE_ORDER = ("B", "A", "C")
DECODED_COUNTERPARTS = {
    "robust_20": "A:robust_20 alpha=0.1 j1=log_likelihood check=network",
    "primary_20": "B:primary_20",
}
"""Stage C's methods on decoded labels with the same settings (shaping defaults, network
check): the report places them between the two oracles. Descriptive, added on 24 Dec 2026
after the round ran, not one of its rules."""

HEADLINE = (
    "On the authors' exact agent (their exploration term, Cov_W[0] for every action), the "
    "pre-registered primary variant primary_20 completes in {p20} episodes against {nf} for no "
    "feedback: {speedup} faster (paired by seed, 50 seeds), with {saved} fewer queries than full "
    "access. Rule (lower bound above 1.5): {verdict}."
)
"""The report's headline, filled from stage B's numbers."""


def _blocks() -> list[tuple[int, str, tuple[int, ...]]]:
    from rl.reproduce import COHORT

    return [(j, COHORT[j], SEEDS[j * BLOCK : (j + 1) * BLOCK]) for j in range(len(SEEDS) // BLOCK)]


def conditions() -> dict[str, dict[str, Any]]:
    """Condition name -> ``{"stage", "settings"(block, subject, seeds) -> Settings, "baseline",
    "role"}``, in the pre-registered order of the work."""
    from rl.reproduce import AUTHORS_CAP
    from rl.settings import (
        PRIMARY_METHOD,
        AuthorsAgentSettings,
        FeedbackSettings,
        Settings,
        ShapingSettings,
    )

    agent = AuthorsAgentSettings()
    assert agent.exploration_covariance == "first_action"
    mean_check = dataclasses.replace(agent, completion_policy="posterior_mean")
    base = Settings(protocol="authors", max_episodes=AUTHORS_CAP, authors=agent, n_trajectories=20)
    decoded = lambda subject: FeedbackSettings(kind="simulated_subject", subject=subject)  # noqa: E731
    out: dict[str, dict[str, Any]] = {}

    def add(name, stage, make, baseline="B:no_feedback", role=""):
        out[name] = {"stage": stage, "make": make, "baseline": baseline, "role": role}

    # Stage B
    add("B:no_feedback", "B", lambda sub: base.replace(method="no_feedback"), None, "baseline")
    add(
        "B:full_access",
        "B",
        lambda sub: base.replace(method="full_access", feedback=decoded(sub)),
        role="queries baseline",
    )
    add(
        "B:primary_20",
        "B",
        lambda sub: base.replace(method=PRIMARY_METHOD, feedback=decoded(sub)),
        role="headline",
    )
    add(
        "B:primary_20_coverage",
        "B",
        lambda sub: base.replace(
            method=PRIMARY_METHOD,
            feedback=decoded(sub),
            shaping=ShapingSettings(trajectory_selection="coverage"),
        ),
    )
    # Stage A, network check first, then the posterior-mean check
    for alpha in ALPHAS:
        for j1 in J1_FORMS:
            shaping = ShapingSettings(alpha=alpha, j1=j1)
            add(
                f"A:robust_20 alpha={alpha:g} j1={j1} check=network",
                "A",
                lambda sub, sh=shaping: base.replace(
                    method="robust", feedback=decoded(sub), shaping=sh
                ),
            )
    add(
        "A:no_feedback check=posterior_mean",
        "A",
        lambda sub: base.replace(method="no_feedback", authors=mean_check),
        None,
        "baseline",
    )
    for alpha in ALPHAS:
        shaping = ShapingSettings(alpha=alpha)
        add(
            f"A:robust_20 alpha={alpha:g} j1=log_likelihood check=posterior_mean",
            "A",
            lambda sub, sh=shaping: base.replace(
                method="robust", feedback=decoded(sub), shaping=sh, authors=mean_check
            ),
            baseline="A:no_feedback check=posterior_mean",
        )
    # Stage C
    for method, label in (("robust", "robust_20"), (PRIMARY_METHOD, "primary_20")):
        for errors in ("per_pair", "independent"):
            fb = FeedbackSettings(kind="flip_oracle", accuracy=P_DECODED, flip_errors=errors)
            add(
                f"C:{label} oracle p={P_DECODED:g} errors={errors}",
                "C",
                lambda sub, m=method, f=fb: base.replace(method=m, feedback=f),
            )
    return out


def units() -> list[tuple[str, str, Any]]:
    """``(unit id, condition, Settings)`` in the order of the work: stage B, then A, then C;
    within a stage, block by block (every condition of block 0, then block 1, ...), so that a
    partial stage is balanced across subjects."""
    conds = conditions()
    out = []
    for stage in STAGE_ORDER:
        names = [n for n, c in conds.items() if c["stage"] == stage]
        for j, subject, seeds in _blocks():
            for name in names:
                s = conds[name]["make"](subject).replace(seeds=seeds, name=f"{name} {subject}")
                uid = f"{name}-block{j}".replace(":", "_").replace(" ", "_").replace("=", "")
                out.append((uid, name, s))
    return out


def run(out: Path, workers: int, max_sweeps: int | None) -> None:
    """Train every unit not saved yet, :data:`UNITS_PER_SWEEP` at a time, saving each."""
    from rl.labels import shared_labels
    from rl.reproduce import labels_stage
    from rl.sweep import run_sweep

    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    todo = [u for u in units() if not (runs_dir / f"{u[0]}.json").exists()]
    logger.info("round 3: %d of %d units to run", len(todo), len(units()))
    sweeps = 0
    # Labels are a cache (deterministic from the settings), kept out of git under var/.
    with shared_labels(ROOT / "var" / "round3-labels-cache"):
        while todo and (max_sweeps is None or sweeps < max_sweeps):
            batch, todo = todo[:UNITS_PER_SWEEP], todo[UNITS_PER_SWEEP:]
            started = time.perf_counter()
            settings = [s for _, _, s in batch]
            labels = labels_stage(settings, workers, show_progress=False)
            results = run_sweep(
                settings, workers, show_progress=False, description="round 3", max_members=96
            )
            wall = time.perf_counter() - started
            for (uid, name, _), result in zip(batch, results, strict=True):
                path = runs_dir / f"{uid}.json"
                partial = path.with_suffix(".json.partial")
                partial.write_text(
                    json.dumps(
                        {
                            "unit": uid,
                            "condition": name,
                            "sweep_wall_s": wall,
                            "sweep_units": [u for u, _, _ in batch],
                            "workers": workers,
                            "label_jobs_in_sweep": len(labels),
                            "result": result.to_dict(),
                        }
                    )
                )
                partial.replace(path)
            logger.info(
                "saved %s in %.0f s (%d runs)",
                ", ".join(u for u, _, _ in batch),
                wall,
                sum(len(s.seeds) for s in settings),
            )
            sweeps += 1
            report(out)


def _interval_text(iv: dict | None, unit: str = "x") -> str:
    from rl.survival import format_ratio

    return format_ratio(iv, unit="%", scale=100) if unit == "%" else format_ratio(iv)


def report(out: Path) -> Path:
    """``report.md``, ``results.json`` and ``fig_speedups.png`` from the saved units."""
    from rl.result import Result
    from rl.survival import (
        complete_episode_summary,
        median_ratio_interval,
        query_saving_interval,
    )

    conds = conditions()
    all_units = units()
    saved: dict[str, list] = {name: [] for name in conds}
    expected: dict[str, int] = {name: 0 for name in conds}
    walls = 0.0
    for uid, name, _ in all_units:
        expected[name] += 1
        path = out / "runs" / f"{uid}.json"
        if path.exists():
            data = json.loads(path.read_text())
            saved[name].append(Result.from_dict(data["result"]))
            walls += data["sweep_wall_s"] / len(data["sweep_units"])

    def arm(name):
        runs = [
            (r, s) for res in saved[name] for r, s in zip(res.runs, res.settings.seeds, strict=True)
        ]
        cap = saved[name][0].settings.max_episodes if saved[name] else 1000
        times = [float(r.complete_episode if r.completed else cap) for r, _ in runs]
        return {
            "times": times,
            "completed": [bool(r.completed) for r, _ in runs],
            "seeds": [int(s) for _, s in runs],
            "queries": [float(r.queries) for r, _ in runs],
            "complete": [r.complete_episode if r.completed else None for r, _ in runs],
            "cap": cap,
        }

    def restricted(a, seeds):
        keep = [i for i, s in enumerate(a["seeds"]) if s in seeds]
        return {k: [v[i] for i in keep] if isinstance(v, list) else v for k, v in a.items()}

    entries: dict[str, Any] = {}
    for name, cond in conds.items():
        a = arm(name)
        complete_units = len(saved[name]) == expected[name]
        entry: dict[str, Any] = {
            "stage": cond["stage"],
            "units_saved": len(saved[name]),
            "units_expected": expected[name],
            "complete": complete_units,
            "n_runs": len(a["times"]),
        }
        if a["times"]:
            entry["complete_episode"] = complete_episode_summary(a["complete"], a["cap"])
            entry["queries_mean"] = sum(a["queries"]) / len(a["queries"])
        wait = _wait_diagnostic(saved[name])
        if wait:
            entry["check_wait_diagnostic"] = wait
        base = cond["baseline"]
        if a["times"] and base and arm(base)["times"]:
            b = arm(base)
            shared = set(a["seeds"]) & set(b["seeds"])
            a_s, b_s = restricted(a, shared), restricted(b, shared)
            entry["speedup_vs_no_feedback"] = median_ratio_interval(
                (b_s["times"], b_s["completed"]),
                (a_s["times"], a_s["completed"]),
                b_s["seeds"],
                a_s["seeds"],
            )
            entry["speedup_vs_no_feedback"]["baseline"] = base
            entry["speedup_vs_no_feedback"]["n_seeds"] = len(shared)
        fa = arm("B:full_access")
        if a["times"] and any(a["queries"]) and fa["times"] and name != "B:full_access":
            shared = set(a["seeds"]) & set(fa["seeds"])
            a_s, f_s = restricted(a, shared), restricted(fa, shared)
            if a_s["queries"] and f_s["queries"]:
                entry["queries_saved_vs_full_access"] = query_saving_interval(
                    a_s["queries"], f_s["queries"], a_s["seeds"], f_s["seeds"]
                )
        entries[name] = entry

    for label in ("robust_20", "primary_20"):
        pp = arm(f"C:{label} oracle p={P_DECODED:g} errors=per_pair")
        ind = arm(f"C:{label} oracle p={P_DECODED:g} errors=independent")
        shared = set(pp["seeds"]) & set(ind["seeds"])
        if shared:
            pp, ind = restricted(pp, shared), restricted(ind, shared)
            entries[f"C:{label} oracle p={P_DECODED:g} errors=per_pair"][
                "per_pair_vs_independent"
            ] = median_ratio_interval(
                (pp["times"], pp["completed"]),
                (ind["times"], ind["completed"]),
                pp["seeds"],
                ind["seeds"],
            )
    # Descriptive, added after the round ran (not a rule): decoded labels of the same method
    # and settings against each oracle, paired by seed, to place decoded labels between them.
    for label, decoded_name in DECODED_COUNTERPARTS.items():
        dec = arm(decoded_name)
        for errors in ("per_pair", "independent"):
            name = f"C:{label} oracle p={P_DECODED:g} errors={errors}"
            orc = arm(name)
            shared = set(dec["seeds"]) & set(orc["seeds"])
            if shared:
                d_s, o_s = restricted(dec, shared), restricted(orc, shared)
                entries[name]["decoded_over_this_oracle"] = {
                    **median_ratio_interval(
                        (d_s["times"], d_s["completed"]),
                        (o_s["times"], o_s["completed"]),
                        d_s["seeds"],
                        o_s["seeds"],
                    ),
                    "decoded": decoded_name,
                    "descriptive": True,
                }
    verdicts = _verdicts(entries)
    data = {
        "round": 3,
        "preregistered_in": "scripts/authors_round3.py",
        "seeds": list(SEEDS),
        "stage_order": list(STAGE_ORDER),
        "conditions": entries,
        "verdicts": verdicts,
        "wall_s_saved_units": walls,
    }
    (out / "results.json").write_text(json.dumps(data, indent=1, default=str))
    (out / "report.md").write_text(_markdown(entries, verdicts, walls))
    _figure(entries, out / "fig_speedups.png")
    return out / "report.md"


def _wait_diagnostic(results) -> dict[str, Any] | None:
    """The completion wait, from the runs' ``info["check_diagnostic"]``
    (:func:`rl.authors_bdqn.greedy_check_failures` at every episode the check ran): over the
    failed checks, the mean number of failing cells and the shares of those that end pushing
    into a wall, in a two-cycle or in a longer loop; the mean beta and mean shaping per step
    over those episodes; the median number of failed checks per run. Where the episodes go:
    of the runs of units that recorded the diagnostic (a unit whose runs record none ran
    before it existed: stage B's block 0), how many reached the 32-win streak (a run that
    never did records no check), the median episode of its first check (the streak reached)
    and, over completed runs, the median wait from there to completion (0: the first check
    passed), with the mean share of the wait's episodes lost (over runs that waited); the
    median beta at a run's first failed check and at its passing check."""
    import numpy as np

    failed, per_run, streak_at, waits, lost, diagnosed = [], [], [], [], [], 0
    beta_first_failed, beta_at_pass = [], []
    for res in results:
        if not any("check_diagnostic" in r.info for r in res.runs):
            continue
        diagnosed += len(res.runs)
        for r in res.runs:
            if "check_diagnostic" not in r.info:
                continue
            record = r.info["check_diagnostic"]
            checks = [d for d in record if d["failing_cells"] > 0]
            per_run.append(len(checks))
            failed.extend(checks)
            streak_at.append(record[0]["episode"])
            if checks:
                beta_first_failed.append(checks[0]["beta"])
            passed = [d for d in record if d["failing_cells"] == 0]
            if passed:
                beta_at_pass.append(passed[0]["beta"])
            if r.completed:
                waits.append(r.complete_episode - record[0]["episode"])
                # the episodes after the first check up to completion; a loss there breaks
                # the streak, and the check runs again only after 32 more wins
                after = r.successes[record[0]["episode"] : r.complete_episode]
                if after:
                    lost.append(1.0 - float(np.mean(after)))
    if not per_run:
        return None
    cells = sum(d["failing_cells"] for d in failed)
    return {
        "n_runs": len(per_run),
        "n_runs_diagnosed": diagnosed,
        "streak_episode_median": float(np.median(streak_at)),
        "wait_median": float(np.median(waits)) if waits else None,
        "wait_lost_share_mean": float(np.mean(lost)) if lost else None,
        "beta_first_failed_median": (
            float(np.median(beta_first_failed)) if beta_first_failed else None
        ),
        "beta_at_pass_median": float(np.median(beta_at_pass)) if beta_at_pass else None,
        "failed_checks_per_run_median": float(np.median(per_run)),
        "failing_cells_mean": cells / len(failed) if failed else 0.0,
        "share_wall": sum(d["wall"] for d in failed) / cells if cells else None,
        "share_two_cycle": sum(d["two_cycle"] for d in failed) / cells if cells else None,
        "share_longer_loop": sum(d["longer_loop"] for d in failed) / cells if cells else None,
        "beta_mean": float(np.mean([d["beta"] for d in failed])) if failed else None,
        "shaping_mean": float(np.mean([d["shaping_mean"] for d in failed])) if failed else None,
    }


def _stage_done(entries, stage):
    return all(
        e["complete"] and e["units_expected"] > 0 for e in entries.values() if e["stage"] == stage
    )


def _verdicts(entries: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if _stage_done(entries, "B"):
        p20 = entries["B:primary_20"]["speedup_vs_no_feedback"]
        confirmed = p20["low"] is not None and p20["low"] > SPEEDUP_FLOOR
        goal = {}
        for name in ("B:primary_20", "B:primary_20_coverage"):
            sp = entries[name]["speedup_vs_no_feedback"]
            q = entries[name].get("queries_saved_vs_full_access") or {}
            goal[name] = bool(
                sp["median"] is not None
                and sp["median"] >= GOAL_SPEEDUP
                and sp["low"] is not None
                and sp["low"] > SPEEDUP_FLOOR
                and q.get("median") is not None
                and q["median"] >= GOAL_QUERIES_SAVED
            )
        out["B"] = {"primary_confirmed": confirmed, "goal_met": goal}
    else:
        out["B"] = "not finished: no verdict"
    if _stage_done(entries, "A"):
        a = {}
        for check, forms in (("network", J1_FORMS), ("posterior_mean", ("log_likelihood",))):
            for j1 in forms:
                slower, faster = [], []
                for alpha in ALPHAS:
                    sp = entries[f"A:robust_20 alpha={alpha:g} j1={j1} check={check}"][
                        "speedup_vs_no_feedback"
                    ]
                    if sp["high"] is not None and sp["high"] < 1:
                        slower.append(alpha)
                    if sp["low"] is not None and sp["low"] > 1:
                        faster.append(alpha)
                a[f"{check} j1={j1}"] = {
                    "slower_stands": len(slower) == len(ALPHAS),
                    "slower_at_alpha": slower,
                    "faster_at_alpha": faster,
                }
        out["A"] = a
    else:
        out["A"] = "not finished: no verdict"
    if _stage_done(entries, "C"):
        c = {}
        for label in ("robust_20", "primary_20"):
            ratio = entries[f"C:{label} oracle p={P_DECODED:g} errors=per_pair"][
                "per_pair_vs_independent"
            ]
            if ratio["low"] is not None and ratio["low"] > 1:
                verdict = "supported"
            elif ratio["high"] is not None and ratio["high"] < 1:
                verdict = "contradicted"
            else:
                verdict = "undecided"
            c[label] = {"per_pair_over_independent": ratio, "hypothesis": verdict}
        out["C"] = c
    else:
        out["C"] = "not finished: no verdict"
    return out


def verdict_sentence(stage: str, verdict: Any) -> str:
    """One stage's verdict (from :func:`_verdicts`) in words, as its rule is written."""
    if not isinstance(verdict, dict):
        return "not finished: no verdict."
    if stage == "B":
        goal = [n.split(":")[1] for n, met in verdict["goal_met"].items() if met]
        return (
            "the primary is "
            + ("**confirmed**" if verdict["primary_confirmed"] else "**not confirmed**")
            + "; the goal is "
            + (f"met by {', '.join(goal)}." if goal else "met by neither variant.")
        )
    if stage == "A":

        def alphas(xs):
            return ", ".join(f"{a:g}" for a in xs)

        parts = []
        for key, v in verdict.items():
            check, j1 = key.split(" j1=")
            where = f"{check.replace('_', '-')} check, J1 = {j1}"
            if v["slower_stands"]:
                text = '"Algorithm 2 is slower than no feedback" **stands** (every alpha)'
            else:
                text = '"Algorithm 2 is slower" **does not stand**: ' + (
                    f"slower at alpha {alphas(v['slower_at_alpha'])} only"
                    if v["slower_at_alpha"]
                    else "slower at no alpha"
                )
                neither = [
                    a for a in ALPHAS if a not in v["slower_at_alpha"] + v["faster_at_alpha"]
                ]
                if neither:
                    text += f"; not distinguishable from no feedback at alpha {alphas(neither)}"
            if v["faster_at_alpha"]:
                text += f"; **faster** at alpha {alphas(v['faster_at_alpha'])}"
            parts.append(f"{where}: {text}.")
        return "".join(f"\n  - {part}" for part in parts)
    parts = [
        f"{label}: the per-pair hypothesis is **{v['hypothesis']}** "
        f"(per-pair / independent {_interval_text(v['per_pair_over_independent'])})"
        for label, v in verdict.items()
    ]
    return "; ".join(parts) + "."


def _markdown(entries, verdicts, walls) -> str:
    lines = ["# Round 3 of the authors' protocol (pre-registered)", ""]
    lines.append(
        "Pre-registered in `scripts/authors_round3.py` (methods, seeds 3000-3049, rules and this "
        "headline, committed before any run). Kaplan-Meier medians [bootstrap 95 %]; ratios "
        "with paired-by-seed bootstrap intervals (`rl.survival.median_ratio_interval`)."
    )
    lines.append("")
    if isinstance(verdicts["B"], dict):
        p20 = entries["B:primary_20"]
        nf = entries["B:no_feedback"]["complete_episode"]
        lines.append(
            "**Headline.** "
            + HEADLINE.format(
                p20=_median_text(p20["complete_episode"]),
                nf=_median_text(nf),
                speedup=_interval_text(p20["speedup_vs_no_feedback"]),
                saved=_interval_text(p20.get("queries_saved_vs_full_access"), "%"),
                verdict="confirmed" if verdicts["B"]["primary_confirmed"] else "not confirmed",
            )
        )
    else:
        lines.append("**Headline.** Stage B has not finished: no verdict yet.")
    lines += ["", "## Verdicts (stages finished in full only)", ""]
    for stage in STAGE_ORDER:
        lines.append(f"- Stage {stage}: {verdict_sentence(stage, verdicts[stage])}")
        lines.append(f"  (`{json.dumps(verdicts[stage])}`)")
    lines += [
        "",
        "## Conditions",
        "",
        "| condition | units | runs | completed | median [95 %] | speed-up vs no feedback "
        "| fewer queries than full access |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, e in entries.items():
        ce = e.get("complete_episode")
        lines.append(
            f"| {name} | {e['units_saved']}/{e['units_expected']} | {e['n_runs']} | "
            f"{ce['n_completed'] if ce else '-'} | {_median_text(ce) if ce else '-'} | "
            f"{_interval_text(e.get('speedup_vs_no_feedback')) if 'speedup_vs_no_feedback' in e else '-'} | "
            f"{_interval_text(e.get('queries_saved_vs_full_access'), '%') if 'queries_saved_vs_full_access' in e else '-'} |"
        )
    placed = {
        n: e["decoded_over_this_oracle"]
        for n, e in entries.items()
        if "decoded_over_this_oracle" in e
    }
    if placed:
        lines += [
            "",
            "## Decoded labels between the two oracles (descriptive, not a pre-registered rule)",
            "",
            "Median complete episode on decoded labels (same method and settings) over the "
            "oracle's, paired by seed: above 1, decoded labels are slower than that oracle.",
            "",
            "| oracle | decoded labels | decoded / oracle [95 %, paired] |",
            "|---|---|---|",
        ]
        for n, iv in placed.items():
            lines.append(f"| {n} | {iv['decoded']} | {_interval_text(iv)} |")
    waits = {
        n: e["check_wait_diagnostic"] for n, e in entries.items() if "check_wait_diagnostic" in e
    }
    if waits:
        lines += [
            "",
            "## The completion wait, measured (every episode whose greedy check ran and failed)",
            "",
            "Runs: those that reached the 32-win streak, of the runs that recorded the "
            "diagnostic (stage B's block 0 ran before it existed). Streak: the median episode "
            "of the first check; wait: median episodes from there to completion (completed "
            "runs). Beta is the schedule 3 exp(-e / 80) of the episode e (recorded for every "
            "method, used only by shaping): its columns say when the checks came, not why.",
            "",
            "| condition | runs | streak (median) | wait (median) | lost in the wait "
            "| failed checks per run (median) | failing cells (mean) "
            "| into a wall | two-cycle | longer loop | beta (mean) "
            "| beta at the first failed check / at the pass (medians) "
            "| shaping per step (mean) |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]

        def pct(v):
            return "-" if v is None else f"{100 * v:.0f} %"

        def num(v, d=3):
            return "-" if v is None else f"{v:.{d}f}"

        for n, w in waits.items():
            lines.append(
                f"| {n} | {w['n_runs']}/{w['n_runs_diagnosed']} "
                f"| {w['streak_episode_median']:g} | {'-' if w['wait_median'] is None else format(w['wait_median'], 'g')} "
                f"| {pct(w['wait_lost_share_mean'])} "
                f"| {w['failed_checks_per_run_median']:g} "
                f"| {w['failing_cells_mean']:.1f} | {pct(w['share_wall'])} "
                f"| {pct(w['share_two_cycle'])} | {pct(w['share_longer_loop'])} "
                f"| {num(w['beta_mean'], 2)} "
                f"| {num(w['beta_first_failed_median'], 2)} / {num(w['beta_at_pass_median'], 2)} "
                f"| {num(w['shaping_mean'])} |"
            )
    remaining = [n for n, e in entries.items() if not e["complete"]]
    lines += [
        "",
        f"Training time of the saved units: {walls:.0f} s (wall, shared 2-core machine).",
        "",
        "Not finished: " + (", ".join(remaining) if remaining else "nothing") + ".",
        "Resume: `nice -n 10 .venv/bin/python scripts/authors_round3.py --out "
        "rl/results/authors-round3`.",
        "",
    ]
    return "\n".join(lines)


def _median_text(ce: dict | None) -> str:
    if not ce or ce.get("median") is None:
        return "> cap"

    def b(v):
        return "> cap" if v is None else f"{v:.0f}"

    return f"{ce['median']:.0f} [{b(ce['median_low'])}, {b(ce['median_high'])}]"


def _figure(entries, path: Path) -> None:
    """Two panels, one row per condition in the plan's order: the speed-up over no feedback
    with its paired 95 % interval (log scale: a ratio), and where the episodes go (the median
    episode the 32-win streak is first reached, then the median wait to completion)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(entries)[::-1]  # the plan's first condition on top
    colours = {"A": "tab:orange", "B": "tab:blue", "C": "tab:purple"}
    fig, (ax, ax2) = plt.subplots(
        1, 2, figsize=(12, 0.32 * len(names) + 1.6), sharey=True,
        gridspec_kw={"width_ratios": [3, 2]},
    )  # fmt: skip
    for i, name in enumerate(names):
        e, colour = entries[name], colours[entries[name]["stage"]]
        sp = e.get("speedup_vs_no_feedback")
        if sp and sp["median"] is not None:
            lo = sp["low"] if sp["low"] is not None else sp["median"]
            hi = sp["high"] if sp["high"] is not None else sp["median"]
            ax.plot([max(lo, 0.05), hi], [i, i], color=colour)
            ax.plot([sp["median"]], [i], "o", color=colour)
        w = e.get("check_wait_diagnostic")
        if w:
            wait = w["wait_median"] or 0.0
            ax2.barh(i, w["streak_episode_median"], color=colour, alpha=0.45)
            ax2.barh(i, wait, left=w["streak_episode_median"], color=colour)
    ax.axvline(1.0, color="grey", lw=1)
    ax.axvline(SPEEDUP_FLOOR, color="tab:green", lw=1, ls="--", label="stage B's floor (1.5)")
    ax.set_xscale("log")
    ticks = [0.25, 0.5, 1, 1.5, 2, 3]
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.minorticks_off()
    ax.set_yticks(range(len(names)), names, fontsize=7)
    ax.set_xlabel("speed-up vs no feedback under the same check [paired 95 %]")
    ax.legend(loc="lower right", fontsize=7)
    ax2.set_xlabel("median episodes: to the streak, then the wait")
    ax2.set_xlim(0, None)
    fig.suptitle("Round 3 of the authors' protocol (50 seeds a condition)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "rl/results/authors-round3"))
    parser.add_argument("--workers", type=int, default=2, help="processes (2 at most here)")
    parser.add_argument("--max-sweeps", type=int, default=None, help="stop after this many")
    parser.add_argument("--report-only", action="store_true")
    parser.add_argument("--list", action="store_true", help="print the units and exit")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    out = Path(args.out)
    if args.list:
        for uid, _name, s in units():
            print(uid, s.label, s.feedback.label, s.seeds[0], "-", s.seeds[-1])  # noqa: T201
        return 0
    out.mkdir(parents=True, exist_ok=True)
    if not args.report_only:
        run(out, args.workers, args.max_sweeps)
    logger.info("wrote %s", report(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
