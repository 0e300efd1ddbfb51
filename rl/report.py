"""The reproduction's outputs: ``results.json``, ``report.md`` and figures (PNG + SVG).

Curves are mean success rate over runs with a shaded band of one standard deviation, as in
the paper's plots. A run that stopped at its complete episode counts with success rate 1
afterwards; a run capped without completing keeps its last value.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rl.experiment import Result, RunResult

logger = logging.getLogger(__name__)

METHOD_ORDER = (
    "no_feedback",
    "full_access",
    "robust_10",
    "robust_20",
    "simple_20",
    "no_baseline_20",
    "no_beta_20",
)


def _stats(values: Sequence[float]) -> dict[str, float | None]:
    if not len(values):
        return {"mean": None, "std": None}
    arr = np.asarray(values, dtype=float)
    return {"mean": float(arr.mean()), "std": float(arr.std())}


def _summarise_runs(runs: Sequence[RunResult], cap: int) -> dict[str, Any]:
    complete = [r.complete_episode if r.completed else cap for r in runs]
    return {
        "complete_episode": _stats(complete),
        "complete_episode_completed_only": _stats(
            [r.complete_episode for r in runs if r.completed]
        ),
        "queries": _stats([r.queries for r in runs]),
        "queries_before_training": _stats([r.queries_before_training for r in runs]),
        "env_steps": _stats([r.env_steps for r in runs]),
        "n_runs": len(runs),
        "n_completed": sum(r.completed for r in runs),
        "n_censored": sum(not r.completed for r in runs),
        "cap": cap,
    }


def _is_calibration(result: Result) -> bool:
    return result.settings.feedback.kind == "flip_oracle"


def aggregate(results: Sequence[Result]) -> dict[str, Any]:
    """``rl.maze.<method>`` over subjects and seeds (simulated subjects only), with a
    per-subject breakdown, and the flip-oracle calibration separately."""
    by_method: dict[str, dict[str, list[Result]]] = {}
    calibration: dict[str, Any] = {}
    for result in results:
        s = result.settings
        if _is_calibration(result):
            calibration[s.feedback.label] = {
                "accuracy": s.feedback.accuracy,
                **_summarise_runs(result.runs, s.max_episodes),
            }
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
            entry = _summarise_runs(runs, group[0].settings.max_episodes)
            entry["per_subject"] = {
                res.settings.feedback.label: _summarise_runs(res.runs, res.settings.max_episodes)
                for res in group
            }
            for key in ("label_accuracy", "aux_reward_positive_share", "aux_reward_mean"):
                values = [r.info.get(key) for res in group for r in res.runs]
                values = [v for v in values if v is not None]
                if values:
                    entry[key] = _stats(values)
            first_wins = [
                r.successes.index(True) + 1 if any(r.successes) else None
                for res in group
                for r in res.runs
            ]
            entry["first_win_episode"] = _stats([w for w in first_wins if w is not None])
            entry["n_never_won"] = sum(w is None for w in first_wins)
            rl[game][label] = entry
    nf = rl.get("maze", {}).get("no_feedback")
    if nf is not None:
        calibration = {
            "no_feedback": {k: nf[k] for k in ("complete_episode", "n_runs", "n_censored", "cap")},
            **calibration,
        }
    return {"rl": rl, "calibration": calibration}


def headline(rl: dict[str, Any]) -> dict[str, Any]:
    """Speed-up of robust_20 over no feedback (complete episodes) and its query reduction
    against full access, overall and per subject."""
    maze = rl.get("maze", {})
    out: dict[str, Any] = {}
    nf = maze.get("no_feedback", {}).get("complete_episode", {}).get("mean")
    for label in ("robust_20", "robust_10", "full_access"):
        m = maze.get(label, {}).get("complete_episode", {}).get("mean")
        if nf and m:
            out[f"speed_up_{label}"] = nf / m
    fa = maze.get("full_access", {})
    rb = maze.get("robust_20", {})
    if fa and rb and fa["queries"]["mean"]:
        out["query_reduction_robust_20"] = 1.0 - rb["queries"]["mean"] / fa["queries"]["mean"]
        per = {}
        for subject, fa_s in fa.get("per_subject", {}).items():
            rb_s = rb.get("per_subject", {}).get(subject)
            if rb_s and fa_s["queries"]["mean"]:
                per[subject] = {
                    "full_access": fa_s["queries"]["mean"],
                    "robust_20": rb_s["queries"]["mean"],
                    "reduction": 1.0 - rb_s["queries"]["mean"] / fa_s["queries"]["mean"],
                }
        out["queries_per_subject"] = per
    out["censoring_note"] = (
        "complete-episode means count runs that never completed at the cap, so a method with "
        "censored runs has its mean (and a speed-up over it) understated"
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
    ):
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

    # Complete episodes per method (over subjects and seeds).
    agg = aggregate(results)["rl"].get("maze", {})
    if agg:
        fig, ax = plt.subplots(figsize=(7, 3.5))
        labels = [m for m in METHOD_ORDER if m in agg]
        means = [agg[m]["complete_episode"]["mean"] for m in labels]
        stds = [agg[m]["complete_episode"]["std"] for m in labels]
        ax.bar(range(len(labels)), means, yerr=stds, capsize=3, color="#4c72b0")
        for i, m in enumerate(labels):
            if agg[m]["n_censored"]:
                ax.text(
                    i,
                    means[i],
                    f"{agg[m]['n_censored']} capped",
                    ha="center",
                    va="bottom",
                    fontsize=7,
                )
        ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel("complete episode")
        ax.set_title("Episodes to complete (mean +/- std; capped runs at the cap)")
        ax.grid(axis="y", alpha=0.3)
        figs += _save(fig, out, "fig_complete_episodes")
        plt.close(fig)

    if calib:
        fig, ax = plt.subplots(figsize=(5.5, 3.5))
        ps = sorted(v["accuracy"] for k, v in calib.items() if k.startswith("oracle_"))
        ours = [calib[f"oracle_p{p:.2f}"]["complete_episode"] for p in ps]
        ax.errorbar(
            ps,
            [o["mean"] for o in ours],
            yerr=[o["std"] for o in ours],
            marker="o",
            capsize=3,
            label="ours: full access, flip oracle",
        )
        if "no_feedback" in calib:
            m = calib["no_feedback"]["complete_episode"]
            ax.axhline(m["mean"], color="black", lw=1, label="ours: no feedback")
            ax.axhspan(m["mean"] - m["std"], m["mean"] + m["std"], color="black", alpha=0.08)
        ax.errorbar(
            [0.8, 0.9],
            [authors["0.8"]["mean"], authors["0.9"]["mean"]],
            yerr=[authors["0.8"]["std"], authors["0.9"]["std"]],
            marker="s",
            ls="--",
            color="tab:red",
            capsize=3,
            label="authors: full access",
        )
        ax.axhline(
            authors["no_feedback"]["mean"],
            color="tab:red",
            lw=1,
            ls=":",
            label="authors: no feedback",
        )
        ax.set_xlabel("label accuracy p")
        ax.set_ylabel("complete episode")
        ax.set_title("Calibration with the label-flip oracle")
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
    from rl.reproduce import AUTHORS_CALIBRATION, PAPER

    agg = aggregate(results)
    head = headline(agg["rl"])
    figures = make_figures(out, results, agg["calibration"], AUTHORS_CALIBRATION)
    data: dict[str, Any] = {
        "rl": agg["rl"],
        "calibration": {**agg["calibration"], "authors": AUTHORS_CALIBRATION},
        "headline": head,
        "paper": PAPER,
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
        f"{', '.join(plan.get('robustness_subjects', []))}; episode cap {plan.get('max_episodes')}; "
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
        "| method | complete episode | completed | queries | label accuracy |",
        "|---|---|---|---|---|",
    ]
    for label, entry in rl.items():
        acc = entry.get("label_accuracy")
        lines.append(
            f"| {label} | {_fmt(entry['complete_episode'])} | {entry['n_completed']}/{entry['n_runs']} "
            f"| {_fmt(entry['queries'], 0)} | {_fmt(acc, 3) if acc else '—'} |"
        )
    lines += [
        "",
        "Runs that did not complete within the cap count at the cap (a lower bound on their mean).",
        "",
        "| method | first win (episode) | never won | auxiliary reward > 0 (share of steps) | mean auxiliary reward |",
        "|---|---|---|---|---|",
    ]
    for label, entry in rl.items():
        lines.append(
            f"| {label} | {_fmt(entry.get('first_win_episode'))} | {entry.get('n_never_won', 0)} "
            f"| {_fmt(entry.get('aux_reward_positive_share'), 2)} | {_fmt(entry.get('aux_reward_mean'), 3)} |"
        )
    lines += [
        "",
        "## Headline figures (measured)",
        "",
    ]
    for key in ("speed_up_robust_20", "speed_up_robust_10", "speed_up_full_access"):
        if key in head:
            lines.append(f"- {key.replace('_', ' ')}: **{head[key]:.2f}x** (paper, robust: 2.25x)")
    if "query_reduction_robust_20" in head:
        lines.append(
            f"- query reduction of robust_20 vs full access: **{100 * head['query_reduction_robust_20']:.1f} %** "
            "(paper: 75.56 %)"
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
                f"| {label} | {subject} | {_fmt(sub['complete_episode'])} | {sub['n_completed']}/{sub['n_runs']} | {_fmt(sub['queries'], 0)} |"
            )
    calib = data["calibration"]
    authors = calib.get("authors", {})
    lines += [
        "",
        "## Calibration: full access with the label-flip oracle",
        "",
        "| feedback | complete episode (ours) | authors' earlier runs |",
        "|---|---|---|",
    ]
    if "no_feedback" in calib:
        lines.append(
            f"| no feedback | {_fmt(calib['no_feedback']['complete_episode'])} | {authors['no_feedback']['mean']:.0f} ± {authors['no_feedback']['std']:.0f} |"
        )
    for key in sorted(k for k in calib if k.startswith("oracle_")):
        p = calib[key]["accuracy"]
        ref = authors.get(f"{p:.1f}")
        ref_text = (
            f"{ref['mean']:.0f} ± {ref['std']:.0f}"
            if ref
            else ("worse than no feedback" if p <= 0.6 else "—")
        )
        lines.append(
            f"| flip oracle p = {p:.1f} | {_fmt(calib[key]['complete_episode'])} ({calib[key]['n_completed']}/{calib[key]['n_runs']}) | {ref_text} |"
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
