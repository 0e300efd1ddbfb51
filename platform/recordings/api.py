"""The rig API: ``POST /api/recordings/`` (multipart ``file`` + metadata), reads of one's own.

Authentication: ``Authorization: Token <token>`` (a rig) or a staff session (with CSRF).
Errors are JSON ``{"error": code, "field": name, "message": text}`` with a 4xx status.
"""

from __future__ import annotations

from django.http import JsonResponse
from django.middleware.csrf import CsrfViewMiddleware
from django.views.decorators.csrf import csrf_exempt

from recordings.auth import api_caller
from recordings.selectors import recording_as_json, recordings_visible_to
from recordings.services import UploadRejected, recording_upload
from recordings.uploads import HashingTemporaryFileUploadHandler


def _error(status: int, code: str, message: str, field: str = "") -> JsonResponse:
    return JsonResponse({"error": code, "field": field, "message": message}, status=status)


def _csrf_failure(request):
    check = CsrfViewMiddleware(lambda r: None)
    return check.process_view(request, None, (), {})


@csrf_exempt  # token callers carry no cookie; session callers are checked below
def recordings_collection(request):
    # Stream uploads to disk with hashing before anything touches request.POST / FILES.
    request.upload_handlers = [HashingTemporaryFileUploadHandler(request)]
    caller = api_caller(request)
    if caller is None:
        return _error(
            401, "unauthorised", "send 'Authorization: Token <rig token>' or log in as staff"
        )
    if caller.rig is None and request.method == "POST" and _csrf_failure(request) is not None:
        return _error(403, "csrf", "CSRF token missing or wrong (send X-CSRFToken)")
    if request.method == "GET":
        recordings = recordings_visible_to(caller)[:200]
        return JsonResponse({"recordings": [recording_as_json(r) for r in recordings]})
    if request.method != "POST":
        return _error(405, "method_not_allowed", "use GET or POST")

    files = request.FILES  # parses the body through the handler above
    too_large = getattr(request, "upload_too_large", None)
    if too_large:
        from django.conf import settings

        limit_mb = settings.RECORDINGS_MAX_UPLOAD_BYTES / 1024**2
        return _error(
            413, "too_large", f"'{too_large}' is larger than the {limit_mb:.0f} MiB limit", "file"
        )
    upload = files.get("file")
    if upload is None:
        return _error(
            400,
            "missing_field",
            "no file: send the recording as the multipart field 'file'",
            "file",
        )
    fields = request.POST
    if not fields.get("subject", "").strip():
        return _error(400, "missing_field", "the field 'subject' is required", "subject")
    expected_sfreq = None
    if fields.get("sfreq"):
        try:
            expected_sfreq = float(fields["sfreq"])
        except ValueError:
            return _error(400, "bad_field", "sfreq must be a number (Hz)", "sfreq")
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
        )
    except UploadRejected as rejection:
        return JsonResponse(rejection.as_json(), status=rejection.status)
    return JsonResponse(recording_as_json(recording), status=201)


def recording_item(request, recording_id: int):
    caller = api_caller(request)
    if caller is None:
        return _error(
            401, "unauthorised", "send 'Authorization: Token <rig token>' or log in as staff"
        )
    recording = recordings_visible_to(caller).filter(pk=recording_id).first()
    if recording is None:  # another rig's recording is as absent as a missing one
        return _error(404, "not_found", f"no recording {recording_id} for this caller")
    return JsonResponse(recording_as_json(recording))
