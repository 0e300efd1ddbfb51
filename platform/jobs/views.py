"""Staff pages for jobs: list, start, watch live, cancel. Thin: services do the work."""

from __future__ import annotations

import json

from django.contrib import messages
from django.contrib.admin.views.decorators import staff_member_required
from django.http import Http404, JsonResponse
from django.shortcuts import redirect, render
from django.views.decorators.http import require_GET, require_POST

from core.api_edge import api_error
from jobs.broker import queue_lengths
from jobs.kinds import KINDS, SettingsError
from jobs.models import Job
from jobs.result_view import file_rows, result_blocks
from jobs.selectors import JobFilters, job_get, job_list, job_starters, rerun_settings
from jobs.services import job_cancel, job_create, job_event, job_reap_stale, job_requeue_lost
from jobs.workers import web_overview, workers_overview

staff_required = staff_member_required(login_url="login")


def _start_form(kind: str = "", settings_text: str | None = None) -> dict:
    """The start form's kinds (parts are created by their parent only), each with its
    settings described and an example that works, and what the form shows now."""
    forms = []
    examples: dict[int, str] = {}  # kinds that share their settings share one example (one
    # scan of the stored recordings for the decoder and zero-shot kinds, not two)
    for value, label in Job.Kind.choices:
        if value not in KINDS or KINDS[value].is_part:
            continue
        job_kind = KINDS[value]
        shared = id(job_kind.settings)
        if shared not in examples:
            examples[shared] = json.dumps(job_kind.example(), indent=1)
        forms.append(
            {
                "value": value,
                "label": label,
                "example": examples[shared],
                "settings": [_described(s) for s in job_kind.settings],
            }
        )
    chosen = next((f for f in forms if f["value"] == kind), forms[0])
    return {
        "kind_forms": forms,
        "kind": chosen["value"],
        "settings_text": chosen["example"] if settings_text is None else settings_text,
        "examples": {f["value"]: f["example"] for f in forms},
    }


def _described(setting) -> dict:
    return {
        "name": setting.name,
        "default": "—" if setting.default is None else json.dumps(setting.default),
        "description": setting.description,
        "nested": [_described(s) for s in setting.nested],
    }


def _list_context(request) -> dict:
    filters = JobFilters.from_query(request.GET)
    return {
        "jobs": job_list(filters=filters),
        "filters": filters,
        "kinds": Job.Kind.choices,
        "statuses": Job.Status.values,
        "starters": job_starters(),
    }


@staff_required
@require_GET
def job_index(request):
    """The jobs list (``?kind=&status=&by=`` narrow it) and the start form, which
    ``?rerun=<id>`` fills with that job's kind and settings."""
    job_reap_stale()
    job_requeue_lost()
    form = _start_form()
    rerun = request.GET.get("rerun", "")
    if rerun:
        job = job_get(job_id=int(rerun)) if rerun.isdigit() else None
        if job is None:
            raise Http404(f"no job {rerun!r} to run again")
        offered = {f["value"] for f in form["kind_forms"]}
        if job.kind not in offered:
            raise Http404(f"job {job.pk} is a part; run its parent again")
        form = _start_form(job.kind, json.dumps(rerun_settings(job), indent=1))
        form["rerun_of"] = job
    return render(request, "jobs/index.html", {**_list_context(request), **form})


@staff_required
@require_POST
def job_start(request):
    """Start a job; a refusal shows the form again with what was typed and why (400)."""
    kind = request.POST.get("kind", "")
    text = request.POST.get("settings") or "{}"
    try:
        settings = json.loads(text)
        job = job_create(kind=kind, settings=settings, user=request.user)
    except json.JSONDecodeError as error:
        problem = f"settings is not valid JSON: {error}"
    except (SettingsError, ValueError) as error:
        problem = str(error)
    else:
        return redirect("jobs:detail", job_id=job.pk)
    context = {**_list_context(request), "problem": problem, **_start_form(kind, text)}
    return render(request, "jobs/index.html", context, status=400)


@staff_required
@require_POST
def job_start_on_sessions(request):
    """The start form filled for the sessions ticked on the sessions page (``kind`` and
    ``recording`` ids, as its form posts them), every setting at its default and shown:
    staff read and change the settings, then start; nothing starts from here."""
    from django.http import HttpResponseBadRequest

    from jobs.kinds import validate_settings

    kind = request.POST.get("kind", "")
    on_sessions = sorted(name for name, k in KINDS.items() if k.on_sessions)
    if kind not in on_sessions:
        return HttpResponseBadRequest(f"kind must be one of {', '.join(on_sessions)}, got {kind!r}")
    try:
        ids = sorted({int(value) for value in request.POST.getlist("recording")})
    except ValueError:
        return HttpResponseBadRequest("recording must be session ids")
    if not ids:
        messages.error(request, "Select at least one session on the sessions page.")
        return redirect("jobs:index")
    text = json.dumps({"recordings": ids}, indent=1)
    try:
        text = json.dumps(validate_settings(kind, {"recordings": ids}), indent=1)
    except (SettingsError, ValueError) as error:
        context = {**_list_context(request), "problem": str(error), **_start_form(kind, text)}
        return render(request, "jobs/index.html", context, status=400)
    context = {**_list_context(request), **_start_form(kind, text), "from_sessions": len(ids)}
    return render(request, "jobs/index.html", context)


