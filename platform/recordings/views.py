"""Staff pages for EEG sessions: list, drag-and-drop upload, session page, downloads, BIDS."""

from __future__ import annotations

import logging

from django.contrib.admin.views.decorators import staff_member_required
from django.http import FileResponse, Http404, HttpResponseBadRequest
from django.shortcuts import render
from django.views.decorators.http import require_GET, require_POST

from core import svg
from recordings.models import GAMES, Recording
from recordings.selectors import recording_list

logger = logging.getLogger(__name__)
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


SESSION_VIEWS_CACHE_S = 24 * 3600
"""How long a session's averages, spectrum and topography are kept once computed."""


def _summary_views(recording: Recording, raw, channel: str | None) -> dict:
    """The error/correct averages and spectrum at ``channel`` and the topography.

    Those of the whole recording at the default channels were computed where the upload was
    read (``report["views"]``, :func:`recordings.analysis.upload_summary`): this process
    only loads them. A chosen channel's average reads that one channel, its spectrum a few
    channels at a time; they are kept in the cache (keyed by the recording's content hash,
    so a different file is never shown another's figures). Recordings stored before the
    views were computed at upload get them here once, the same way."""
    from django.core.cache import cache

    from recordings import analysis

    stored = (recording.report or {}).get("views")
    if stored is not None and channel is None:
        return {"erp": stored["erp"], "spectrum": stored["spectrum"],
                "topography": stored["topography"]}  # fmt: skip
    stored_spectrum = (stored or {}).get("spectrum") or {}
    key = f"recordings:session-views:{recording.pk}:{recording.sha256[:16]}"
    topography = (
        stored["topography"]
        if stored is not None
        else cache.get(f"{key}:topography", default=False)
    )
    if topography is False:  # None is a valid, cached answer (a class is missing)
        topography = analysis.errp_topography(raw)
        cache.set(f"{key}:topography", topography, SESSION_VIEWS_CACHE_S)
    at_channel = cache.get(f"{key}:{channel or ''}")
    if at_channel is None:
        at_channel = {
            "erp": analysis.erp_with_bands(raw, channel),
            "spectrum": analysis.spectrum_at(stored_spectrum, channel)
            if "by_channel" in stored_spectrum
            else analysis.power_spectrum(raw, channel),
        }
        cache.set(f"{key}:{channel or ''}", at_channel, SESSION_VIEWS_CACHE_S)
    return {**at_channel, "topography": topography}


def _session_views(recording: Recording, channel: str | None, start_s: float) -> dict:
    """The session page's views computed from the stored recording (on S3 a download kept for
    the next views, :func:`core.media.kept_local_copy`).

    The file is opened without loading it: the raw page reads its 10 s, the averages read
    their channels, the spectrum a few channels at a time, and what covers the whole
    recording is computed once (:func:`_summary_views`)."""
    import mne

    from core import media
    from recordings import analysis

    with media.kept_local_copy(recording.normalised.name, recording.sha256) as path:
        raw = mne.io.read_raw_fif(path, preload=False, verbose="error")
        summary = _summary_views(recording, raw, channel)
        window = analysis.raw_window(raw, start_s)
        raw.close()
    erp, spectrum, topo = summary["erp"], summary["spectrum"], summary["topography"]
    views: dict = {"erp": erp, "window": window, "spectrum": spectrum, "topography": topo}
    where = channel or ", ".join((erp or {}).get("channels", [])) or "—"
    if erp and erp.get("times_ms"):
        views["erp_chart"] = svg.line_chart(
            erp["times_ms"],
            [
                {
                    "label": f"error (n={erp['n_error']})",
                    "y": erp["error_uv"],
                    "band": erp["error_ci_uv"],
                    "colour": svg.OUTCOME_COLOURS["error"],
                },
                {
                    "label": f"correct (n={erp['n_correct']})",
                    "y": erp["correct_uv"],
                    "band": erp["correct_ci_uv"],
                    "colour": svg.OUTCOME_COLOURS["correct"],
                },
                {
                    "label": "error − correct",
                    "y": erp["difference_uv"],
                    "colour": svg.OUTCOME_COLOURS["difference"],
                },
            ],  # fmt: skip
            x_label="ms after the action (bands: 95 % confidence of each mean)",
            y_label=f"µV ({where})",
            zero_line=True,
            empty="needs both error and correct actions",
        )
    views["psd_chart"] = svg.line_chart(
        spectrum["freqs"],
        [
            {"label": spectrum["channel"], "y": spectrum["channel_db"], "colour": svg.PALETTE[0]},
            {"label": "median of all channels", "y": spectrum["median_db"], "colour": "#868e96"},
        ],
        x_label="Hz",
        y_label="dB re 1 µV²/Hz",
        height=260,
    )
    views["traces"] = svg.stacked_traces(window["times"], window["channels"], window["markers"])
    if topo:
        views["scalp"] = svg.scalp_map(
            topo["points"],
            title=f"error − correct, {topo['window_ms'][0]}-{topo['window_ms'][1]} ms",
        )
    return views


@staff_required
@require_GET
def recording_detail(request, recording_id: int):
    """A session: metadata, marker timeline, the error and correct averages with confidence
    bands at a chosen channel (``?channel=``), the power spectrum, the ErrP topography, a
    page of raw signal (``?t=`` seconds from the start, 10 s a page), the epochs dropped and
    why, and channel quality."""
    from django.http import HttpResponseBadRequest

    recording = _recording_or_404(recording_id)
    report = recording.report or {}
    channel = request.GET.get("channel") or None
    if channel is not None and channel not in (recording.channel_names or []):
        return HttpResponseBadRequest(f"channel: no channel {channel[:40]!r} in this session")
    try:
        start_s = float(request.GET.get("t") or 0.0)
    except ValueError:
        return HttpResponseBadRequest("t must be a number of seconds from the start")
    if not 0.0 <= start_s <= max(recording.duration_s, 0.0) or start_s != start_s:
        return HttpResponseBadRequest(
            f"t must be between 0 and {recording.duration_s:.0f} s (the session's length)"
        )
    try:
        views = _session_views(recording, channel, start_s)
    except (OSError, ValueError, RuntimeError) as error:  # a file gone from storage, unreadable
        logger.warning("session %s: the stored file is unreadable: %s", recording.pk, error)
        return render(
            request,
            "recordings/detail.html",
            {
                "recording": recording,
                "quality": report.get("channel_quality", []),
                "timeline": svg.timeline(report.get("timeline", []), duration=recording.duration_s),
                "unreadable": f"{type(error).__name__}: {error}"[:300],
                "channels": recording.channel_names or [],
            },
        )
    window = views["window"]
    context = {
        "recording": recording,
        "quality": report.get("channel_quality", []),
        "timeline": svg.timeline(report.get("timeline", []), duration=recording.duration_s),
        "erp": views["erp"],
        "erp_chart": views.get("erp_chart"),
        "psd_chart": views["psd_chart"],
        "traces": views["traces"],
        "scalp": views.get("scalp"),
        "window": window,
        "previous_t": max(window["start_s"] - window["span_s"], 0.0),
        "next_t": window["start_s"] + window["span_s"]
        if window["start_s"] + window["span_s"] < window["duration_s"]
        else None,
        "channel": channel,
        "channels": recording.channel_names or [],
        "dropped": (views["erp"] or {}).get("dropped", []),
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
