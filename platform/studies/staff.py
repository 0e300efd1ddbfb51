"""Staff pages of the studies app: overview, per-study dashboard, live counts, exports and the
manual-versus-ErrP comparison. Every view needs a staff account."""

from __future__ import annotations

import csv
import json
from datetime import date, datetime
from decimal import Decimal
from functools import wraps

from django.contrib.admin.views.decorators import staff_member_required
from django.http import Http404, JsonResponse, StreamingHttpResponse
from django.shortcuts import render
from django.views.decorators.http import require_GET, require_POST

from core import svg as charts
from core.csv_cells import spreadsheet_safe
from studies import analysis, selectors
from studies.models import Study, StudySession
from studies.numbers import seconds_text

staff_only = staff_member_required(login_url="login")


def staff_or_api_token(view):
    """A staff page that a script may also fetch with a jobs-API token.

    With an ``Authorization`` header the request is the token's, checked by the jobs API's
    own authentication (:func:`jobs.api._caller`: an active token of active staff; a JSON
    401 otherwise, never the login page): it then acts with its owner's rights. Without
    one it is a browser's, and needs a staff session as every staff page does. A token in
    the query string is not read (it would end up in logs and histories).
    """

    @wraps(view)
    def wrapped(request, *args, **kwargs):
        if "Authorization" not in request.headers:
            return staff_only(view)(request, *args, **kwargs)
        from jobs.api import _caller

        user, error = _caller(request)
        if error is not None:
            return error
        request.user = user
        return view(request, *args, **kwargs)

    return wrapped


def _study(slug: str) -> Study:
    study = selectors.study_get(slug=slug, active_only=False)
    if study is None:
        raise Http404("no such study")
    return study


def _flag(request, name: str) -> bool:
    return request.GET.get(name) == "1"


def _export_name(study: Study, stem: str, suffix: str, *, pilot: bool, practice: bool = False):
    """An export's file name: what it holds is in it, so a download with pilot sessions
    (``?pilot=1``) or practice moves never overwrites, or passes for, the real data."""
    parts = [study.slug, stem]
    if practice:
        parts.append("with-practice")
    if pilot:
        parts.append("with-pilot")
    return f"{'-'.join(parts)}.{suffix}"


def _legend_width(labels: list[str], minimum: int) -> int:
    """A bar chart's width so that its legend (one row, ``core.svg.bars_svg``: 30 px plus
    6.5 px a character per entry) fits inside it."""
    return max(minimum, int(48 + sum(30 + 6.5 * len(label) for label in labels) + 40))


@staff_only
@require_GET
def studies_index(request):
    return render(request, "studies/staff_index.html", {"rows": selectors.studies_overview()})


@staff_only
@require_GET
def study_dashboard(request, slug: str):
    study = _study(slug)
    completed_only = _flag(request, "completed")
    exclude_poor = _flag(request, "good_timing")
    include_pilot = _flag(request, "pilot")
    result = analysis.study_analysis(
        study,
        completed_only=completed_only,
        exclude_poor_timing=exclude_poor,
        include_pilot=include_pilot,
    )
    groups = [f"{seconds_text(v)} s" for v in result["intervals"]]
    tpr_series = [
        {"label": "correct, all", "values": [r.tpr_correct for r in result["all"]]},
        {"label": "incorrect, all", "values": [r.tpr_incorrect for r in result["all"]]},
        {"label": "correct, ≥ 50 %", "values": [r.tpr_correct for r in result["active"]]},
        {"label": "incorrect, ≥ 50 %", "values": [r.tpr_incorrect for r in result["active"]]},
    ]
    tpr_chart = charts.bars_svg(
        groups,
        tpr_series,
        unit=" %",
        maximum=100,
        width=_legend_width([s["label"] for s in tpr_series], 560),
        title="True-positive rates per interval",
    )
    latency_chart = charts.bars_svg(
        groups,
        [
            {
                "label": "correct moves",
                "values": [r.latency_correct_mean for r in result["active"]],
            },
            {
                "label": "incorrect moves",
                "values": [r.latency_incorrect_mean for r in result["active"]],
            },
        ],
        unit=" ms",
        width=_legend_width(["correct moves", "incorrect moves"], 480),
        title="Mean latency per interval (participants with >= 50 % feedback)",
    )
    pilot_query = "?pilot=1" if include_pilot else ""
    context = {
        "study": study,
        "result": result,
        "completed_only": completed_only,
        "exclude_poor": exclude_poor,
        "include_pilot": include_pilot,
        "pilot_query": pilot_query,
        "live": selectors.study_live_counts(study, include_pilot=include_pilot),
        "sessions": selectors.study_sessions_table(study, include_pilot=include_pilot)[:200],
        "radar": charts.radar_svg(result["radar"]["axes"], result["radar"]["series"]),
        "tpr_chart": tpr_chart,
        "latency_chart": latency_chart,
        "paper": analysis.PAPER_TABLE,
    }
    return render(request, "studies/staff_dashboard.html", context)


