"""Staff pages for EEG sessions: list, drag-and-drop upload, session page, downloads, BIDS."""

from __future__ import annotations

import logging

from django.contrib.admin.views.decorators import staff_member_required
from django.http import FileResponse, Http404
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
    from recordings.selectors import recording_tasks
    from recordings.services import upload_suffixes

    formats = sorted(set(upload_suffixes().values()))
    game = request.GET.get("game") or None
    subject = request.GET.get("subject") or None
    task = request.GET.get("task") or None
    file_format = request.GET.get("format") or None
    if game not in (None, *dict(GAMES)):
        return _bad_request(request, None, "game: not one of " + ", ".join(dict(GAMES)))
    if file_format not in (None, *formats):
        return _bad_request(request, None, "format: not one of " + ", ".join(formats))
    tasks = recording_tasks()
    if task not in (None, *tasks):
        task = None  # no recording of that task: the filter shows all, it names none
    return render(
        request,
        "recordings/index.html",
        {
            "recordings": recording_list(
                game=game, subject=subject, task=task, file_format=file_format
            )[:500],
            "games": GAMES,
            "game": game,
            "subject": subject,
            "tasks": tasks,
            "task": task,
            "formats": formats,
            "format": file_format,
        },
    )


@staff_required
@require_GET
def recording_upload_page(request):
    """The drag-and-drop upload; a file without ErrP Lab markers is answered with its events
    and their counts, and the mapping fields here say which are errors and which correct."""
    from eeg.events import TASK_RE

    return render(
        request,
        "recordings/upload.html",
        {"games": GAMES, "task_pattern": TASK_RE.pattern.strip("^$")},
    )


SESSION_VIEWS_CACHE_S = 24 * 3600
"""How long a session's averages, spectrum and topography are kept once computed."""
SESSION_VIEWS_VERSION = 2
"""Part of the cache keys: figures cached in an older shape are never shown."""


class _BadQuery(ValueError):
    """A query parameter of the session page that cannot be used: the reason in words."""


def _query_number(request, name: str, default: float, low: float, high: float, unit: str):
    """``request.GET[name]`` as a plain decimal number within ``[low, high]`` (``default``
    when absent or empty). Only ASCII digits, one sign and one point, 32 characters at most:
    no exponent, ``nan``, ``inf``, hexadecimal or other scripts' digits."""
    import re

    text = request.GET.get(name, "")
    if text == "":
        return default
    if len(text) > 32 or not re.fullmatch(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)", text):
        raise _BadQuery(f"{name} must be a plain number of {unit} (like 12.5)")
    value = float(text)
    if not low <= value <= high:
        raise _BadQuery(f"{name} must be between {low:g} and {high:g} {unit}")
    return value


def _session_query(request, recording: Recording) -> dict:
    """The session page's choices from its query, each checked: ``channel`` (one of the
    recording's, or empty: the fronto-central mean), ``t`` (s), ``from``/``to`` (ms of the
    topography's window), ``filter`` (the raw view's) and ``scale`` (µV a lane, or auto).

    Raises
    ------
    _BadQuery
        With the reason, shown on the styled 400 page."""
    from recordings import analysis
    from recordings.session_svg import NICE_SCALES_UV

    channel = request.GET.get("channel") or None
    if channel is not None and channel not in _eeg_channels(recording):
        shown = "".join(c if c.isprintable() else "?" for c in channel[:40])
        where = "EEG channel" if channel in (recording.channel_names or []) else "channel"
        raise _BadQuery(f"channel: no {where} {shown!r} in this session")
    duration = max(float(recording.duration_s or 0.0), 0.0)
    start_s = _query_number(request, "t", 0.0, 0.0, duration, "seconds from the start")
    low, high = analysis.EPOCH_MS
    from_ms = _query_number(request, "from", analysis.TOPO_WINDOW_MS[0], low, high, "ms")
    to_ms = _query_number(request, "to", analysis.TOPO_WINDOW_MS[1], low, high, "ms")
    if not from_ms < to_ms:
        raise _BadQuery("from must be before to (ms after the action)")
    errors = request.GET.get("topo") or "errors"
    if errors not in analysis.TOPO_ERRORS:
        raise _BadQuery(f"topo must be one of {', '.join(analysis.TOPO_ERRORS)}")
    filter_key = request.GET.get("filter") or "hp1"
    if filter_key not in analysis.RAW_FILTERS:
        raise _BadQuery(f"filter must be one of {', '.join(analysis.RAW_FILTERS)}")
    scale = request.GET.get("scale") or "auto"
    if scale != "auto" and scale not in {str(s) for s in NICE_SCALES_UV}:
        raise _BadQuery(
            f"scale must be auto or one of {', '.join(str(s) for s in NICE_SCALES_UV)} µV"
        )
    return {"channel": channel, "t": start_s, "from": from_ms, "to": to_ms, "topo": errors,
            "filter": filter_key, "scale": None if scale == "auto" else int(scale)}  # fmt: skip


