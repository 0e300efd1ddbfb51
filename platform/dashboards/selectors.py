"""Reads for the dashboards: the platform's own stored results, shaped into tables.

Every figure on a dashboard comes from a finished job's stored result (never from a file of
published numbers); each table is a list of rows (dicts) so it can be shown and downloaded
as CSV alike.
"""

from __future__ import annotations

from core.csv_cells import spreadsheet_safe
from dashboards.labels import flat_settings, label, setting_text
from eeg.figures import auc_interval, chance_auc, mean_interval
from eeg.published import PAPER_CV_AUC, PAPER_ZERO_SHOT
from eeg.stats import mean_of
from games.sap import paper_order
from jobs.results import chosen_result, finished_jobs
from jobs.selectors import Job, JobKind  # Job: the type the jobs reads return, for annotations

DECODING_KINDS = (JobKind.ZEROSHOT, JobKind.DECODER)
RL_KINDS = (JobKind.RL,)
REPRODUCTION_KINDS = (JobKind.REPRODUCE,)
SUBJECTIVITY_KINDS = (JobKind.SUBJECTIVITY,)


def decoding_results(job_id: str | None = None) -> tuple[Job | None, dict | None]:
    """Job ``job_id`` (a zero-shot or decoder job) when given, else the newest zero-shot job
    (it carries the within-game CV too), else the newest decoder job; and its result."""
    return chosen_result(DECODING_KINDS, job_id)


def job_choices(kinds: tuple[str, ...]) -> list[dict]:
    """The picker of a dashboard: every succeeded job of ``kinds``, newest first."""
    return [
        {
            "id": job.pk,
            "label": f"job {job.pk}: {job.get_kind_display()}, "
            f"{job.finished_at:%Y-%m-%d %H:%M}" + (f", {job.created_by}" if job.created_by else ""),
        }
        for job in finished_jobs(*kinds)
    ]


def compare_rows(
    rows_a: list[dict], rows_b: list[dict], keys: tuple[str, ...], values: tuple[str, ...]
) -> dict:
    """Two jobs' rows side by side: one row per key present in either, each value of job A,
    of job B and B - A (None where a side lacks it or it is not a number).

    Returns ``{"columns": [...], "rows": [[...], ...], "keys": [...], "metrics": [...]}``:
    ``keys`` and ``metrics`` are the human labels (:mod:`dashboards.labels`) of the key
    columns and of each compared value (whose three columns are A, B and B − A)."""

    def by_key(rows):
        return {tuple(r.get(k) for k in keys): r for r in rows}

    a, b = by_key(rows_a), by_key(rows_b)
    order = list(a) + [k for k in b if k not in a]
    columns = [label(k) for k in keys]
    for v in values:
        columns += [f"{label(v)} (A)", f"{label(v)} (B)", f"{label(v)} (B − A)"]
    out = []
    for key in order:
        row = list(key)
        for v in values:
            va, vb = (a.get(key) or {}).get(v), (b.get(key) or {}).get(v)
            numbers = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (va, vb))
            row += [va, vb, (vb - va) if numbers else None]
        out.append(row)
    return {
        "columns": columns,
        "rows": out,
        "keys": [label(k) for k in keys],
        "metrics": [label(v) for v in values],
    }


def settings_diff(job_a: Job, job_b: Job) -> dict:
    """How two jobs' settings differ: one row per setting whose value differs (or that one
    job lacks: "not set" = the kind's default), labelled through :mod:`dashboards.labels`;
    the kinds first when they differ; and the labels of the settings they share.

    Whatever keys the jobs' settings have are compared (nested ones by their path)."""
    a, b = flat_settings(job_a.settings or {}), flat_settings(job_b.settings or {})
    rows = []
    if job_a.kind != job_b.kind:
        rows.append(
            {"key": "kind", "label": "job kind", "a": job_a.get_kind_display(),
             "b": job_b.get_kind_display()}
        )  # fmt: skip
    same = []
    for key in list(a) + [k for k in b if k not in a]:
        if key in a and key in b and a[key] == b[key]:
            same.append(label(key))
            continue
        rows.append(
            {
                "key": key,
                "label": label(key),
                "a": setting_text(a[key], key) if key in a else "not set",
                "b": setting_text(b[key], key) if key in b else "not set",
            }
        )
    return {"rows": rows, "same": same}