@staff_only
@require_GET
def study_live(request, slug: str):
    return JsonResponse(
        selectors.study_live_counts(_study(slug), include_pilot=_flag(request, "pilot"))
    )


@staff_only
@require_GET
def study_comparison(request, slug: str):
    study = _study(slug)
    include_pilot = _flag(request, "pilot")
    comparison = analysis.manual_vs_errp(study, include_pilot=include_pilot)
    rows = comparison["manual"] + comparison["errp"]
    groups = [row["label"] for row in rows]
    # each group as wide as its label (core.svg centres it under the bars, 11 px text)
    group_w = max([150] + [int(6.2 * len(label)) + 24 for label in groups])
    tpr_chart = charts.bars_svg(
        groups,
        [
            {"label": "TPR correct", "values": [r["tpr_correct"] for r in rows]},
            {"label": "TPR incorrect", "values": [r["tpr_incorrect"] for r in rows]},
        ],
        unit=" %",
        maximum=100,
        width=max(560, group_w * len(groups), _legend_width(["TPR correct", "TPR incorrect"], 0)),
        title="Manual labelling versus ErrP decoding: true-positive rates",
    )
    latency_chart = charts.bars_svg(
        groups,
        [{"label": "latency", "values": [r["latency_ms"] for r in rows]}],
        unit=" ms",
        width=max(560, group_w * len(groups)),
        title="Manual labelling versus ErrP decoding: latency",
    )
    return render(
        request,
        "studies/staff_comparison.html",
        {
            "study": study,
            "include_pilot": include_pilot,
            "pilot_sessions": StudySession.objects.filter(study=study).pilots().count(),
            "comparison": comparison,
            "tpr_chart": tpr_chart,
            "latency_chart": latency_chart,
        },
    )


class _Echo:
    def write(self, value: str) -> str:
        return value


def _cell(value):
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict | list):
        return spreadsheet_safe(json.dumps(value))
    return spreadsheet_safe(value)


def _json_default(value):
    if isinstance(value, Decimal):
        return float(value)
    if isinstance(value, datetime | date):
        return value.isoformat()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


@staff_or_api_token
@require_GET
def study_export_csv(request, slug: str):
    """Long format: one row per move and per survey answer (see ``EXPORT_COLUMNS``)."""
    study = _study(slug)
    writer = csv.writer(_Echo())
    columns = selectors.EXPORT_COLUMNS
    kind = request.GET.get("record")
    include_practice = _flag(request, "practice")
    include_pilot = _flag(request, "pilot")

    def rows():
        yield writer.writerow(columns)
        for row in selectors.study_export_rows(
            study, include_practice=include_practice, include_pilot=include_pilot
        ):
            if kind and row["record"] != kind:
                continue
            yield writer.writerow([_cell(row.get(column)) for column in columns])

    response = StreamingHttpResponse(rows(), content_type="text/csv; charset=utf-8")
    name = _export_name(study, "long", "csv", pilot=include_pilot, practice=include_practice)
    response["Content-Disposition"] = f'attachment; filename="{name}"'
    return response