def _eeg_channels(recording: Recording) -> list[str]:
    """The EEG channels of a recording (those with a spectrum stored at upload; every
    channel of a recording stored before the spectra were)."""
    views = (recording.report or {}).get("views") or {}
    by_channel = (views.get("spectrum") or {}).get("by_channel")
    return list(by_channel) if by_channel else list(recording.channel_names or [])


def _bad_request(request, recording: Recording | None, reason: str, *, status: int = 400):
    """The styled error page (the site's own template) with ``reason``: a 400 by default."""
    return render(
        request,
        "core/bad_request.html",
        {
            "reason": reason,
            "recording": recording,
            "back": f"/recordings/{recording.pk}/" if recording else "/recordings/",
        },
        status=status,
    )


def _recording_or_404(recording_id: int) -> Recording:
    recording = Recording.objects.select_related("subject", "rig").filter(pk=recording_id).first()
    if recording is None:
        raise Http404(f"no recording {recording_id}")
    return recording


def _summary_views(recording: Recording, raw, channel: str | None) -> dict:
    """The averages (per outcome) and spectrum at ``channel`` (None: the fronto-central mean)
    and what any window's topography needs.

    Those of the whole recording at the fronto-central mean were computed where the upload
    was read (``report["views"]``, :func:`recordings.analysis.upload_summary`): this process
    only loads them; the spectrum at any channel comes from its stored per-channel spectra.
    A chosen channel's average reads that one channel; it is kept in the cache (keyed by the
    recording's content hash, so a different file is never shown another's figures).
    Recordings stored before a figure had its present shape get it here once, the same way."""
    from django.core.cache import cache

    from recordings import analysis

    stored = (recording.report or {}).get("views") or {}
    key = (
        f"recordings:session-views:v{SESSION_VIEWS_VERSION}:{recording.pk}:{recording.sha256[:16]}"
    )

    def cached(name: str, compute):
        value = cache.get(f"{key}:{name}", default=False)
        if value is False:  # None is a valid, cached answer (a class is missing)
            value = compute()
            cache.set(f"{key}:{name}", value, SESSION_VIEWS_CACHE_S)
        return value

    stored_erp = stored.get("erp")
    if channel is None and stored_erp is not None and "classes" in stored_erp:
        erp = stored_erp
    else:
        erp = cached(f"erp:{channel or ''}", lambda: analysis.erp_with_bands(raw, channel))
    whole = stored.get("spectrum") or {}
    if "by_channel" not in whole:
        whole = cached("spectrum", lambda: analysis.power_spectrum(raw))
    topography = stored.get("topography")
    if topography is None or "classes" not in topography:
        if "topography" in stored and topography is None:
            pass  # computed at upload: none (a class is missing, no known position)
        else:
            topography = cached("topography", lambda: analysis.topography_data(raw))
    return {"erp": erp, "spectrum": analysis.spectrum_at(whole, channel),
            "topography": topography}  # fmt: skip


ERP_COLOURS = {
    "commission": svg.OUTCOME_COLOURS["commission"],
    "omission": svg.OUTCOME_COLOURS["omission"],
    "correct": svg.OUTCOME_COLOURS["correct"],
    "commission − correct": "#7a2604",
    "omission − correct": "#2f1d73",
}
"""The averages' colours: each outcome's, and a darker one for each difference."""
RAW_LANE_SDS = 8
"""The raw view's lane, by default: this many times the recording's median channel SD."""


