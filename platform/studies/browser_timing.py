"""What browsers report about their timing, read: frame statistics pooled over trials, the
poor-timing rules, and the browser and OS named by a user-agent string. Pure functions;
:func:`studies.services.records_ingest` stores what they compute."""

from __future__ import annotations

import math

from django.conf import settings


def add_frame_reports(sums: dict, parts: list[dict]) -> dict:
    """``sums`` (a session's ``frame_sums``) with the trial frame reports ``parts`` added.

    Kept: frames ``n``, ``sum_f_mean`` (sum of frames x mean), ``sum_f_mean_sq``,
    ``sum_within`` (sum of (frames - 1) x sd^2), ``sum_f_p95``, ``max``, the counts, and the
    per-report medians (bounded: a session stores at most its timing budget of reports).
    """
    out = {
        "n": 0, "sum_f_mean": 0.0, "sum_f_mean_sq": 0.0, "sum_within": 0.0, "sum_f_p95": 0.0,
        "max": None, "dropped": 0, "late_onsets": 0, "hidden": 0, "medians": [],
        **sums,
    }  # fmt: skip
    out["medians"] = list(out["medians"])
    for p in parts:
        f = p["frames"]
        out["n"] += f
        out["sum_f_mean"] += f * p["mean"]
        out["sum_f_mean_sq"] += f * p["mean"] ** 2
        out["sum_within"] += max(f - 1, 0) * p["sd"] ** 2
        out["sum_f_p95"] += f * p["p95"]
        out["max"] = p["max"] if out["max"] is None else max(out["max"], p["max"])
        out["dropped"] += p["dropped"]
        out["late_onsets"] += p["late_onsets"]
        out["hidden"] += p["hidden"]
        out["medians"].append(p["median"])
    return out


def frame_statistics(sums: dict) -> dict | None:
    """The session's frame statistics from its running sums (None before any frame):
    grand mean and pooled SD of frame intervals (within-trial and between-trial variance,
    from sums), frames-weighted p95, max, median of the medians, and the counts."""
    n = sums.get("n", 0)
    if not n:
        return None
    mean = sums["sum_f_mean"] / n
    between = max(sums["sum_f_mean_sq"] - n * mean**2, 0.0)
    sd = math.sqrt((sums["sum_within"] + between) / (n - 1)) if n > 1 else 0.0
    medians = sorted(sums["medians"])
    median = medians[len(medians) // 2]
    return {
        "frames": n,
        "mean": mean,
        "sd": sd,
        "p95": sums["sum_f_p95"] / n,
        "max": sums["max"],
        "refresh_hz": round(1000.0 / median, 1) if median > 0 else None,
        "dropped": sums["dropped"],
        "late_onsets": sums["late_onsets"],
        "hidden": sums["hidden"],
    }


def timing_problems(session, *, planned_moves: int | None = None) -> list[str]:
    """Why a session's timing is poor (empty when it is fine), by ``STUDIES_POOR_TIMING``.

    ``planned_moves``: the session's main-phase moves when the caller knows them (the records
    path, from the plan index), so that the plan need not be read; else from the plan.
    """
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
    planned = session.planned_moves() if planned_moves is None else planned_moves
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