def _ordered(games) -> list[str]:
    return sorted(games, key=paper_order)


def decoding_summary_rows(result: dict) -> list[dict]:
    """Per game: AUC, sensitivity, specificity as mean ± std over subjects, beside the paper."""
    rows = []
    summary = result["within_game"]["summary"]
    per_subject = result["within_game"]["per_subject"]
    for game in _ordered(summary):
        metrics = summary[game]
        paper = PAPER_CV_AUC.get(game)
        cells = [per_subject[s][game] for s in sorted(per_subject) if game in per_subject[s]]
        interval = auc_interval(cells)
        chance = chance_auc(
            min((c["n_errors"] for c in cells), default=0),
            min((c["n_epochs"] - c["n_errors"] for c in cells), default=0),
        )
        rows.append(
            {
                "game": game,
                "subjects": metrics["auc"]["n"],
                "auc_mean": metrics["auc"]["mean"],
                "auc_std": metrics["auc"]["std"],
                "auc_low": interval["low"],
                "auc_high": interval["high"],
                "auc_interval_across": interval["across"],
                "auc_interval_n": interval["n"],
                "chance_auc": chance["chance"],
                "chance_auc_upper": chance["upper"],
                "sensitivity_mean": metrics["sensitivity"]["mean"],
                "specificity_mean": metrics["specificity"]["mean"],
                "paper_auc_mean": paper[0] if paper else None,
                "paper_auc_std": paper[1] if paper else None,
            }
        )
    return rows


def n_splits_of(job: Job | None, result: dict | None) -> int | None:
    """The folds a decoding job's cross-validation used (its result's, else its settings')."""
    folds = ((result or {}).get("within_game") or {}).get("n_splits")
    if folds is None and job is not None:
        folds = (job.settings or {}).get("n_splits")
    return folds


def decoding_subject_rows(result: dict) -> list[dict]:
    rows = []
    for subject, games in sorted(result["within_game"]["per_subject"].items()):
        for game in _ordered(games):
            m = games[game]
            folds = auc_interval([m]) if m.get("fold_auc") else {"low": None, "high": None}
            rows.append(
                {
                    "subject": subject,
                    "game": game,
                    "auc": m["auc"],
                    "auc_low": folds["low"],
                    "auc_high": folds["high"],
                    "sensitivity": m["sensitivity"],
                    "specificity": m["specificity"],
                    "epochs": m["n_epochs"],
                    "errors": m["n_errors"],
                }
            )
    return rows


def zero_shot_rows(result: dict) -> list[dict]:
    rows = []
    zero = result.get("zero_shot")
    if not zero:
        return rows
    for train in _ordered(zero["matrix"]):
        for test in _ordered(zero["matrix"][train]):
            cell = zero["matrix"][train][test]
            paper = PAPER_ZERO_SHOT.get((train, test))
            rows.append(
                {
                    "train": train,
                    "test": test,
                    "auc_mean": cell["mean"],
                    "auc_std": cell["std"],
                    "subjects": cell["n"],
                    "paper_auc_mean": paper[0] if paper else None,
                }
            )
    return rows


