"""The jobs API for notebooks and scripts: start jobs, follow them, read results and files.

Authentication: ``Authorization: Token <jobs-API token>`` only (``manage.py api_token USER``;
no cookies, so no CSRF). A token acts with its staff user's rights. Every response is JSON;
errors are the body of :mod:`core.api_edge` (``{"error": code, "field": name, "detail": text,
"message": text}``) with a 4xx status, as in the rig and participant APIs. The schema of every JSON endpoint is ``GET /api/openapi.json`` (:mod:`core.openapi`).

- ``GET /api/jobs/?kind=&status=&limit=``: top-level jobs, newest first;
- ``POST /api/jobs/`` ``{"kind": ..., "settings": {...}}``: start one (201, its record);
- ``GET /api/jobs/<id>/``: its record with settings, result and files;
- ``POST /api/jobs/<id>/cancel``: ask it to stop (202);
- ``GET /api/jobs/<id>/files/<name>``: one of its files (each file entry of a record has
  its ``size_bytes``).

The same token reads the recordings a job can start on: ``GET /api/recordings/`` (filters
``subject``, ``task``, ``format``), ``GET /api/recordings/<id>/`` and its original file,
``GET /api/recordings/<id>/file`` (:mod:`recordings.api`).
"""

from __future__ import annotations

import json

from django.http import FileResponse, JsonResponse
from django.urls import reverse
from django.views.decorators.csrf import csrf_exempt

from core.api_edge import api_error, bearer_token
from jobs.kinds import KINDS, SettingsError
from jobs.models import Job
from jobs.selectors import JobFilters, job_get, job_list
from jobs.services import api_token_user, job_cancel, job_create, job_event

MAX_BODY_BYTES = 1024 * 1024
"""A job's settings are small; a larger body is refused before it is parsed."""


def _caller(request):
    """The staff user of the request's token, or an error response."""
    token = bearer_token(request, schemes=("token", "bearer"))
    if not token:
        return None, api_error(
            401, "unauthorised", "send 'Authorization: Token <token>' (manage.py api_token USER)"
        )
    user = api_token_user(token=token)
    if user is None:
        return None, api_error(401, "unauthorised", "invalid, revoked or non-staff API token")
    return user, None


def _iso(value) -> str | None:
    return value.isoformat() if value is not None else None


def job_record(request, job: Job, *, full: bool) -> dict:
    """A job as the API shows it; ``full`` adds settings, result and files."""
    record = {
        **job_event(job),
        "created_at": _iso(job.created_at),
        "started_at": _iso(job.started_at),
        "finished_at": _iso(job.finished_at),
        "duration_s": job.duration_s,
        "created_by": job.created_by.get_username() if job.created_by else None,
        "parent": job.parent_id,
        "url": request.build_absolute_uri(reverse("jobs-api:item", args=[job.pk])),
    }
    if full:
        record["settings"] = job.settings
        record["result"] = job.result
        record["parts"] = list(job.children.order_by("pk").values_list("pk", flat=True))
        record["files"] = [
            {
                "name": artifact.name,
                "size_bytes": _size(artifact),
                "url": request.build_absolute_uri(
                    reverse("jobs-api:file", args=[job.pk, artifact.name])
                ),
            }
            for artifact in job.artifacts.order_by("name")
        ]
    return record


def _size(artifact) -> int | None:
    """The file's size in bytes (None when storage has lost it)."""
    try:
        return int(artifact.file.size)
    except (OSError, ValueError):
        return None


@csrf_exempt  # token callers only: no cookie is read
def jobs_collection(request):
    user, refusal = _caller(request)
    if refusal is not None:
        return refusal
    if request.method == "GET":
        try:
            limit = int(request.GET.get("limit", "100"))
        except ValueError:
            return api_error(400, "bad_field", "limit must be an integer", field="limit")
        if not 1 <= limit <= 500:
            return api_error(400, "bad_field", "limit must be in [1, 500]", field="limit")
        for name, choices in (("kind", Job.Kind.values), ("status", Job.Status.values)):
            value = request.GET.get(name, "")
            if value and value not in choices:
                return api_error(
                    400, "bad_field", f"{name} must be one of {', '.join(choices)}", field=name
                )
        jobs = job_list(filters=JobFilters.from_query(request.GET), limit=limit)
        return JsonResponse({"jobs": [job_record(request, j, full=False) for j in jobs]})
    if request.method != "POST":
        return api_error(405, "method_not_allowed", "use GET or POST")
    try:
        declared = int(request.META.get("CONTENT_LENGTH") or 0)
    except ValueError:
        declared = 0
    if declared > MAX_BODY_BYTES or len(request.body) > MAX_BODY_BYTES:
        return api_error(413, "too_large", f"the body is over {MAX_BODY_BYTES} bytes")
    try:
        body = json.loads(request.body or b"null")
    except (ValueError, RecursionError) as error:  # not JSON, not UTF-8, too deep or long
        reason = "nested too deeply" if isinstance(error, RecursionError) else error
        return api_error(400, "bad_json", f"the body is not JSON: {reason}"[:300])
    if not isinstance(body, dict):
        return api_error(400, "bad_json", 'send an object {"kind": ..., "settings": {...}}')
    kind = body.get("kind")
    offered = sorted(name for name, k in KINDS.items() if not k.is_part)
    if kind not in offered:
        return api_error(
            400, "bad_field", f"kind must be one of {', '.join(offered)}", field="kind"
        )
    settings = body.get("settings", {})
    if not isinstance(settings, dict):
        return api_error(400, "bad_field", "settings must be a JSON object", field="settings")
    unknown = set(body) - {"kind", "settings"}
    if unknown:
        return api_error(400, "bad_field", f"unknown field(s) {', '.join(sorted(unknown))}")
    try:
        job = job_create(kind=kind, settings=settings, user=user)
    except SettingsError as error:
        return api_error(400, "invalid_settings", str(error), field=error.field)
    except ValueError as error:
        return api_error(400, "invalid_settings", str(error), field="settings")
    return JsonResponse(job_record(request, job, full=True), status=201)


def _job(request, job_id: int, method: str):
    """The job of an item endpoint, or the refusal: no token, another method, no such job."""
    user, refusal = _caller(request)
    if refusal is not None:
        return None, refusal
    if request.method != method:
        return None, api_error(405, "method_not_allowed", f"use {method}")
    job = job_get(job_id=job_id)
    if job is None:
        return None, api_error(404, "not_found", f"no job {job_id}")
    return job, None


@csrf_exempt
def job_item(request, job_id: int):
    job, refusal = _job(request, job_id, "GET")
    if refusal is not None:
        return refusal
    return JsonResponse(job_record(request, job, full=True))


@csrf_exempt
def job_cancel_api(request, job_id: int):
    job, refusal = _job(request, job_id, "POST")
    if refusal is not None:
        return refusal
    job = job_cancel(job=job)
    return JsonResponse(job_record(request, job, full=False), status=202)


@csrf_exempt
def job_file(request, job_id: int, name: str):
    job, refusal = _job(request, job_id, "GET")
    if refusal is not None:
        return refusal
    artifact = job.artifacts.filter(name=name).first()
    if artifact is None:
        return api_error(404, "not_found", f"job {job_id} has no file {name!r}")
    return FileResponse(artifact.file.open("rb"), as_attachment=True, filename=artifact.name)