@staff_or_api_token
@require_GET
def study_export_sessions_csv(request, slug: str):
    """One row per session: order, status, browser, OS and timing quality."""
    study = _study(slug)
    writer = csv.writer(_Echo())
    columns = [
        "participant_key", "source", "session", "status", "counterbalance", "order",
        "started_at", "completed_at", "resumes", "browser", "os", "cross_origin_isolated",
        "timer_resolution_ms", "refresh_hz", "frames", "frame_interval_mean_ms",
        "frame_interval_sd_ms", "frame_interval_p95_ms", "frame_interval_max_ms",
        "dropped_frames", "late_onsets", "hidden_count", "poor_timing", "timing_notes", "pilot",
    ]  # fmt: skip
    include_pilot = _flag(request, "pilot")

    def rows():
        yield writer.writerow(columns)
        for s in selectors.study_sessions_table(study, include_pilot=include_pilot):
            values = {
                "participant_key": s.participant.key,
                "source": s.participant.source,
                "session": str(s.public_id),
                **{c: getattr(s, c, None) for c in columns[3:]},
            }
            values["order"] = " ".join(seconds_text(v) for v in s.order)
            values["timing_notes"] = "; ".join(s.timing_notes)
            yield writer.writerow([_cell(values[c]) for c in columns])

    response = StreamingHttpResponse(rows(), content_type="text/csv; charset=utf-8")
    name = _export_name(study, "sessions", "csv", pilot=include_pilot)
    response["Content-Disposition"] = f'attachment; filename="{name}"'
    return response


@staff_or_api_token
@require_GET
def study_export_json(request, slug: str):
    """The study's settings and every move and survey answer (long format), as JSON."""
    study = _study(slug)
    include_practice = _flag(request, "practice")
    include_pilot = _flag(request, "pilot")
    header = {
        "study": {
            "slug": study.slug,
            "title": study.title,
            "intervals_s": study.intervals_s,
            "trials_per_instance": study.trials_per_instance,
            "p_correct": study.p_correct,
            "keys": {"correct": study.key_correct, "wrong": study.key_wrong},
            "maze": study.maze,
            "survey_items": study.survey_items,
        },
        "columns": selectors.EXPORT_COLUMNS,
        "includes": {"pilot_sessions": include_pilot, "practice_moves": include_practice},
    }

    def chunks():
        yield json.dumps(header, default=_json_default)[:-1] + ', "rows": ['
        first = True
        for row in selectors.study_export_rows(
            study, include_practice=include_practice, include_pilot=include_pilot
        ):
            yield ("" if first else ",") + json.dumps(row, default=_json_default)
            first = False
        yield "]}"

    response = StreamingHttpResponse(chunks(), content_type="application/json")
    name = _export_name(study, "long", "json", pilot=include_pilot, practice=include_practice)
    response["Content-Disposition"] = f'attachment; filename="{name}"'
    return response


@staff_only
@require_GET
def study_participants(request, slug: str):
    """Participants of a study, what each gave, withdraw / erase, quotas and the audit log."""
    return _participants_page(request, _study(slug))


def _participants_page(request, study: Study, *, refused: dict | None = None):
    """The participants page; ``refused`` (``{"participant": id, "reason": text}``) shows why
    a withdrawal was not done, beside that participant's row, with a 400."""
    return render(
        request,
        "studies/staff_participants.html",
        {
            "study": study,
            "participants": selectors.participants_of(study),
            "quotas": selectors.quota_use(study),
            "audit": study.audit_entries.all()[:200],
            "refused": refused,
        },
        status=400 if refused else 200,
    )


@staff_only
@require_POST
def participant_withdraw_view(request, slug: str, participant_id: int):
    """Withdraw (``action=withdraw``) or erase (``action=erase``) one participant's data; the
    form repeats the participant's reference as a confirmation."""
    from django.contrib import messages
    from django.shortcuts import redirect

    from studies import services
    from studies.models import Participant

    study = _study(slug)
    participant = Participant.objects.filter(study=study, pk=participant_id).first()
    if participant is None:
        raise Http404(f"no participant {participant_id} in this study")
    action = request.POST.get("action")
    if action not in ("withdraw", "erase"):
        return _participants_page(
            request,
            study,
            refused={"participant": participant.pk, "reason": "choose withdraw or erase"},
        )
    if request.POST.get("confirm", "").strip() != str(participant.pk):
        return _participants_page(
            request,
            study,
            refused={
                "participant": participant.pk,
                "reason": f"nothing was {'erased' if action == 'erase' else 'withdrawn'}: "
                f"type the participant number ({participant.pk}) in the box to confirm",
            },
        )
    entry = services.participant_withdraw(
        participant=participant,
        actor=request.user,
        reason=request.POST.get("reason", ""),
        erase=action == "erase",
    )
    messages.info(
        request,
        f"{entry.get_action_display()}: {entry.participant_ref} "
        f"({entry.deleted['moves']} moves, {entry.deleted['surveys']} survey answers deleted).",
    )
    return redirect("studies:staff-participants", slug=study.slug)