def _job_or_404(job_id: int) -> Job:
    job = job_get(job_id=job_id)
    if job is None:
        raise Http404(f"no job {job_id}")
    return job


@staff_required
@require_GET
def job_detail(request, job_id: int):
    job = _job_or_404(job_id)
    return render(
        request,
        "jobs/detail.html",
        {
            "job": job,
            "event": job_event(job),
            "settings_json": json.dumps(job.settings, indent=2),
            "result_json": json.dumps(job.result, indent=2) if job.result is not None else "",
            "result_blocks": result_blocks(job.result),
            "files": file_rows(job.artifacts.order_by("name")),
            "can_rerun": job.parent_id is None and job.kind in KINDS,
        },
    )


@staff_required
@require_GET
def job_json(request, job_id: int):
    job = _job_or_404(job_id)
    return JsonResponse({**job_event(job), "settings": job.settings, "result": job.result})


def _artifact_response(job_id: int, name: str):
    from django.http import FileResponse

    artifact = _job_or_404(job_id).artifacts.filter(name=name).first()
    if artifact is None:
        raise Http404(f"job {job_id} has no file {name!r}")
    return FileResponse(artifact.file.open("rb"), as_attachment=True, filename=artifact.name)


@staff_required
def _staff_artifact(request, job_id: int, name: str):
    return _artifact_response(job_id, name)


@require_GET
def job_artifact(request, job_id: int, name: str):
    """A job's file: for staff, any; for a rig (``Authorization: Token <rig token>``), a
    decoder model of a decoder job trained on sessions that rig uploaded (a token reaches
    only what its rig owns). A bad token is 401, another file 403, another rig's model 404."""
    if not request.headers.get("Authorization", "").lower().startswith("token "):
        return _staff_artifact(request, job_id, name)  # e.g. a proxy's Basic auth: staff rules
    from recordings.auth import api_caller

    caller = api_caller(request)
    if caller is None or caller.rig is None:
        return api_error(401, "unauthorised", "invalid rig token")
    job = _job_or_404(job_id)
    # What a rig token may download is its kind's rig_files (decoder models of decoder jobs,
    # for online decoding: rig.model_source.load_online_model(URL, token=...)); nothing else.
    kind = KINDS.get(job.kind)
    allowed = kind.rig_files if kind is not None else ()
    if not any(name.endswith(suffix) for suffix in allowed):
        openable = sorted(
            f"{', '.join(k.rig_files)} files of {k.name} jobs"
            for k in KINDS.values()
            if k.rig_files
        )
        return api_error(403, "forbidden", f"a rig token opens {'; '.join(openable)} only")
    from recordings.selectors import any_recording_not_of_rig

    ids = job.settings.get("recordings") or []
    if not ids or any_recording_not_of_rig(ids, rig=caller.rig):
        # as for recordings: another rig's data does not exist for this token
        raise Http404(f"job {job_id} has no model of this rig's sessions")
    return _artifact_response(job_id, name)


@staff_required
@require_POST
def job_cancel_view(request, job_id: int):
    """Cancel, once the page's confirmation (``confirm=yes``) says so: a stray or replayed
    POST without it cancels nothing."""
    job = _job_or_404(job_id)
    if request.POST.get("confirm") != "yes":
        messages.error(request, f"Job {job.pk} was not cancelled: confirm on its page first.")
        return redirect("jobs:detail", job_id=job.pk)
    job = job_cancel(job=job)
    messages.info(request, f"Job {job.pk}: cancellation requested.")
    return redirect("jobs:detail", job_id=job.pk)


@staff_required
@require_GET
def workers(request):
    overview = workers_overview()
    return render(
        request,
        "jobs/workers.html",
        {
            "overview": overview,
            "queues": queue_lengths() if overview["ok"] else {},
            "web": web_overview(),
        },
    )


@staff_required
@require_GET
def workers_json(request):
    overview = workers_overview()
    return JsonResponse(
        {
            **overview,
            "queues": queue_lengths() if overview["ok"] else {},
            "web": web_overview(),
        }
    )
