"""The reproduction's outputs: ``results.json``, ``report.md`` and figures (PNG + SVG).

Curves are mean success rate over runs with a shaded band of one standard deviation (clipped
to [0, 1]), as in the paper's plots. A run that stopped at its complete episode counts with
success rate 1 afterwards; a run capped without completing keeps its last value.

Episodes to complete are survival data (:mod:`rl.survival`): every method's headline is its
Kaplan-Meier median with a bootstrap 95 % interval and its completion rate within the cap;
speed-ups are ratios of those medians. Means (runs at the cap counted at the cap, a lower
bound) are kept beside them.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rl.published import AUTHORS_RUNS, PAPER_DECODING, PAPER_RL, authors_summary
from rl.result import Result, RunResult, run_stats, summarise_runs
from rl.settings import PRIMARY_METHOD
from rl.survival import (
    complete_episode_summary,
    format_ratio,
    median_ratio_interval,
    query_saving_interval,
    speed_up,
)

logger = logging.getLogger(__name__)

METHOD_ORDER = (
    "no_feedback",
    "full_access",
    "robust_10",
    "robust_20",
    f"{PRIMARY_METHOD}_10",
    f"{PRIMARY_METHOD}_20",
    f"{PRIMARY_METHOD}_20_coverage",
    "simple_20",
    "no_baseline_20",
    "no_beta_20",
)


def ratio_intervals(
    runs: Sequence[RunResult],
    cap: int,
    no_feedback: Sequence[RunResult] | None,
    full_access: Sequence[RunResult] | None,
    nf_cap: int | None = None,
) -> dict[str, Any]:
    """``speedup_vs_no_feedback`` (ratio of Kaplan-Meier medians, no feedback over the method)
    and, where the method asks queries, ``queries_saved_vs_full_access`` (one minus the ratio of
    mean queries), each ``{"median", "low", "high", ...}`` with a bootstrap 95 % interval paired
    by seed when the arms share their seeds (:func:`rl.survival.median_ratio_interval`);
    a key is left out when its reference arm is missing."""
    out: dict[str, Any] = {}

    def arm(rs: Sequence[RunResult], c: int) -> tuple[list[float], list[bool]]:
        return [float(r.complete_episode if r.completed else c) for r in rs], [
            bool(r.completed) for r in rs
        ]

    if no_feedback:
        out["speedup_vs_no_feedback"] = median_ratio_interval(
            arm(no_feedback, nf_cap or cap),
            arm(runs, cap),
            [r.seed for r in no_feedback],
            [r.seed for r in runs],
        )
    if full_access and any(r.queries for r in runs) and runs is not full_access:
        out["queries_saved_vs_full_access"] = query_saving_interval(
            [float(r.queries) for r in runs],
            [float(r.queries) for r in full_access],
            [r.seed for r in runs],
            [r.seed for r in full_access],
        )
    return out


def summaries_with_ratios(results: Sequence[Result]) -> list[dict[str, Any]]:
    """Each experiment's :meth:`~rl.result.Result.summary` with :func:`ratio_intervals`
    against the no-feedback experiment among ``results`` (same game and protocol) and the
    full-access one of the same observer, where those ran beside it (``errp rl --json``, the
    RL job's result)."""

    def reference(result: Result, method: str) -> Result | None:
        s = result.settings
        for other in results:
            o = other.settings
            if (
                o.method == method
                and (o.game, o.protocol) == (s.game, s.protocol)
                and (method == "no_feedback" or o.feedback == s.feedback)
            ):
                return other
        return None

    out = []
    for result in results:
        summary = result.summary()
        nf, fa = reference(result, "no_feedback"), reference(result, "full_access")
        if result.settings.method != "no_feedback":
            summary.update(
                ratio_intervals(
                    result.runs,
                    result.settings.max_episodes,
                    nf.runs if nf else None,
                    fa.runs if fa and fa is not result else None,
                    nf.settings.max_episodes if nf else None,
                )
            )
        out.append(summary)
    return out


def streak_episode(successes: Sequence[bool], window: int) -> int | None:
    """The first episode (1-based) that ends ``window`` wins in a row, the first half of the
    authors' completion rule; None if no such streak."""
    run = 0
    for episode, won in enumerate(successes, start=1):
        run = run + 1 if won else 0
        if run >= window:
            return episode
    return None


def _completion_parts(group: Sequence[Result]) -> dict[str, Any]:
    """Where a method's episodes to complete go, under the authors' rule (the last
    ``success_window`` episodes won *and* the greedy policy wins from every free cell):
    ``streak_episode``, when the run first had its streak, and ``check_wait``, the episodes
    from then to completion (the greedy check failing meanwhile), for completed runs;
    median, mean and SD over runs."""
    streaks, waits = [], []
    for res in group:
        for r in res.runs:
            streak = streak_episode(r.successes, res.settings.success_window)
            if streak is not None:
                streaks.append(streak)
                if r.completed:
                    waits.append(r.complete_episode - streak)

    def summary(values):
        return {**run_stats(values), "median": float(np.median(values)) if values else None}

    return {
        "streak_window": group[0].settings.success_window,
        "streak_episode": summary(streaks),
        "check_wait": summary(waits),
    }


def _is_calibration(result: Result) -> bool:
    return result.settings.feedback.kind == "flip_oracle" and result.settings.method in (
        "full_access",
        "no_feedback",
    )


def aggregate(results: Sequence[Result]) -> dict[str, Any]:
    """``rl.maze.<method>`` over subjects and seeds (simulated subjects only), with a
    per-subject breakdown; the pre-registered primary variant also as ``primary_<K>``; the
    flip-oracle calibration (full access) and the trajectory methods on flip-oracle labels
    (``oracle_shaping``) separately."""
    by_method: dict[str, dict[str, list[Result]]] = {}
    calibration: dict[str, Any] = {}
    oracle_shaping: dict[str, Any] = {}
    oracle_results: dict[tuple[str, str], Result] = {}
    for result in results:
        s = result.settings
        if _is_calibration(result):
            calibration[s.feedback.label] = {
                "accuracy": s.feedback.accuracy,
                **summarise_runs(result.runs, s.max_episodes),
            }
            oracle_results[("calibration", s.feedback.label)] = result
            continue
        if s.feedback.kind == "flip_oracle":
            oracle_shaping[f"{s.label}-{s.feedback.label}"] = {
                "method": s.label,
                "accuracy": s.feedback.accuracy,
                **summarise_runs(result.runs, s.max_episodes),
            }
            oracle_results[("oracle_shaping", f"{s.label}-{s.feedback.label}")] = result
            continue
        by_method.setdefault(s.game, {}).setdefault(s.label, []).append(result)
    rl: dict[str, Any] = {}
    for game, methods in by_method.items():
        rl[game] = {}
        for label in sorted(
            methods, key=lambda m: METHOD_ORDER.index(m) if m in METHOD_ORDER else 99
        ):
            group = methods[label]
            runs = [r for res in group for r in res.runs]
            entry = summarise_runs(runs, group[0].settings.max_episodes)
            entry["per_subject"] = {
                res.settings.feedback.label: summarise_runs(res.runs, res.settings.max_episodes)
                for res in group
            }
            for key in ("label_accuracy", "aux_reward_positive_share", "aux_reward_mean"):
                values = [r.info.get(key) for res in group for r in res.runs]
                values = [v for v in values if v is not None]
                if values:
                    entry[key] = run_stats(values)
            first_wins = [
                r.successes.index(True) + 1 if any(r.successes) else None
                for res in group
                for r in res.runs
            ]
            entry["first_win_episode"] = run_stats([w for w in first_wins if w is not None])
            entry["n_never_won"] = sum(w is None for w in first_wins)
            if group[0].settings.protocol == "authors":
                entry.update(_completion_parts(group))
            rl[game][label] = entry
        nf_group = methods.get("no_feedback")
        fa_group = methods.get("full_access")
        nf_runs = [r for res in nf_group for r in res.runs] if nf_group else None
        fa_runs = [r for res in fa_group for r in res.runs] if fa_group else None
        for label, group in methods.items():
            if label == "no_feedback":
                continue
            runs = [r for res in group for r in res.runs]
            rl[game][label].update(
                ratio_intervals(
                    runs,
                    group[0].settings.max_episodes,
                    nf_runs,
                    None if label == "full_access" else fa_runs,
                    nf_group[0].settings.max_episodes if nf_group else None,
                )
            )
        for label in list(rl[game]):
            if label.startswith(f"{PRIMARY_METHOD}_"):
                rest = label[len(PRIMARY_METHOD) + 1 :]
                rl[game][f"primary_{rest}"] = {**rl[game][label], "variant": label}
    nf_group = by_method.get("maze", {}).get("no_feedback")
    if nf_group:
        nf_runs = [r for res in nf_group for r in res.runs]
        for (where, key), result in oracle_results.items():
            target = calibration if where == "calibration" else oracle_shaping
            target[key].update(
                ratio_intervals(
                    result.runs,
                    result.settings.max_episodes,
                    nf_runs,
                    None,
                    nf_group[0].settings.max_episodes,
                )
            )
    nf = rl.get("maze", {}).get("no_feedback")
    if nf is not None:
        calibration = {
            "no_feedback": {
                k: nf[k]
                for k in (
                    "complete_episode",
                    "complete_episode_completed_only",
                    "completion_rate",
                    "n_runs",
                    "n_censored",
                    "cap",
                )
            },
            **calibration,
        }
    return {"rl": rl, "calibration": calibration, "oracle_shaping": oracle_shaping}


def authors_reference() -> dict[str, Any]:
    """The authors' published runs per condition (:data:`rl.published.AUTHORS_RUNS`), with
    the same Kaplan-Meier figures as ours (every published run completed)."""
    out: dict[str, Any] = {}
    for condition, runs in AUTHORS_RUNS.items():
        km = complete_episode_summary(list(runs), cap=max(runs))
        out[condition] = {
            **authors_summary(condition),
            "km_median": km["median"],
            "median_low": km["median_low"],
            "median_high": km["median_high"],
            "runs": list(runs),
        }
    return out


def headline(rl: dict[str, Any]) -> dict[str, Any]:
    """Speed-ups over no feedback (ratios of Kaplan-Meier median complete episodes; None when
    a median lies beyond the cap) and query reductions against full access (mean queries),
    overall and per subject, for Algorithm 2 and the primary variant."""
    maze = rl.get("maze", {})
    out: dict[str, Any] = {}
    nf = maze.get("no_feedback", {}).get("complete_episode", {}).get("median")
    for label in (
        "robust_20",
        "robust_10",
        "primary_20",
        "primary_10",
        "primary_20_coverage",
        "full_access",
    ):
        entry = maze.get(label)
        if entry is None:
            continue
        out[f"speed_up_{label}"] = speed_up(nf, entry["complete_episode"].get("median"))
    fa = maze.get("full_access", {})
    for label in ("robust_20", "primary_20", "robust_10", "primary_10", "primary_20_coverage"):
        rb = maze.get(label, {})
        if not (fa and rb and fa["queries"]["mean"]):
            continue
        out[f"query_reduction_{label}"] = 1.0 - rb["queries"]["mean"] / fa["queries"]["mean"]
        per = {}
        for subject, fa_s in fa.get("per_subject", {}).items():
            rb_s = rb.get("per_subject", {}).get(subject)
            if rb_s and fa_s["queries"]["mean"]:
                per[subject] = {
                    "full_access": fa_s["queries"]["mean"],
                    label: rb_s["queries"]["mean"],
                    "reduction": 1.0 - rb_s["queries"]["mean"] / fa_s["queries"]["mean"],
                }
        out[f"queries_per_subject_{label}"] = per
    if "queries_per_subject_robust_20" in out:
        out["queries_per_subject"] = out["queries_per_subject_robust_20"]
    out["censoring_note"] = (
        "speed-ups are ratios of Kaplan-Meier medians (runs not complete by the cap censored "
        "there); None means a median lies beyond the cap"
    )
    return out


# --------------------------------------------------------------------------- figures
def _curve(results: Sequence[Result], length: int) -> tuple[np.ndarray, np.ndarray]:
    rows = np.concatenate([r.curves(length)["success_rate"] for r in results], axis=0)
    return rows.mean(axis=0), rows.std(axis=0)


def _plot_curves(ax, series: list[tuple[str, Sequence[Result], str | None]], length: int) -> None:
    x = np.arange(1, length + 1)
    for name, results, colour in series:
        if not results:
            continue
        mean, std = _curve(results, length)
        line = ax.plot(x, mean, label=name, color=colour, lw=1.5)[0]
        ax.fill_between(
            x,
            np.clip(mean - std, 0, 1),
            np.clip(mean + std, 0, 1),
            color=line.get_color(),
            alpha=0.15,
        )
    ax.set_xlabel("episode")
    ax.set_ylabel("success rate (last 32)")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")


def _save(fig, out: Path, name: str) -> list[str]:
    paths = []
    for ext in ("png", "svg"):
        path = out / f"{name}.{ext}"
        fig.savefig(path, dpi=120, bbox_inches="tight")
        paths.append(path.name)
    return paths


def make_figures(
    out: Path, results: Sequence[Result], calib: dict[str, Any], authors: dict[str, Any]
) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs: list[str] = []
    maze = [r for r in results if r.settings.game == "maze"]
    length = max((run.n_episodes for r in maze for run in r.runs), default=1)
    nf = [r for r in maze if r.settings.method == "no_feedback"]
    subjects = sorted(
        {r.settings.feedback.label for r in maze if r.settings.feedback.kind == "simulated_subject"}
    )

    def pick(label: str, subject: str) -> list[Result]:
        return [
            r for r in maze
            if r.settings.label == label and r.settings.feedback.label == subject
        ]  # fmt: skip

    for label, title in (
        ("full_access", "Full access vs no feedback"),
        ("robust_10", "Robust shaping, 10 trajectories"),
        ("robust_20", "Robust shaping, 20 trajectories"),
        (f"{PRIMARY_METHOD}_10", "Primary variant (advantage-only), 10 trajectories"),
        (f"{PRIMARY_METHOD}_20", "Primary variant (advantage-only), 20 trajectories"),
    ):
        if not any(r.settings.label == label for r in maze):
            continue
        fig, ax = plt.subplots(figsize=(6, 4))
        series = [("no feedback", nf, "black")] + [(s, pick(label, s), None) for s in subjects]
        _plot_curves(ax, series, length)
        ax.set_title(title)
        figs += _save(fig, out, f"fig_{label}")
        plt.close(fig)

    robustness = sorted({r.settings.feedback.label for r in maze if r.settings.method == "simple"})
    if robustness:
        fig, axes = plt.subplots(
            1, len(robustness), figsize=(6 * len(robustness), 4), squeeze=False
        )
        for ax, subject in zip(axes[0], robustness, strict=True):
            series = [("no feedback", nf, "black")] + [
                (label, pick(label, subject), None)
                for label in ("robust_20", "simple_20", "no_baseline_20", "no_beta_20")
            ]
            _plot_curves(ax, series, length)
            ax.set_title(f"Robustness and ablations, {subject}, 20 trajectories")
        figs += _save(fig, out, "fig_robustness")
        plt.close(fig)

    # Complete episodes per method (over subjects and seeds): Kaplan-Meier medians.
    agg = aggregate(results)["rl"].get("maze", {})
    if agg:
        fig, ax = plt.subplots(figsize=(7, 3.5))
        labels = [m for m in METHOD_ORDER if m in agg]
        cap = max(agg[m]["cap"] for m in labels)
        for i, m in enumerate(labels):
            ce = agg[m]["complete_episode"]
            median = ce["median"] if ce["median"] is not None else cap
            low = ce["median_low"] if ce["median_low"] is not None else cap
            high = ce["median_high"] if ce["median_high"] is not None else cap
            ax.bar(i, median, color="#4c72b0" if ce["median"] is not None else "#bbbbbb")
            ax.errorbar(i, median, yerr=[[median - low], [high - median]], color="black", capsize=3)
            ax.text(
                i,
                median,
                f"{100 * agg[m]['completion_rate']:.0f} %",
                ha="center",
                va="bottom",
                fontsize=7,
            )
        ax.axhline(cap, color="grey", lw=0.8, ls=":")
        ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel("complete episode")
        ax.set_title("Kaplan-Meier median episodes to complete (95 % CI; % completed)", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        figs += _save(fig, out, "fig_complete_episodes")
        plt.close(fig)

    oracle_runs = sorted(
        (r for r in maze if _is_calibration(r)), key=lambda r: r.settings.feedback.accuracy
    )
    if oracle_runs:
        fig, ax = plt.subplots(figsize=(6, 4))
        series = [("no feedback", nf, "black")] + [
            (f"full access, p = {r.settings.feedback.accuracy:.2f}", [r], None) for r in oracle_runs
        ]
        _plot_curves(ax, series, length)
        ax.set_title(
            "Learning curves: full access by flip-oracle accuracy (mean, 1 sd)", fontsize=9
        )
        figs += _save(fig, out, "fig_calibration_curves")
        plt.close(fig)

    if calib:
        fig, ax = plt.subplots(figsize=(6, 3.8))
        ps = sorted(v["accuracy"] for k, v in calib.items() if k.startswith("oracle_"))
        cap = max(v["cap"] for v in calib.values())

        def points(entries):
            med = [e["median"] if e["median"] is not None else cap for e in entries]
            lo = [
                m - (e["median_low"] if e["median_low"] is not None else cap)
                for m, e in zip(med, entries, strict=True)
            ]
            hi = [
                (e["median_high"] if e["median_high"] is not None else cap) - m
                for m, e in zip(med, entries, strict=True)
            ]
            return med, [lo, hi]

        ours = [calib[f"oracle_p{p:.2f}"]["complete_episode"] for p in ps]
        med, err = points(ours)
        ax.errorbar(
            ps, med, yerr=err, marker="o", capsize=3, label="ours: full access, flip oracle"
        )
        if "no_feedback" in calib:
            m = calib["no_feedback"]["complete_episode"]
            if m.get("median") is not None:
                ax.axhline(m["median"], color="black", lw=1, label="ours: no feedback")
                if m.get("median_low") is not None and m.get("median_high") is not None:
                    ax.axhspan(m["median_low"], m["median_high"], color="black", alpha=0.08)
        their_ps = sorted(float(k) for k in authors if k != "no_feedback")
        ax.errorbar(
            [p + 0.004 for p in their_ps],
            [authors[f"{p:.2f}"]["km_median"] for p in their_ps],
            yerr=[
                [authors[f"{p:.2f}"]["km_median"] - authors[f"{p:.2f}"]["median_low"] for p in their_ps],
                [authors[f"{p:.2f}"]["median_high"] - authors[f"{p:.2f}"]["km_median"] for p in their_ps],
            ],
            marker="s", ls="--", color="tab:red", capsize=3, label="authors' runs: full access",
        )  # fmt: skip
        ax.axhline(
            authors["no_feedback"]["km_median"], color="tab:red", lw=1, ls=":",
            label="authors' runs: no feedback",
        )  # fmt: skip
        ax.set_xlabel("label accuracy p")
        ax.set_ylabel("complete episode (median, 95 % CI)")
        ax.set_title("Full access by label accuracy, beside the authors' runs", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        figs += _save(fig, out, "fig_calibration")
        plt.close(fig)
    return figs


# --------------------------------------------------------------------------- report
def _fmt(stats: dict[str, Any] | None, digits: int = 1) -> str:
    if not stats or stats.get("mean") is None:
        return "n/a"
    return f"{stats['mean']:.{digits}f} ± {stats['std']:.{digits}f}"


def _median_and_fmt(stats: dict[str, Any]) -> str:
    """``48 (50.1 ± 12.0)``: the median, then mean ± SD."""
    if stats.get("median") is None:
        return "n/a"
    return f"{stats['median']:g} ({_fmt(stats)})"


def _median(ce: dict[str, Any], cap: int) -> str:
    """``120 [105, 140]``, with ``> cap`` for what lies beyond the cap."""

    def one(v: float | None) -> str:
        return f"> {cap}" if v is None else f"{v:.0f}"

    return f"{one(ce.get('median'))} [{one(ce.get('median_low'))}, {one(ce.get('median_high'))}]"


def _ratio(entry: dict[str, Any], key: str) -> str:
    """``1.90x [1.61, 2.46]`` / ``72.8 % [70.1, 75.0]`` of an entry's ratio, "—" if none."""
    if key not in entry:
        return "—"
    if key == "queries_saved_vs_full_access":
        return format_ratio(entry[key], unit="%", scale=100)
    return format_ratio(entry[key])


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, float) and math.isnan(o):
        return None
    raise TypeError(type(o))


def write_report(
    out: Path, results: Sequence[Result], decoding: dict[str, Any], meta: dict[str, Any]
) -> dict[str, Any]:
    """Write ``results.json``, ``report.md`` and the figures into ``out``; returns the JSON."""

    agg = aggregate(results)
    head = headline(agg["rl"])
    reference = authors_reference()
    figures = make_figures(out, results, agg["calibration"], reference)
    protocols = sorted({r.settings.protocol for r in results})
    data: dict[str, Any] = {
        "protocol": protocols[0] if len(protocols) == 1 else protocols,
        "rl": agg["rl"],
        "calibration": {**agg["calibration"], "authors": reference},
        "oracle_shaping": agg["oracle_shaping"],
        "headline": head,
        "paper": {**PAPER_RL, **PAPER_DECODING},
        "decoding": decoding,
        "meta": {**meta, "figures": figures},
    }
    (out / "results.json").write_text(json.dumps(data, indent=1, default=_json_default))
    (out / "report.md").write_text(render_markdown(data, results))
    return data


def render_markdown(data: dict[str, Any], results: Sequence[Result]) -> str:
    rl = data["rl"].get("maze", {})
    head = data["headline"]
    meta = data["meta"]
    plan = meta.get("plan", {})
    lines = [
        "# ErrP Lab: reproduction of the paper's RL results",
        "",
        f"Plan: {'quick' if plan.get('quick') else 'full'}; {plan.get('n_seeds')} seeds per "
        f"experiment; subjects {', '.join(plan.get('subjects', []))}; robustness subjects "
        f"{', '.join(plan.get('robustness_subjects', [])) or 'none'}; "
        f"episode cap {plan.get('max_episodes')}; "
        f"{meta.get('workers')} worker processes. Wall time: "
        + ", ".join(f"{k} {v:.0f} s" for k, v in meta.get("timings_s", {}).items())
        + ".",
        "",
        "The observer of every feedback method is a **simulated subject** whose EEG epoch for each "
        "queried state-action pair is synthesised and decoded by an ErrP decoder trained zero-shot "
        "on that subject's Catch session. The calibration section alone uses the label-flip oracle "
        "(a known label accuracy p), which is not decoded EEG.",
        "",
        "## Episodes to complete and queries (maze, over subjects and seeds)",
        "",
        f"Protocol: **{data.get('protocol')}**. Complete episode: Kaplan-Meier median [bootstrap "
        "95 % interval] with runs not complete by the cap censored there; the mean counts them "
        f"at the cap (a lower bound). The primary variant, pre-registered: `{PRIMARY_METHOD}`.",
        "",
        "Speed-up: no feedback's median over the method's [bootstrap 95 %, paired by seed when "
        "the arms share their seeds]; fewer queries: one minus the ratio of mean queries to full "
        "access's [bootstrap 95 %].",
        "",
        "| method | median complete episode | completed | speed-up vs no feedback | fewer queries than full access | mean (censored at cap) | mean of completed | queries | label accuracy |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, entry in rl.items():
        acc = entry.get("label_accuracy")
        lines.append(
            f"| {label} | {_median(entry['complete_episode'], entry['cap'])} "
            f"| {entry['n_completed']}/{entry['n_runs']} "
            f"| {_ratio(entry, 'speedup_vs_no_feedback')} "
            f"| {_ratio(entry, 'queries_saved_vs_full_access')} "
            f"| {_fmt(entry['complete_episode'])} "
            f"| {_fmt(entry['complete_episode_completed_only'])} "
            f"| {_fmt(entry['queries'], 0)} | {_fmt(acc, 3) if acc else '—'} |"
        )
    lines += [
        "",
        "",
        "| method | first win (episode) | never won | auxiliary reward > 0 (share of steps) | mean auxiliary reward |",
        "|---|---|---|---|---|",
    ]
    for label, entry in rl.items():
        lines.append(
            f"| {label} | {_fmt(entry.get('first_win_episode'))} | {entry.get('n_never_won', 0)} "
            f"| {_fmt(entry.get('aux_reward_positive_share'), 2)} | {_fmt(entry.get('aux_reward_mean'), 3)} |"
        )
    windows = {entry["streak_window"] for entry in rl.values() if "streak_window" in entry}
    if windows:
        window = "/".join(str(w) for w in sorted(windows))
        lines += [
            "",
            f"Where the episodes to complete go (the authors' rule: the last {window} episodes "
            "won, *then* a greedy win from every free cell). Median (mean ± SD) over runs; the "
            "wait is from the first streak to completion, completed runs only.",
            "",
            f"| method | first {window} wins in a row, by episode | then waiting for the greedy check (episodes) |",
            "|---|---|---|",
        ]
        for label, entry in rl.items():
            if "streak_episode" in entry:
                lines.append(
                    f"| {label} | {_median_and_fmt(entry['streak_episode'])} "
                    f"| {_median_and_fmt(entry['check_wait'])} |"
                )
    lines += [
        "",
        "## Headline figures (measured)",
        "",
    ]
    for key in (
        "speed_up_robust_20",
        "speed_up_robust_10",
        "speed_up_primary_20",
        "speed_up_primary_10",
        "speed_up_primary_20_coverage",
        "speed_up_full_access",
    ):
        if key in head:
            entry = rl.get(key[len("speed_up_") :], {})
            value = (
                "beyond the cap (undefined)"
                if head[key] is None
                else f"**{_ratio(entry, 'speedup_vs_no_feedback')}**"
            )
            # the paper gives a speed-up for its proposed (robust) method only
            paper = (
                ""
                if key == "speed_up_full_access"
                else f" (paper, robust: {PAPER_RL['speed_up']:g}x)"
            )
            lines.append(f"- {key.replace('_', ' ')} (ratio of medians [95 %]): {value}{paper}")
    for key in (
        "query_reduction_robust_20",
        "query_reduction_primary_20",
        "query_reduction_primary_20_coverage",
    ):
        if key in head:
            entry = rl.get(key[len("query_reduction_") :], {})
            lines.append(
                f"- {key.replace('_', ' ')} vs full access: "
                f"**{_ratio(entry, 'queries_saved_vs_full_access')}** (paper: {100 * PAPER_RL['query_reduction']:.2f} %)"
            )
    per = head.get("queries_per_subject", {})
    if per:
        lines += [
            "",
            "### Queries per subject (full access vs robust, 20 trajectories)",
            "",
            "| subject | full access | robust_20 | reduction |",
            "|---|---|---|---|",
        ]
        for subject, q in per.items():
            lines.append(
                f"| {subject} | {q['full_access']:.1f} | {q['robust_20']:.1f} | {100 * q['reduction']:.1f} % |"
            )
        lines.append("")
        lines.append("Paper: full access 1879.4–2293.7, proposed 361.3–681.4 per subject.")
    lines += [
        "",
        "### Per subject",
        "",
        "| method | subject | complete episode | completed | queries |",
        "|---|---|---|---|---|",
    ]
    for label, entry in rl.items():
        for subject, sub in entry.get("per_subject", {}).items():
            lines.append(
                f"| {label} | {subject} | {_median(sub['complete_episode'], sub['cap'])} | {sub['n_completed']}/{sub['n_runs']} | {_fmt(sub['queries'], 0)} |"
            )
    oracle = data.get("oracle_shaping", {})
    if oracle:
        lines += [
            "",
            "### Trajectory methods on flip-oracle labels",
            "",
            "| method | p | median complete episode | completed | speed-up vs no feedback | queries |",
            "|---|---|---|---|---|---|",
        ]
        for entry in oracle.values():
            lines.append(
                f"| {entry['method']} | {entry['accuracy']:.2f} | {_median(entry['complete_episode'], entry['cap'])} "
                f"| {entry['n_completed']}/{entry['n_runs']} | {_ratio(entry, 'speedup_vs_no_feedback')} "
                f"| {_fmt(entry['queries'], 0)} |"
            )
    calib = data["calibration"]
    authors = calib.get("authors", {})
    lines += [
        "",
        "## Calibration: full access with the label-flip oracle, beside the authors' runs",
        "",
        "Ours: median [95 % interval], completed/runs, mean of the completed runs. Theirs: the "
        "published runs of the same condition (`rl.published.AUTHORS_RUNS`; all completed), "
        "median [interval] and mean ± std.",
        "",
        "| feedback | ours: median | completed | ours: mean of completed | theirs: median | theirs: mean ± std (n) |",
        "|---|---|---|---|---|---|",
    ]

    def theirs(condition: str) -> str:
        ref = authors.get(condition)
        if not ref:
            return "— | —"
        interval = f"{ref['km_median']:.0f} [{ref['median_low']:.0f}, {ref['median_high']:.0f}]"
        return f"{interval} | {ref['mean']:.1f} ± {ref['std']:.1f} ({ref['n']})"

    rows = []
    if "no_feedback" in calib:
        rows.append(("no feedback", "no_feedback", calib["no_feedback"]))
    for key in sorted(k for k in calib if k.startswith("oracle_")):
        p = calib[key]["accuracy"]
        rows.append((f"flip oracle p = {p:.2f}", f"{p:.2f}", calib[key]))
    for name, condition, entry in rows:
        completed = entry.get("complete_episode_completed_only")
        lines.append(
            f"| {name} | {_median(entry['complete_episode'], entry['cap'])} "
            f"| {entry.get('n_runs', 0) - entry.get('n_censored', 0)}/{entry.get('n_runs', 0)} "
            f"| {_fmt(completed)} | {theirs(condition)} |"
        )
    dec = data["decoding"]
    lines += ["", "## Decoding (EEG package)", ""]
    if dec.get("available"):
        lines += [
            f"{dec['n_subjects']} simulated subjects, {dec['n_actions']} actions per game session, "
            f"{dec['n_splits']}-fold CV.",
            "",
            "| game | CV AUC (ours) | paper |",
            "|---|---|---|",
        ]
        for game, stats in dec["cv_auc"].items():
            ref = data["paper"]["cv_auc"].get(game)
            lines.append(f"| {game} | {_fmt(stats, 3)} | {ref[0]:.2f} ± {ref[1]:.2f} |")
        lines += ["", "| transfer | zero-shot AUC (ours) | paper |", "|---|---|---|"]
        for key, stats in dec["zeroshot_auc"].items():
            ref = data["paper"]["zeroshot_auc"].get(key)
            lines.append(
                f"| {key} | {_fmt(stats, 3)} | {f'{ref[0]:.2f} ± {ref[1]:.2f}' if ref else '—'} |"
            )
    else:
        lines.append(f"**Gap:** the decoding evaluation did not run: {dec.get('reason')}.")
    lines += ["", "## Figures", ""]
    for name in meta.get("figures", []):
        if name.endswith(".png"):
            lines.append(f"![{name}]({name})")
    lines += [
        "",
        "## Settings",
        "",
        "Every method used the same agent and shaping settings (the defaults of `rl.settings`); "
        "each experiment's full settings are saved beside its results under `runs/`.",
        "",
        "```json",
        json.dumps(results[0].settings.to_dict() if results else {}, indent=1),
        "```",
        "",
    ]
    return "\n".join(lines)
