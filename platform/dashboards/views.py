"""Staff pages. Every view here needs a staff account."""

from __future__ import annotations

import json

from django.contrib.admin.views.decorators import staff_member_required
from django.http import Http404, HttpResponse
from django.shortcuts import render

from core import svg
from core.health import platform_health
from dashboards import selectors
from eeg.published import PAPER_SUBJECTIVITY

staff_required = staff_member_required(login_url="login")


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
        figures["zero_shot"] = svg.heatmap(
            games, games, values, row_title="trained on", column_title="tested on"
        )
    average = result.get("grand_average")
    if average and average.get("per_game"):
        times_ms = [t * 1000 for t in average["times"]]
        figures["waveforms"] = {
            game: svg.line_chart(
                times_ms,
                [{"label": ch, "y": wave} for ch, wave in data["grand_average_uv"].items()],
                x_label="ms after the action",
                y_label="error − correct (µV)",
                zero_line=True,
                height=240,
            )
            for game, data in average["per_game"].items()
        }
    return figures


@staff_required
def rl(request):
    job, experiments = selectors.rl_results()
    context = {
        "job": job,
        "rows": selectors.rl_rows(experiments) if experiments else [],
        "reproduction": selectors.reproduction(),
    }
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
        context["curves"] = svg.line_chart(
            list(range(1, length + 1)),
            series,
            x_label="episode",
            y_label="success rate (last 32 episodes)",
            y_range=(0.0, 1.0),
            height=320,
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


@staff_required
def subjectivity(request):
    job, result = selectors.subjectivity_results()
    context = {"job": job, "paper": PAPER_SUBJECTIVITY}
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


def _rl_rows(_result) -> list[dict]:
    _job, experiments = selectors.rl_results()
    return selectors.rl_rows(experiments)


TABLES = {
    # name: (where the result comes from, how it becomes rows)
    "rl-methods": (lambda: (None, True), _rl_rows),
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


@staff_required
def decoding(request):
    job, result = selectors.decoding_results()
    context = {"job": job}
    if result:
        context.update(
            summary=selectors.decoding_summary_rows(result),
            subjects=selectors.decoding_subject_rows(result),
            zero_shot=selectors.zero_shot_rows(result),
            figures=_decoding_figures(result),
        )
    return render(request, "dashboards/decoding.html", context)


@staff_required
def table_csv(request, table: str):
    entry = TABLES.get(table)
    if entry is None:
        raise Http404(f"no table {table!r}")
    results_of, rows_of = entry
    _job, result = results_of()
    rows = rows_of(result) if result else []
    response = HttpResponse(selectors.table_to_csv(rows), content_type="text/csv")
    response["Content-Disposition"] = f'attachment; filename="{table}.csv"'
    return response
