"""Staff pages for EEG sessions: list, drag-and-drop upload, session page, downloads, BIDS."""

from __future__ import annotations

from django.contrib.admin.views.decorators import staff_member_required
from django.http import FileResponse, Http404, HttpResponseBadRequest
from django.shortcuts import render
from django.views.decorators.http import require_GET, require_POST

from core import svg
from recordings.models import GAMES, Recording
from recordings.selectors import recording_list

staff_required = staff_member_required(login_url="login")


@staff_required
@require_GET
def recording_index(request):
    game = request.GET.get("game") or None
    subject = request.GET.get("subject") or None
    return render(
        request,
        "recordings/index.html",
        {
            "recordings": recording_list(game=game, subject=subject)[:500],
            "games": GAMES,
            "game": game,
            "subject": subject,
        },
    )


@staff_required
@require_GET
def recording_upload_page(request):
    return render(request, "recordings/upload.html", {"games": GAMES})


def _recording_or_404(recording_id: int) -> Recording:
    recording = Recording.objects.select_related("subject", "rig").filter(pk=recording_id).first()
    if recording is None:
        raise Http404(f"no recording {recording_id}")
    return recording


@staff_required
@require_GET
def recording_detail(request, recording_id: int):
    recording = _recording_or_404(recording_id)
    report = recording.report or {}
    erp = report.get("erp")
    erp_chart = None
    if erp:
        erp_chart = svg.line_chart(
            erp["times_ms"],
            [
                {"label": f"error (n={erp['n_error']})", "y": erp["error_uv"], "colour": "#d9480f"},
                {
                    "label": f"correct (n={erp['n_correct']})",
                    "y": erp["correct_uv"],
                    "colour": "#2b8a3e",
                },
                {"label": "error − correct", "y": erp["difference_uv"], "colour": "#1d2330"},
            ],
            x_label="ms after the action",
            y_label=f"µV ({', '.join(erp['channels'])})",
            zero_line=True,
        )
    context = {
        "recording": recording,
        "quality": report.get("channel_quality", []),
        "timeline": svg.timeline(report.get("timeline", []), duration=recording.duration_s),
        "erp": erp,
        "erp_chart": erp_chart,
    }
    return render(request, "recordings/detail.html", context)


@staff_required
@require_GET
def recording_original(request, recording_id: int):
    recording = _recording_or_404(recording_id)
    return FileResponse(
        recording.original.open("rb"), as_attachment=True, filename=recording.original_name
    )


@staff_required
@require_POST
def recording_export_bids(request):
    from recordings.bids import discard, export_bids_zip

    ids = [int(i) for i in request.POST.getlist("recording") if i.isdigit()]
    recordings = list(Recording.objects.filter(pk__in=ids).select_related("subject"))
    if not recordings:
        return HttpResponseBadRequest("select at least one recording to export")
    archive = export_bids_zip(recordings)
    handle = open(archive, "rb")  # noqa: SIM115 - FileResponse closes it
    discard(archive)  # nothing stays under var/tmp: the open handle still reads the zip
    return FileResponse(handle, as_attachment=True, filename="errp-lab-bids.zip")
