"""Staff pages. Every view here needs a staff account."""

from __future__ import annotations

import json

from django.contrib.admin.views.decorators import staff_member_required
from django.http import Http404, HttpResponse
from django.shortcuts import render

from core import svg
from core.health import platform_health
from dashboards import charts, selectors
from eeg.published import PAPER_SUBJECTIVITY
from jobs.results import NoSuchResult

staff_required = staff_member_required(login_url="login")


def _picked(results_of, request, name: str = "job"):
    """``results_of(request.GET[name])``; a value that is not a finished job of the page's
    kinds is a 404 that says so (never the newest job shown under another's id)."""
    try:
        return results_of(request.GET.get(name) or None)
    except NoSuchResult as error:
        raise Http404(str(error)) from None


def _compared(results_of, request, job):
    """``(job, result, same)`` of the job ``?compare=`` names: (None, None, False) unless one
    is asked for (never the newest job by default), and a job is never compared with itself
    (``same`` is then True: the page says so)."""
    wanted = request.GET.get("compare")
    if not wanted:
        return None, None, False
    compare_job, compare_result = _picked(results_of, request, "compare")
    if job is not None and compare_job is not None and compare_job.pk == job.pk:
        return None, None, True
    return compare_job, compare_result, False


def _picker(request, kinds, job, compare_job) -> dict:
    """The picker's choices and what is chosen; ``compare`` is a second job shown beside."""
    return {
        "choices": selectors.job_choices(kinds),
        "picked": job.pk if job else None,
        "compared": compare_job.pk if compare_job else None,
    }


@staff_required
def index(request):
    return render(request, "dashboards/index.html", {"health": platform_health(roundtrip=False)})


def _decoding_figures(result: dict) -> dict:
    figures = {}
    zero = result.get("zero_shot")
    if zero:
        games = selectors._ordered(zero["matrix"])
        values = [
            [zero["matrix"][a][b]["mean"] if b in zero["matrix"][a] else None for b in games]
            for a in games
        ]
        figures["zero_shot"] = charts.chart(
            svg.heatmap(games, games, values, row_title="trained on", column_title="tested on"),
            90 + 64 * len(games) + 10,
        )
    average = result.get("grand_average")
    if average and average.get("per_game"):
        times_ms = [t * 1000 for t in average["times"]]
        figures["waveforms"] = {
            game: charts.chart(
                svg.line_chart(
                    times_ms,
                    [{"label": ch, "y": wave} for ch, wave in data["grand_average_uv"].items()],
                    x_label="ms after the action",
                    y_label="error − correct (µV)",
                    zero_line=True,
                    width=480,  # room for a legend of three channels
                    height=260,
                ),
                480,
            )
            for game, data in average["per_game"].items()
        }
    return figures


RL_COMPARED = ("complete_episode_median", "completion_rate", "queries_mean")


@staff_required
def rl(request):
    """RL experiments: ``?job=`` picks one (default: the newest), ``?compare=`` puts a second
    beside it; ``?reproduction=`` picks the paper reproduction shown below."""
    job, experiments = _picked(selectors.rl_results, request)
    compare_job, compare_experiments, same = _compared(selectors.rl_results, request, job)
    rows = selectors.rl_rows(experiments) if experiments else []
    context = {
        "job": job,
        "rows": rows,
        "reproduction": _picked(selectors.reproduction, request, "reproduction"),
        "reproductions": selectors.job_choices(selectors.REPRODUCTION_KINDS),
        "picker": _picker(request, selectors.RL_KINDS, job, compare_job),
        "compare_same": same,
    }
    if compare_job is not None:
        context["comparison"] = selectors.compare_rows(
            rows, selectors.rl_rows(compare_experiments), ("method",), RL_COMPARED
        )
        context["settings_diff"] = selectors.settings_diff(job, compare_job)
    if experiments:
        context["window_note"] = selectors.success_window_note(experiments)
    if experiments:
        length = max(len(e["success_rate_mean"]) for e in experiments)
        series = []
        for e in experiments:
            mean, std = e["success_rate_mean"], e["success_rate_std"]
            pad = length - len(mean)  # a method that completed early stays at its last rate
            series.append(
                {
                    "label": e["summary"]["label"],
                    "y": mean + [mean[-1]] * pad if mean else [],
                    "band": std + [std[-1]] * pad if std else [],
                }
            )
        window = context["window_note"]["window"]
        context["curves"] = charts.chart(
            svg.line_chart(
                list(range(1, length + 1)),
                series,
                x_label="episode",
                y_label=f"success rate (last {window} episodes)",
                y_range=(0.0, 1.0),
                height=320,
            ),
            640,
        )
    return render(request, "dashboards/rl.html", context)


def _subjectivity_figures(result: dict) -> dict:
    figures = {}
    per_subject = result["analyses"]["experiment1"]["per_subject"]
    subjects = sorted(per_subject)
    if subjects:
        figures["subjects"] = svg.heatmap(
            subjects,
            ["ErrP", "non-ErrP"],
            [
                [per_subject[s]["errp"]["mean"], per_subject[s]["non_errp"]["mean"]]
                for s in subjects
            ],
            low=0.5,
            high=1.0,
            cell=64,
            row_title="subject",
            column_title="mean per-SAP accuracy",
            hover="{row}, {column} SAPs",
        )
    shape = result.get("grid_shape")
    if shape:
        rows = [str(r) for r in range(shape[0])]
        columns = [str(c) for c in range(shape[1])]
        maps = {
            "wrong_share": "share of the state's actions that were wrong (oracle)",
            "decoded_error_share": "share of the state's actions decoded as errors",
            "errp_accuracy_mean": "accuracy on wrong actions (mean over users)",
            "non_errp_accuracy_mean": "accuracy on correct actions (mean over users)",
        }
        figures["maps"] = [
            {
                "key": key,
                "title": title,
                "width": 90 + 32 * len(columns) + 10,
                "svg": svg.heatmap(
                    rows,
                    columns,
                    selectors.state_grid(result, key),
                    low=0.0,
                    high=1.0,
                    cell=32,
                    row_title="row",
                    column_title="column",
                    hover="state {row}:{column}",
                    show_values=False,
                ),
            }
            for key, title in maps.items()
        ]
    return figures


