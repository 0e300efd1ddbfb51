"""Reads for the dashboards: the platform's own stored results, shaped into tables.

Every figure on a dashboard comes from a finished job's stored result (never from a file of
published numbers); each table is a list of rows (dicts) so it can be shown and downloaded
as CSV alike.
"""

from __future__ import annotations

from jobs.models import Job

GAME_ORDER = ("maze", "catch", "wobble")
PAPER_CV_AUC = {"maze": (0.89, 0.05), "catch": (0.83, 0.08), "wobble": (0.77, 0.09)}
PAPER_ZERO_SHOT = {
    ("catch", "maze"): (0.81, 0.02),
    ("wobble", "maze"): (0.69, 0.03),
    ("maze", "catch"): (0.79, 0.02),
    ("maze", "wobble"): (0.68, 0.02),
}


def latest_job(kind: str) -> Job | None:
    return (
        Job.objects.filter(kind=kind, status=Job.Status.SUCCEEDED)
        .order_by("-finished_at", "-id")
        .first()
    )


def decoding_results() -> tuple[Job | None, dict | None]:
    """The newest zero-shot job (it carries the within-game CV too), else the newest decoder
    job; and its result."""
    job = latest_job(Job.Kind.ZEROSHOT) or latest_job(Job.Kind.DECODER)
    return job, (job.result if job else None)


def _ordered(games) -> list[str]:
    return sorted(games, key=lambda g: (GAME_ORDER.index(g) if g in GAME_ORDER else 99, g))


def decoding_summary_rows(result: dict) -> list[dict]:
    """Per game: AUC, sensitivity, specificity as mean ± std over subjects, beside the paper."""
    rows = []
    summary = result["within_game"]["summary"]
    for game in _ordered(summary):
        metrics = summary[game]
        paper = PAPER_CV_AUC.get(game)
        rows.append(
            {
                "game": game,
                "subjects": metrics["auc"]["n"],
                "auc_mean": metrics["auc"]["mean"],
                "auc_std": metrics["auc"]["std"],
                "sensitivity_mean": metrics["sensitivity"]["mean"],
                "specificity_mean": metrics["specificity"]["mean"],
                "paper_auc_mean": paper[0] if paper else None,
                "paper_auc_std": paper[1] if paper else None,
            }
        )
    return rows


def decoding_subject_rows(result: dict) -> list[dict]:
    rows = []
    for subject, games in sorted(result["within_game"]["per_subject"].items()):
        for game in _ordered(games):
            m = games[game]
            rows.append(
                {
                    "subject": subject,
                    "game": game,
                    "auc": m["auc"],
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
        writer.writerows(rows)
    return out.getvalue()


PAPER_QUERIES = {"full_access": (1879.4, 2293.7), "robust_20": (361.3, 681.4)}
"""The paper's query table (min and max over its 5 subjects), for the caption only."""


def rl_results() -> tuple[Job | None, list[dict]]:
    """The newest finished RL experiment job and its experiments (summary + curves)."""
    job = latest_job(Job.Kind.RL)
    return job, (job.result or {}).get("experiments", []) if job else []


def rl_rows(experiments: list[dict]) -> list[dict]:
    """Complete episode and queries per method (mean ± std over seeds), with the speed-up
    against no feedback and the query reduction against full access of the same job."""
    rows = []
    by_label = {e["summary"]["label"]: e["summary"] for e in experiments}
    base = by_label.get("no_feedback", {}).get("complete_episode", {}).get("mean")
    full_queries = by_label.get("full_access", {}).get("queries", {}).get("mean")
    for experiment in experiments:
        s = experiment["summary"]
        mean = s["complete_episode"]["mean"]
        queries = s["queries"]["mean"]
        rows.append(
            {
                "method": s["label"],
                "feedback": s["feedback"],
                "runs": s["n_runs"],
                "completed": s["n_completed"],
                "complete_episode_mean": mean,
                "complete_episode_std": s["complete_episode"]["std"],
                "queries_mean": queries,
                "speed_up_vs_no_feedback": (base / mean) if base and mean else None,
                "query_reduction_vs_full_access": (1 - queries / full_queries)
                if full_queries and queries is not None and s["label"] != "full_access"
                else None,
            }
        )
    return rows