def pilot_url(request, study: Study) -> str:
    """The study's pilot link (signed for it; sessions kept apart from real data)."""
    from urllib.parse import urlencode

    from django.urls import reverse

    from studies.crowd import pilot_link_token

    query = urlencode({"pilot": pilot_link_token(study.slug)})
    return request.build_absolute_uri(reverse("studies:entry", args=[study.slug]) + "?" + query)


PREVIEW_TRIAL_MOVES = 16
"""Moves of the builder preview's playable trial (the first trial of the first part)."""


def _preview_trial(candidate: Study) -> dict:
    """One trial as the preview plays it: the maze, the first part's pace, the keys and the
    first moves of the plan drawn for seed 0, each with whether it is correct."""
    from studies.move_plans import maze_spec, session_plan

    plan = session_plan(
        maze=candidate.maze, intervals_s=candidate.intervals_s, order=[0],
        trials_per_instance=1, p_correct=candidate.p_correct,
        max_moves=min(candidate.max_moves_per_trial, PREVIEW_TRIAL_MOVES), practice_moves=0,
        seed=0,
    )  # fmt: skip
    instance = plan["instances"][0]
    return {
        "maze": {
            "layout": candidate.maze["layout"],
            "start": candidate.maze["start"],
            "target": candidate.maze["target"],
            "colours": maze_spec()["colours"],
        },
        "interval_s": float(instance["interval_s"]),
        "lead_in_s": float(candidate.lead_in_s),
        "keys": {"correct": candidate.key_correct, "wrong": candidate.key_wrong},
        "moves": [
            {"from": m["from"], "to": m["to"], "correct": m["outcome"] == "correct"}
            for m in instance["trials"][0]
        ],
    }


def _preview(candidate: Study) -> dict:
    """What the builder shows beside the form: the participant's texts, the duration, the
    warnings where the texts contradict the plan, and one playable trial."""
    from studies.consistency import text_warnings

    duration = selectors.study_duration(candidate)
    return {
        "study": candidate,
        **duration,
        "warnings": text_warnings(candidate, parts=duration["parts"], minutes=duration["minutes"]),
        "trial": _preview_trial(candidate),
    }


def _builder(request, study: Study | None):
    """New study (``study`` None) or edit: the form, beside it a preview of what
    participants will read and one trial to play (never saved), and save. A new study is
    saved inactive unless staff tick "active" (the form starts unticked)."""
    from django.contrib import messages
    from django.shortcuts import redirect

    from studies.forms import StudyForm

    form = StudyForm(request.POST or None, instance=study)
    preview = None
    status = 200
    if request.method == "POST":
        if form.is_valid():
            candidate = form.save(commit=False)
            if "save" in request.POST:
                candidate.save()
                state = "active" if candidate.is_active else "a draft (inactive)"
                messages.info(request, f"Study {candidate.slug} saved: {state}.")
                for warning in _preview(candidate)["warnings"]:
                    messages.warning(request, f"Check the texts: {warning['message']}.")
                return redirect("studies:staff-edit", slug=candidate.slug)
            preview = _preview(candidate)
        else:
            status = 400
    else:
        candidate = study if study is not None else Study(is_active=False)
        try:
            preview = _preview(candidate)
        except (ValueError, TypeError, KeyError, IndexError):  # a stored study that no longer runs
            preview = None
    context = {
        "form": form,
        "study": study,
        "preview": preview,
        "pilot_url": pilot_url(request, study) if study is not None else None,
        "n_sessions": study.sessions.data().count() if study is not None else 0,
        "structured": StudyForm.STRUCTURED,
    }
    return render(request, "studies/staff_builder.html", context, status=status)


@staff_only
def study_new(request):
    if request.method not in ("GET", "POST"):
        from django.http import HttpResponseNotAllowed

        return HttpResponseNotAllowed(["GET", "POST"])
    return _builder(request, None)


@staff_only
def study_edit(request, slug: str):
    if request.method not in ("GET", "POST"):
        from django.http import HttpResponseNotAllowed

        return HttpResponseNotAllowed(["GET", "POST"])
    return _builder(request, _study(slug))
