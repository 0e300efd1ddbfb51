"""The recordings API: ``POST /api/recordings/`` (multipart ``file`` + metadata), reads.

Authentication: ``Authorization: Token <token>``: a rig's token (uploads; reads what the rig
uploaded), a jobs-API token (reads every recording, as its staff user may; no uploads), or a
staff session (with CSRF for uploads). Errors are the JSON body of :mod:`core.api_edge`
(``{"error": code, "field": name, "detail": text, "message": text}``) with a 4xx status.

- ``GET /api/recordings/?subject=&task=&format=&limit=``: the caller's recordings, newest
  first (``task``: a game or a dataset's task);
- ``POST /api/recordings/``: upload one (201; 409 for a copy of a stored file or session,
  in any format, naming the first to a caller who may see it); a file whose events are not
  ErrP Lab markers needs ``error_events``, ``correct_events`` (and ``task``), else 400
  ``no_markers`` lists its events with their counts; ``simulated`` is the uploader's word;
- ``GET /api/recordings/<id>/``: one;
- ``GET /api/recordings/<id>/file``: its original file, as uploaded.
"""

from __future__ import annotations

from django.http import FileResponse, JsonResponse
from django.middleware.csrf import CsrfViewMiddleware
from django.views.decorators.csrf import csrf_exempt

from core.api_edge import api_error
from recordings.auth import api_caller
from recordings.selectors import (
    RecordingFilterError,
    recording_as_json,
    recording_filters,
    recordings_visible_to,
)
from recordings.services import UploadRejected, recording_upload
from recordings.uploads import HashingTemporaryFileUploadHandler

UNAUTHORISED = "send 'Authorization: Token <rig token or jobs-API token>' or log in as staff"


def _bool_field(text: str):
    """A form field's true/false: True, False, None (absent) or ``"bad"``."""
    value = (text or "").strip().lower()
    if not value:
        return None
    if value in ("1", "true", "yes", "on"):
        return True
    if value in ("0", "false", "no", "off"):
        return False
    return "bad"


def _csrf_failure(request):
    check = CsrfViewMiddleware(lambda r: None)
    return check.process_view(request, None, (), {})


@csrf_exempt  # token callers carry no cookie; session callers are checked below
def recordings_collection(request):
    # Stream uploads to disk with hashing before anything touches request.POST / FILES.
    request.upload_handlers = [HashingTemporaryFileUploadHandler(request)]
    caller = api_caller(request)
    if caller is None:
        return api_error(401, "unauthorised", UNAUTHORISED)
    if request.method == "GET":
        try:
            filters, limit = recording_filters(request.GET)
        except RecordingFilterError as error:
            return api_error(400, "bad_field", str(error), field=error.field)
        recordings = recordings_visible_to(caller, **filters)[:limit]
        return JsonResponse({"recordings": [recording_as_json(r) for r in recordings]})
    if request.method != "POST":
        return api_error(405, "method_not_allowed", "use GET or POST")
    if caller.jobs_token:
        return api_error(
            403, "read_only", "a jobs-API token reads recordings; uploads need a rig token"
        )
    if caller.rig is None and _csrf_failure(request) is not None:
        return api_error(403, "csrf", "CSRF token missing or wrong (send X-CSRFToken)")

    files = request.FILES  # parses the body through the handler above
    too_large = getattr(request, "upload_too_large", None)
    if too_large:
        from django.conf import settings

        limit_mb = settings.RECORDINGS_MAX_UPLOAD_BYTES / 1024**2
        return api_error(
            413,
            "too_large",
            f"'{too_large}' is larger than the {limit_mb:.0f} MiB limit",
            field="file",
        )
    upload = files.get("file")
    if upload is None:
        return api_error(
            400,
            "missing_field",
            "no file: send the recording as the multipart field 'file'",
            field="file",
        )
    fields = request.POST
    if not fields.get("subject", "").strip():
        return api_error(400, "missing_field", "the field 'subject' is required", field="subject")
    expected_sfreq = None
    if fields.get("sfreq"):
        try:
            expected_sfreq = float(fields["sfreq"])
        except ValueError:
            return api_error(400, "bad_field", "sfreq must be a number (Hz)", field="sfreq")
    simulated = _bool_field(fields.get("simulated", ""))
    if simulated == "bad":
        return api_error(400, "bad_field", "simulated must be true or false", field="simulated")
    try:
        recording = recording_upload(
            upload=upload,
            subject_code=fields["subject"].strip(),
            game=fields.get("game", "").strip().lower() or "auto",  # auto: the markers' game
            rig=caller.rig,
            user=caller.user,
            expected_sfreq=expected_sfreq,
            marker_table=files.get("markers"),
            board=fields.get("board") or None,
            error_events=fields.get("error_events") or None,
            correct_events=fields.get("correct_events") or None,
            task=fields.get("task") or None,
            simulated=simulated,
        )
    except UploadRejected as rejection:
        body = rejection.as_json()  # code, field and message, with what it names
        code, field, message = body.pop("error"), body.pop("field"), body.pop("message")
        return api_error(rejection.status, code, message, field=field, **body)
    return JsonResponse(recording_as_json(recording), status=201)


def _visible(request, recording_id: int):
    """The caller's recording ``recording_id``, or the refusal (another rig's recording is
    as absent as a missing one)."""
    caller = api_caller(request)
    if caller is None:
        return None, api_error(401, "unauthorised", UNAUTHORISED)
    if request.method != "GET":
        return None, api_error(405, "method_not_allowed", "use GET")
    recording = recordings_visible_to(caller).filter(pk=recording_id).first()
    if recording is None:
        return None, api_error(404, "not_found", f"no recording {recording_id} for this caller")
    return recording, None


@csrf_exempt  # reads only: no cookie-authenticated write
def recording_item(request, recording_id: int):
    recording, refusal = _visible(request, recording_id)
    if refusal is not None:
        return refusal
    return JsonResponse(recording_as_json(recording))


@csrf_exempt
def recording_file(request, recording_id: int):
    """The original file exactly as uploaded (a BrainVision recording: its ``.zip``)."""
    recording, refusal = _visible(request, recording_id)
    if refusal is not None:
        return refusal
    return FileResponse(
        recording.original.open("rb"), as_attachment=True, filename=recording.original_name
    )