def _session_views(recording: Recording, query: dict) -> dict:
    """The session page's views computed from the stored recording (on S3 a download kept for
    the next views, :func:`core.media.kept_local_copy`).

    The file is opened without loading it: the raw page reads its 10 s, the averages read
    their channels, and what covers the whole recording is computed once
    (:func:`_summary_views`). The raw view's scale is one per recording (``query["scale"]``
    or :data:`RAW_LANE_SDS` times the median channel's SD at upload), never the page's."""
    import mne

    from core import media
    from recordings import analysis
    from recordings.session_svg import nice_scale, topomap, traces

    channel = query["channel"]
    with media.kept_local_copy(recording.normalised.name, recording.sha256) as path:
        raw = mne.io.read_raw_fif(path, preload=False, verbose="error")
        summary = _summary_views(recording, raw, channel)
        window = analysis.raw_window(raw, query["t"], filter_key=query["filter"])
        raw.close()
    erp, spectrum, topo_data = summary["erp"], summary["spectrum"], summary["topography"]
    quality = analysis.quality_of(recording.report or {})
    median_sd = quality.get("median_sd_uv") or 0.0
    auto_lane = nice_scale(RAW_LANE_SDS * median_sd) if median_sd else 100
    lane_uv = query["scale"] or auto_lane
    views: dict = {"erp": erp, "window": window, "spectrum": spectrum, "quality": quality,
                   "lane_uv": lane_uv, "auto_lane_uv": auto_lane}  # fmt: skip
    where = channel or ", ".join((erp or {}).get("channels", [])) or "—"
    if erp and erp.get("times_ms"):
        series = [
            {
                "label": f"{name} (n={c['n']})",
                "y": c["mean_uv"],
                "band": c["ci_uv"],
                "colour": ERP_COLOURS[name],
            }  # fmt: skip
            for name, c in erp["classes"].items()
        ]
        views["erp_chart"] = svg.line_chart(
            erp["times_ms"],
            series,
            x_label="ms after the action (bands: 95 % confidence of each mean)",
            y_label=f"µV ({where})",
            zero_line=True,
            empty="needs both error and correct actions",
        )
        views["difference_chart"] = svg.line_chart(
            erp["times_ms"],
            [
                {
                    "label": f"{name} − correct",
                    "y": values,
                    "colour": ERP_COLOURS[f"{name} − correct"],
                }  # fmt: skip
                for name, values in erp["differences"].items()
            ],
            x_label="ms after the action",
            y_label=f"µV ({where})",
            zero_line=True,
            height=260,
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
    views["traces"] = traces(window["times"], window["channels"], window["markers"],
                             lane_uv=lane_uv)  # fmt: skip
    if topo_data:
        try:
            topo = analysis.topography_at(
                topo_data, query["from"], query["to"], errors=query["topo"]
            )
        except ValueError as error:
            raise _BadQuery(f"topography: {error}") from None
        views["topography"] = topo
        views["scalp"] = topomap(
            topo,
            title=f"{query['topo']} − correct, {query['from']:g} to {query['to']:g} ms "
            f"(n={topo['n_error']} / {topo['n_correct']})",
        )
    return views


def _format_label(recording: Recording) -> str:
    """The recording's format as people call it; a CSV's dialect read from the original's
    first bytes (kept in the cache: the original is not opened again)."""
    from django.core.cache import cache

    from recordings import analysis

    if recording.file_format != "csv":
        return analysis.format_label(recording.file_format)
    key = f"recordings:format:{recording.pk}:{recording.sha256[:16]}"
    label = cache.get(key)
    if label is None:
        try:
            with recording.original.open("rb") as handle:
                head = handle.read(16)
        except (OSError, ValueError):
            head = None
        label = analysis.format_label("csv", head)
        cache.set(key, label, None)  # the bytes of a stored original never change
    return label


@staff_required
@require_GET
def recording_detail(request, recording_id: int):
    """A session: metadata, marker timeline, the commission, omission and correct averages
    with confidence bands at a chosen channel or the fronto-central mean (``?channel=``; the
    spectrum at the same choice), the ErrP topomap of a chosen window (``?from=&to=`` ms), a
    page of raw signal (``?t=`` seconds from the start, 10 s a page, ``?filter=``,
    ``?scale=`` µV a lane), the epochs dropped and why, and channel quality with reasons.
    A query that cannot be used is a styled 400 page saying why."""
    from recordings import analysis

    recording = _recording_or_404(recording_id)
    report = recording.report or {}
    try:
        query = _session_query(request, recording)
    except _BadQuery as error:
        return _bad_request(request, recording, str(error))
    base = {
        "recording": recording,
        "format_label": _format_label(recording),
        "quality": analysis.quality_of(report),
        "timeline": svg.timeline(report.get("timeline", []), duration=recording.duration_s),
        "channels": _eeg_channels(recording),
        "query": query,
        "channel": query["channel"],
        "filters": [(key, words) for key, (_, _, words) in analysis.RAW_FILTERS.items()],
        "topo_choices": [
            ("errors", "errors − correct"),
            ("commission", "commission − correct"),
            ("omission", "omission − correct"),
        ],
    }
    try:
        views = _session_views(recording, query)
    except _BadQuery as error:
        return _bad_request(request, recording, str(error))
    except (OSError, ValueError, RuntimeError) as error:  # a file gone from storage, unreadable
        logger.warning("session %s: the stored file is unreadable: %s", recording.pk, error)
        return render(
            request,
            "recordings/detail.html",
            {**base, "unreadable": f"{type(error).__name__}: {error}"[:300]},
        )
    from recordings.session_svg import NICE_SCALES_UV

    window = views["window"]
    from urllib.parse import urlencode

    kept = {"channel": query["channel"], "topo": query["topo"], "from": f"{query['from']:g}",
            "to": f"{query['to']:g}", "filter": query["filter"], "scale": query["scale"]}  # fmt: skip
    context = {
        **base,
        "kept_query": urlencode({k: v for k, v in kept.items() if v is not None}),
        "quality": views["quality"],
        "erp": views["erp"],
        "erp_chart": views.get("erp_chart"),
        "difference_chart": views.get("difference_chart"),
        "spectrum": views["spectrum"],
        "psd_chart": views["psd_chart"],
        "traces": views["traces"],
        "scalp": views.get("scalp"),
        "topography": views.get("topography"),
        "window": window,
        "window_end": min(window["start_s"] + window["span_s"], window["duration_s"]),
        "lane_uv": views["lane_uv"],
        "auto_lane_uv": views["auto_lane_uv"],
        "lane_sds": RAW_LANE_SDS,
        "scales": NICE_SCALES_UV,
        "previous_t": max(window["start_s"] - window["span_s"], 0.0),
        "next_t": window["start_s"] + window["span_s"]
        if window["start_s"] + window["span_s"] < window["duration_s"]
        else None,
        "dropped": (views["erp"] or {}).get("dropped", []),
    }
    return render(request, "recordings/detail.html", context)


@staff_required
@require_GET
def recording_original(request, recording_id: int):
    """The file as uploaded, byte for byte; a styled 404 saying so when storage lost it."""
    recording = _recording_or_404(recording_id)
    try:
        handle = recording.original.open("rb")
    except OSError:
        logger.warning("session %s: the original file is gone from storage", recording.pk)
        return _bad_request(
            request,
            recording,
            "the original file of this session is no longer in storage",
            status=404,
        )
    return FileResponse(handle, as_attachment=True, filename=recording.original_name)


@staff_required
@require_POST
def recording_export_bids(request):
    from recordings.bids import discard, export_bids_zip

    ids = [int(i) for i in request.POST.getlist("recording") if i.isdigit()]
    recordings = list(Recording.objects.filter(pk__in=ids).select_related("subject"))
    if not recordings:
        return _bad_request(request, None, "select at least one recording to export")
    archive = export_bids_zip(recordings)
    handle = open(archive, "rb")  # noqa: SIM115 - FileResponse closes it
    discard(archive)  # nothing stays under var/tmp: the open handle still reads the zip
    return FileResponse(handle, as_attachment=True, filename="errp-lab-bids.zip")


@staff_required
@require_GET
def recording_file_formats(request):
    """The one table of recording files (:func:`eeg.io.suffixes.as_json`: each format's
    endings, partners and side-cars, the endings an upload takes) for the upload page, which
    groups dropped files by it instead of keeping rules of its own."""
    from django.http import JsonResponse

    from eeg.io.suffixes import as_json

    return JsonResponse(as_json())
