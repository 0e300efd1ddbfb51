"""What browsers report about their timing, read: frame statistics pooled over trials, the
poor-timing rules, and the browser and OS named by a user-agent string. Pure functions;
:func:`studies.services.records_ingest` stores what they compute."""

from __future__ import annotations

import math

from django.conf import settings


def pooled_frame_intervals(parts: list[dict]) -> tuple[float, float]:
    """Grand mean and pooled SD of frame intervals from per-trial summaries."""
    n_total = sum(p["frames"] for p in parts)
    if n_total == 0:
        return 0.0, 0.0
    mean = sum(p["frames"] * p["mean"] for p in parts) / n_total
    if n_total < 2:
        return mean, 0.0
    ss = sum(
        max(p["frames"] - 1, 0) * p["sd"] ** 2 + p["frames"] * (p["mean"] - mean) ** 2
        for p in parts
    )
    return mean, math.sqrt(ss / (n_total - 1))


def timing_problems(session) -> list[str]:
    """Why a session's timing is poor (empty when it is fine), by ``STUDIES_POOR_TIMING``."""
    limits = settings.STUDIES_POOR_TIMING
    notes = []
    if session.refresh_hz is not None and session.refresh_hz < limits["min_refresh_hz"]:
        notes.append(f"refresh rate {session.refresh_hz:.0f} Hz < {limits['min_refresh_hz']:g} Hz")
    if (
        session.frame_interval_sd_ms is not None
        and session.frame_interval_sd_ms > limits["max_frame_sd_ms"]
    ):
        notes.append(
            f"frame-interval SD {session.frame_interval_sd_ms:.1f} ms > "
            f"{limits['max_frame_sd_ms']:g} ms"
        )
    if session.frames and session.dropped_frames / session.frames > limits["max_dropped_fraction"]:
        notes.append(
            f"{session.dropped_frames} of {session.frames} frames dropped "
            f"(> {limits['max_dropped_fraction']:.0%})"
        )
    planned = session.planned_moves()
    if planned and session.late_onsets / planned > limits["max_late_onset_fraction"]:
        notes.append(f"{session.late_onsets} moves painted a frame or more late")
    if (
        session.timer_resolution_ms is not None
        and session.timer_resolution_ms > limits["max_timer_resolution_ms"]
    ):
        notes.append(f"timer resolution {session.timer_resolution_ms:g} ms")
    if session.hidden_count:
        notes.append(f"page hidden {session.hidden_count} times during trials")
    return notes


def browser_from_user_agent(ua: str) -> str:
    """``"Chrome 120"``, ``"Firefox 121"``, ... or ``"unknown"``."""
    for token, name in (
        ("Edg/", "Edge"),
        ("OPR/", "Opera"),
        ("Firefox/", "Firefox"),
        ("Chromium/", "Chromium"),
        ("HeadlessChrome/", "Chrome (headless)"),
        ("Chrome/", "Chrome"),
        ("Safari/", "Safari"),
    ):
        if token in ua:
            version = ua.split(token, 1)[1].split(" ", 1)[0].split(".", 1)[0]
            return f"{name} {version}".strip()
    return "unknown"


def os_from_user_agent(ua: str) -> str:
    """``"Windows"``, ``"macOS"``, ``"Android"``, ... or ``"unknown"``."""
    for token, name in (
        ("Windows", "Windows"),
        ("Android", "Android"),
        ("iPhone", "iOS"),
        ("iPad", "iPadOS"),
        ("Mac OS X", "macOS"),
        ("CrOS", "ChromeOS"),
        ("Linux", "Linux"),
    ):
        if token in ua:
            return name
    return "unknown"