def table_to_csv(rows: list[dict]) -> str:
    import csv
    import io

    out = io.StringIO()
    if rows:
        writer = csv.DictWriter(out, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows({k: spreadsheet_safe(v) for k, v in row.items()} for row in rows)
    return out.getvalue()


def rl_results(job_id: str | None = None) -> tuple[Job | None, list[dict]]:
    """RL experiment job ``job_id`` when given, else the newest finished one, and its
    experiments (summary + curves)."""
    job, result = chosen_result(RL_KINDS, job_id)
    return job, (result or {}).get("experiments", []) if job else []


def reproduction(job_id: str | None = None) -> dict | None:
    """Paper reproduction ``job_id`` when given, else the newest finished one: its job,
    headline figures and stored files."""
    job, _result = chosen_result(REPRODUCTION_KINDS, job_id)
    if job is None:
        return None
    names = list(job.artifacts.order_by("name").values_list("name", flat=True))
    order = {"report.md": 0, "results.json": 1}
    return {
        "job": job,
        "protocol": (job.result or {}).get("protocol", "errp-lab"),
        "headline": (job.result or {}).get("headline", {}),
        "rows": reproduction_rows(job.result or {}),
        "figures": [n for n in names if n.endswith(".svg")],
        "files": sorted(names, key=lambda n: (order.get(n, 2 if n.endswith(".png") else 3), n)),
    }


def reproduction_rows(result: dict) -> list[dict]:
    """Per method of a reproduction (Maze, over subjects and seeds): complete episode, runs
    completed, queries, decoded label accuracy; then the flip-oracle calibration rows."""

    def stat(entry: dict | None, key: str):
        return (entry or {}).get(key)

    def row(method: str, observer: str, entry: dict, label_accuracy) -> dict:
        ce = entry.get("complete_episode") or {}
        return {
            "method": method,
            "observer": observer,
            "runs": entry.get("n_runs"),
            "completed": entry.get("n_completed"),
            "complete_episode_mean": ce.get("mean"),
            "complete_episode_std": ce.get("std"),
            "complete_episode_median": ce.get("median"),
            "complete_episode_median_low": ce.get("median_low"),
            "complete_episode_median_high": ce.get("median_high"),
            "completion_rate": entry.get("completion_rate"),
            "cap": entry.get("cap"),
            "queries_mean": stat(entry.get("queries"), "mean"),
            "queries_std": stat(entry.get("queries"), "std"),
            "label_accuracy_mean": label_accuracy,
            **ratio_fields(entry),
        }

    from rl.report import METHOD_ORDER

    rows = []
    methods = result.get("rl", {}).get("maze", {}) or {}
    # A JSON column on PostgreSQL (jsonb) keeps no key order: order as the report does.
    for method in sorted(
        methods, key=lambda m: (METHOD_ORDER.index(m) if m in METHOD_ORDER else 99, m)
    ):
        entry = methods[method]
        accuracy = stat(entry.get("label_accuracy"), "mean")
        rows.append(row(method, "simulated subjects", entry, accuracy))
    for entry in (result.get("oracle_shaping", {}) or {}).values():
        observer = f"flip oracle p = {entry.get('accuracy')}"
        rows.append(row(entry.get("method"), observer, entry, entry.get("accuracy")))
    calibration = result.get("calibration", {}) or {}
    for key in sorted(k for k in calibration if k.startswith("oracle_")):
        entry = calibration[key]
        observer = f"flip oracle p = {entry.get('accuracy')}"
        rows.append(row("full_access", observer, entry, entry.get("accuracy")))
    return rows


def reproduction_results(job_id: str | None = None) -> tuple[Job | None, dict | None]:
    return chosen_result(REPRODUCTION_KINDS, job_id)


def ratio_fields(entry: dict) -> dict:
    """An entry's ``speedup_vs_no_feedback`` and ``queries_saved_vs_full_access`` intervals
    (``rl.report.ratio_intervals``) as a table shows them: ``"1.90x [1.61, 2.46]"``,
    ``"72.8 % [70.1, 75.0]"``, or None where the entry has none."""
    from rl.survival import format_ratio

    speedup = entry.get("speedup_vs_no_feedback") or {}
    saved = entry.get("queries_saved_vs_full_access") or {}
    return {
        "speedup_median": speedup.get("median"),
        "speedup_low": speedup.get("low"),
        "speedup_high": speedup.get("high"),
        "speedup_text": format_ratio(speedup) if speedup else None,
        "queries_saved_median": saved.get("median"),
        "queries_saved_low": saved.get("low"),
        "queries_saved_high": saved.get("high"),
        "queries_saved_text": format_ratio(saved, unit="%", scale=100) if saved else None,
    }


def rl_rows(experiments: list[dict]) -> list[dict]:
    """Complete episode and queries per method (mean ± std over seeds), with the speed-up
    against no feedback and the query reduction against full access of the same job: the
    summaries' bootstrap intervals (ratios of Kaplan-Meier medians, paired by seed) where
    the job stored them, else (jobs from before) the ratio of the means."""
    rows = []
    by_label = {e["summary"]["label"]: e["summary"] for e in experiments}
    base = by_label.get("no_feedback", {}).get("complete_episode", {}).get("mean")
    full_queries = by_label.get("full_access", {}).get("queries", {}).get("mean")
    for experiment in experiments:
        s = experiment["summary"]
        mean = s["complete_episode"]["mean"]
        queries = s["queries"]["mean"]
        queries_interval = mean_interval(experiment.get("queries") or [])
        rows.append(
            {
                "method": s["label"],
                "feedback": s["feedback"],
                "runs": s["n_runs"],
                "completed": s["n_completed"],
                "complete_episode_mean": mean,
                "complete_episode_std": s["complete_episode"]["std"],
                "complete_episode_median": s["complete_episode"].get("median"),
                "complete_episode_median_low": s["complete_episode"].get("median_low"),
                "complete_episode_median_high": s["complete_episode"].get("median_high"),
                "completion_rate": s.get("completion_rate"),
                "queries_mean": queries,
                "queries_low": None  # a count: its interval does not go below 0
                if queries_interval["low"] is None
                else max(0.0, queries_interval["low"]),
                "queries_high": queries_interval["high"],
                "speed_up_vs_no_feedback": (base / mean) if base and mean else None,
                "query_reduction_vs_full_access": (1 - queries / full_queries)
                if full_queries and queries is not None and s["label"] != "full_access"
                else None,
                **ratio_fields(s),
            }
        )
    return rows


# --------------------------------------------------------------------------- subjectivity
def subjectivity_results(job_id: str | None = None) -> tuple[Job | None, dict | None]:
    """Subjectivity job ``job_id`` when given, else the newest finished one; and its result."""
    return chosen_result(SUBJECTIVITY_KINDS, job_id)


def subjectivity_subject_rows(result: dict) -> list[dict]:
    """Per subject: mean/std over SAPs of the per-SAP accuracy on ErrP and non-ErrP SAPs
    (experiment 1), and the decoded TPR on correct and wrong moves."""
    rows = []
    per_subject = result["analyses"]["experiment1"]["per_subject"]
    decoded = result.get("per_subject_decoded", {})
    for subject in sorted(per_subject):
        e, n = per_subject[subject]["errp"], per_subject[subject]["non_errp"]
        d = decoded.get(subject, {})
        rows.append(
            {
                "subject": subject,
                "errp_accuracy_mean": e["mean"],
                "errp_accuracy_std": e["std"],
                "errp_saps": e["n_saps"],
                "errp_trials": e["n_trials"],
                "non_errp_accuracy_mean": n["mean"],
                "non_errp_accuracy_std": n["std"],
                "non_errp_saps": n["n_saps"],
                "non_errp_trials": n["n_trials"],
                "tpr_correct": d.get("tpr_correct"),
                "tpr_incorrect": d.get("tpr_incorrect"),
            }
        )
    average = result["analyses"]["experiment1"]["average"]
    if rows:
        rows.append(
            {
                "subject": "average",
                "errp_accuracy_mean": average["errp_mean"],
                "errp_accuracy_std": average["errp_std"],
                "errp_saps": None,
                "errp_trials": sum(r["errp_trials"] or 0 for r in rows),
                "non_errp_accuracy_mean": average["non_errp_mean"],
                "non_errp_accuracy_std": average["non_errp_std"],
                "non_errp_saps": None,
                "non_errp_trials": sum(r["non_errp_trials"] or 0 for r in rows),
                "tpr_correct": mean_of(r["tpr_correct"] for r in rows),
                "tpr_incorrect": mean_of(r["tpr_incorrect"] for r in rows),
            }
        )
    return rows


def _test_columns(test: dict | None, prefix: str) -> dict:
    return {
        f"{prefix}_statistic": test["statistic"] if test else None,
        f"{prefix}_p": test["p_value"] if test else None,
    }


def subjectivity_sap_rows(result: dict) -> list[dict]:
    """Experiment 2: per-SAP accuracy pooled over users, ErrP vs non-ErrP, Levene's test."""
    exp2 = result["analyses"]["experiment2"]
    test = _test_columns(exp2.get("levene"), "levene")
    return [
        {
            "saps": kind.replace("_", "-").replace("errp", "ErrP"),
            "n_saps": exp2[kind]["n_saps"],
            "accuracy_mean": exp2[kind]["mean"],
            "accuracy_std": exp2[kind]["std"],
            **test,
        }
        for kind in ("errp", "non_errp")
    ]


def subjectivity_state_rows(result: dict) -> list[dict]:
    """Per state: actions shown, wrong ones (oracle), decoded as errors, and (experiment 3)
    the mean/std over users of their accuracy there on ErrP and non-ErrP SAPs."""
    exp3 = result["analyses"].get("experiment3") or {}
    rows = []
    for cell in result.get("trials", []):
        state = cell["state"]
        row = {
            "state": ":".join(str(v) for v in state),
            "actions": cell["actions"],
            "wrong": cell["wrong"],
            "commission": cell["commission"],
            "omission": cell["omission"],
            "decoded_error": cell["decoded_error"],
            "wrong_share": cell["wrong"] / cell["actions"] if cell["actions"] else None,
            "decoded_error_share": cell["decoded_error"] / cell["actions"]
            if cell["actions"]
            else None,
        }
        for kind in ("errp", "non_errp"):
            grid = exp3.get(kind)
            inside = grid and len(state) == 2 and 0 <= state[0] < len(grid["mean"])
            inside = inside and 0 <= state[1] < len(grid["mean"][state[0]])
            row[f"{kind}_accuracy_mean"] = grid["mean"][state[0]][state[1]] if inside else None
            row[f"{kind}_accuracy_std"] = grid["std"][state[0]][state[1]] if inside else None
        rows.append(row)
    return rows


def subjectivity_commission_rows(result: dict) -> list[dict]:
    """Experiment 4: commission vs omission ErrP SAPs (counts, mean per-SAP accuracy, how
    many of the 5 / 10 best-decoded ErrP SAPs are commissions, Mann-Whitney U)."""
    exp4 = result["analyses"]["experiment4"]
    test = _test_columns(exp4.get("mannwhitney"), "mannwhitney")
    return [
        {
            "error": kind,
            "n_saps": exp4["n_saps"][kind],
            "accuracy_mean": exp4["mean_accuracy"][kind],
            "top5": exp4["top5_commission"]
            if kind == "commission"
            else min(5, exp4["n_saps"]["commission"] + exp4["n_saps"]["omission"])
            - exp4["top5_commission"],
            "top10": exp4["top10_commission"]
            if kind == "commission"
            else min(10, exp4["n_saps"]["commission"] + exp4["n_saps"]["omission"])
            - exp4["top10_commission"],
            **test,
        }
        for kind in ("commission", "omission")
    ]


def state_grid(result: dict, value: str) -> list[list[float | None]] | None:
    """A per-state quantity as a grid (Maze), None where no action started or off-grid.

    ``value``: ``wrong_share``, ``decoded_error_share``, ``errp_accuracy_mean``,
    ``non_errp_accuracy_mean`` (a column of :func:`subjectivity_state_rows`).
    """
    shape = result.get("grid_shape")
    if not shape:
        return None
    grid: list[list[float | None]] = [[None] * shape[1] for _ in range(shape[0])]
    for row in subjectivity_state_rows(result):
        r, c = (int(v) for v in row["state"].split(":"))
        if 0 <= r < shape[0] and 0 <= c < shape[1]:
            grid[r][c] = row[value]
    return grid


def settings_rows(job: Job | None) -> list[dict]:
    """A job's settings as labelled rows (:func:`dashboards.labels.settings_rows`)."""
    from dashboards.labels import settings_rows as rows_of

    return rows_of(job.settings or {}) if job is not None else []


def success_window_note(experiments: list[dict]) -> dict:
    """What the success-rate curve is and why it starts late: the share of the last
    ``success_window`` episodes won (the authors' rule, 32), which cannot reach 1 before that
    episode; the authors' protocol counts it only once the window is full (0 before)."""
    settings = [e.get("settings") or {} for e in experiments]
    windows = sorted({int(s.get("success_window", 32)) for s in settings})
    protocols = {s.get("protocol", "errp-lab") for s in settings}
    window = windows[0] if len(windows) == 1 else max(windows)
    text = (
        f"Success rate = share of the last {window} episodes won (the authors' completion "
        f"rule: a run is complete when it wins {window} episodes in a row), so it cannot "
        f"reach 1 before episode {window}"
    )
    if "authors" in protocols:
        text += (
            f"; under the authors' protocol it is counted only once {window} episodes are "
            f"played, so the curve is 0 until episode {window}"
        )
    else:
        text += f"; before episode {window} it is wins so far ÷ {window}"
    return {"window": window, "windows": windows, "text": text + "."}