SUBJECTIVITY_COMPARED = ("errp_accuracy_mean", "non_errp_accuracy_mean", "tpr_incorrect")


@staff_required
def subjectivity(request):
    """``?job=`` picks the subjectivity job shown (default: the newest); ``?compare=`` puts a
    second one's per-subject figures beside it."""
    job, result = _picked(selectors.subjectivity_results, request)
    compare_job, compare_result, same = _compared(selectors.subjectivity_results, request, job)
    context = {
        "job": job,
        "paper": PAPER_SUBJECTIVITY,
        "picker": _picker(request, selectors.SUBJECTIVITY_KINDS, job, compare_job),
        "compare_same": same,
    }
    if result and compare_result:
        context["settings_diff"] = selectors.settings_diff(job, compare_job)
        context["comparison"] = selectors.compare_rows(
            selectors.subjectivity_subject_rows(result),
            selectors.subjectivity_subject_rows(compare_result),
            ("subject",),
            SUBJECTIVITY_COMPARED,
        )
    if not job:  # settings that work on the sessions stored here (the kind's own example)
        from jobs.kinds import KINDS

        example = KINDS["subjectivity"].example()
        context["example"] = json.dumps(example) if "recordings" in example else None
    if result:
        context.update(
            result=result,
            subjects=selectors.subjectivity_subject_rows(result),
            saps=selectors.subjectivity_sap_rows(result),
            commission=selectors.subjectivity_commission_rows(result),
            states=selectors.subjectivity_state_rows(result),
            figures=_subjectivity_figures(result),
            analyses=result["analyses"],
        )
    return render(request, "dashboards/subjectivity.html", context)


def _rl_experiments(job_id):
    _job, experiments = selectors.rl_results(job_id)
    return _job, {"experiments": experiments} if experiments else None


TABLES = {
    # name: (where the result comes from, given ?job=, how it becomes rows)
    "rl-methods": (_rl_experiments, lambda r: selectors.rl_rows(r["experiments"])),
    "decoding-summary": (selectors.decoding_results, selectors.decoding_summary_rows),
    "decoding-subjects": (selectors.decoding_results, selectors.decoding_subject_rows),
    "zero-shot": (selectors.decoding_results, selectors.zero_shot_rows),
    "reproduction-methods": (selectors.reproduction_results, selectors.reproduction_rows),
    "subjectivity-subjects": (
        selectors.subjectivity_results,
        selectors.subjectivity_subject_rows,
    ),
    "subjectivity-saps": (selectors.subjectivity_results, selectors.subjectivity_sap_rows),
    "subjectivity-states": (selectors.subjectivity_results, selectors.subjectivity_state_rows),
    "subjectivity-commission": (
        selectors.subjectivity_results,
        selectors.subjectivity_commission_rows,
    ),
}


DECODING_COMPARED = ("auc_mean", "sensitivity_mean", "specificity_mean")


@staff_required
def decoding(request):
    """``?job=`` picks the zero-shot or decoder job shown (default: the newest zero-shot
    job); ``?compare=`` puts a second one's figures beside it, game by game."""
    job, result = _picked(selectors.decoding_results, request)
    compare_job, compare_result, same = _compared(selectors.decoding_results, request, job)
    context = {
        "job": job,
        "picker": _picker(request, selectors.DECODING_KINDS, job, compare_job),
        "compare_same": same,
        "n_splits": selectors.n_splits_of(job, result),
    }
    if result and compare_result:
        context["settings_diff"] = selectors.settings_diff(job, compare_job)
        context["compare_n_splits"] = selectors.n_splits_of(compare_job, compare_result)
        context["comparison"] = selectors.compare_rows(
            selectors.decoding_summary_rows(result),
            selectors.decoding_summary_rows(compare_result),
            ("game",),
            DECODING_COMPARED,
        )
        zero_shot_comparison = selectors.compare_rows(
            [r for r in selectors.zero_shot_rows(result) if r["train"] != r["test"]],
            [r for r in selectors.zero_shot_rows(compare_result) if r["train"] != r["test"]],
            ("train", "test"),
            ("auc_mean",),
        )
        if zero_shot_comparison["rows"]:  # decoder jobs have no zero-shot matrix
            context["zero_shot_comparison"] = zero_shot_comparison
    if result:
        context.update(
            summary=selectors.decoding_summary_rows(result),
            subjects=selectors.decoding_subject_rows(result),
            zero_shot=selectors.zero_shot_rows(result),
            figures=_decoding_figures(result),
            decoder_charts=charts.decoder_charts(result),
            settings=selectors.settings_rows(job),
        )
    return render(request, "dashboards/decoding.html", context)


@staff_required
def table_csv(request, table: str):
    """A dashboard table as CSV, of the job ``?job=`` picks (default: the newest)."""
    entry = TABLES.get(table)
    if entry is None:
        raise Http404(f"no table {table!r}")
    results_of, rows_of = entry
    _job, result = _picked(results_of, request)
    rows = rows_of(result) if result else []
    response = HttpResponse(selectors.table_to_csv(rows), content_type="text/csv")
    response["Content-Disposition"] = f'attachment; filename="{table}.csv"'
    return response
