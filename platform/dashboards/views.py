"""Staff pages. Every view here needs a staff account."""

from __future__ import annotations

from django.contrib.admin.views.decorators import staff_member_required
from django.http import Http404, HttpResponse
from django.shortcuts import render

from core import svg
from core.health import platform_health
from dashboards import selectors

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


TABLES = {
    "decoding-summary": selectors.decoding_summary_rows,
    "decoding-subjects": selectors.decoding_subject_rows,
    "zero-shot": selectors.zero_shot_rows,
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
    rows_of = TABLES.get(table)
    if rows_of is None:
        raise Http404(f"no table {table!r}")
    _job, result = selectors.decoding_results()
    rows = rows_of(result) if result else []
    response = HttpResponse(selectors.table_to_csv(rows), content_type="text/csv")
    response["Content-Disposition"] = f'attachment; filename="{table}.csv"'
    return response
