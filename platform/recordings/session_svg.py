"""The session page's own SVG figures, drawn on the server in :mod:`core.svg`'s palette: the
raw-signal page at a fixed scale (each channel clipped to its lane, a scale bar) and the
interpolated topomap with its colour bar. Every text is at least 11 px at the figure's own
size (the page never draws it smaller: it scrolls instead)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from html import escape

from django.utils.safestring import SafeString, mark_safe

from core.svg import OUTCOME_COLOURS, _fmt, _ticks, line_chart

NICE_SCALES_UV = (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000)
"""The lane heights (µV) the raw view offers."""


def nice_scale(value_uv: float) -> int:
    """The smallest of :data:`NICE_SCALES_UV` at or above ``value_uv`` (the largest when none
    is)."""
    for scale in NICE_SCALES_UV:
        if scale >= value_uv:
            return scale
    return NICE_SCALES_UV[-1]


def traces(
    times: Sequence[float],
    channels: Sequence[dict],
    markers: Sequence[dict] = (),
    *,
    lane_uv: float,
    width: int = 900,
    row_height: int = 30,
) -> SafeString:
    """Channels one under another over a shared time axis at one fixed scale: ``lane_uv`` µV
    is one lane's height (the same on every page), a channel's trace is clipped to its lane
    (a clipped channel says so on hover and is marked ``✂`` by its name), a scale bar shows
    ``lane_uv`` and one second. ``channels``: ``{"name", "uv": [...]}``; ``markers``:
    ``{"t", "outcome"}`` as vertical lines in their outcome's colour."""
    left, right, top, bottom = 64, 96, 8, 40
    xs = [float(t) for t in times]
    if not xs or not channels:
        return line_chart([], [], x_label="s", empty="no signal in this window")
    height = top + bottom + row_height * len(channels)
    t0, t1 = xs[0], xs[-1] if xs[-1] > xs[0] else xs[0] + 1
    plot_w = width - left - right
    lane_uv = float(lane_uv) if lane_uv and lane_uv > 0 else 1.0
    half = lane_uv / 2

    def px(t: float) -> float:
        return left + (t - t0) / (t1 - t0) * plot_w

    parts = [
        f'<svg viewBox="0 0 {width} {height}" width="{width}" class="chart traces" role="img" '
        f'data-lane-uv="{_fmt(lane_uv)}" xmlns="http://www.w3.org/2000/svg">'
    ]
    for m in markers:
        x = px(float(m["t"]))
        colour = OUTCOME_COLOURS.get(m["outcome"], "#868e96")
        parts.append(
            f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{top}" y2="{height - bottom}" stroke="{colour}" stroke-width="1" opacity="0.7"><title>{float(m["t"]):.2f} s {escape(m["outcome"])}</title></line>'
        )
    for row, c in enumerate(channels):
        mid = top + row_height * (row + 0.5)
        values = [float(v) for v in c["uv"]]
        clipped = sum(1 for v in values if abs(v) > half)
        points = " ".join(
            f"{px(t):.1f},{mid - max(-half, min(half, v)) / lane_uv * row_height:.1f}"
            for t, v in zip(xs, values, strict=False)
        )
        name = escape(c["name"])
        note = (
            f"{name}: {clipped} of {len(values)} points beyond ±{_fmt(half)} µV, clipped to its lane"
            if clipped
            else f"{name}: within ±{_fmt(half)} µV"
        )
        parts.append(
            f'<text x="{left - 6}" y="{mid + 4:.1f}" text-anchor="end" font-size="11">{"✂ " if clipped else ""}{name}</text>'
            f'<polyline points="{points}" fill="none" stroke="#1d2330" stroke-width="0.8" data-channel="{name}" data-clipped="{clipped}"><title>{note}</title></polyline>'
        )
    for tick in _ticks(t0, t1, 10):
        parts.append(
            f'<text x="{px(tick):.1f}" y="{height - 24}" text-anchor="middle" font-size="11">{_fmt(tick)} s</text>'
        )
    # Scale bars: one lane's height in µV right of the traces, one second under them.
    bar_x = width - right + 14
    bar_bottom = top + row_height * min(2, len(channels))
    one_s = min(plot_w / (t1 - t0), plot_w)
    end_x = left + plot_w
    parts.append(
        f'<g class="scale-bar"><line x1="{bar_x}" x2="{bar_x}" y1="{bar_bottom - row_height}" y2="{bar_bottom}" stroke="#1d2330" stroke-width="2"/>'
        f'<text x="{bar_x + 6}" y="{bar_bottom - row_height / 2 + 4:.1f}" font-size="11">{_fmt(lane_uv)} µV</text>'
        f'<line x1="{end_x - one_s:.1f}" x2="{end_x:.1f}" y1="{height - 8}" y2="{height - 8}" stroke="#1d2330" stroke-width="2"/>'
        f'<text x="{end_x - one_s - 6:.1f}" y="{height - 4}" text-anchor="end" font-size="11">1 s</text></g>'
    )
    parts.append("</svg>")
    return mark_safe("".join(parts))


def _diverging(t: float) -> str:
    """Blue (-1) through white (0) to red (+1)."""
    t = max(-1.0, min(1.0, t))
    if t < 0:
        r, g, b = 255 * (1 + t) + 33 * -t, 255 * (1 + t) + 102 * -t, 255 * (1 + t) + 172 * -t
    else:
        r, g, b = 255 * (1 - t) + 178 * t, 255 * (1 - t) + 24 * t, 255 * (1 - t) + 43 * t
    return f"rgb({int(r)},{int(g)},{int(b)})"


TOPO_LEVELS = 16
"""Colour steps of the topomap (and of its colour bar)."""


def topomap(topography: dict, *, size: int = 264, title: str = "") -> SafeString:
    """The interpolated scalp map of :func:`recordings.analysis.topography_at` (nose up, left
    ear left): its grid in :data:`TOPO_LEVELS` steps of a diverging scale symmetric about 0
    (blue negative, red positive), each channel a dot with its value on hover (and its name
    where there are at most 32), a colour bar with its µV scale, and ``title``."""
    points = topography.get("points") or []
    if not points:
        return line_chart([], [], empty="no channel with a known position")
    grid, centres = topography.get("grid"), topography.get("centres")
    limit = max((abs(p["uv"]) for p in points), default=0.0) or 1.0
    margin = 22
    radius = size / 2 - margin
    cx = cy = size / 2
    bar_w, bar_x = 12, size + 4
    width = size + 70
    height = size + 36
    parts = [
        f'<svg viewBox="0 0 {width} {height}" width="{width}" class="chart topomap" role="img" '
        f'data-limit-uv="{limit:.3f}" xmlns="http://www.w3.org/2000/svg">',
        f'<defs><clipPath id="topomap-head"><circle cx="{cx}" cy="{cy}" r="{radius:.1f}"/></clipPath></defs>',
    ]
    if grid is not None and centres is not None:
        n = len(centres)
        cell = 2 * radius / n
        parts.append('<g clip-path="url(#topomap-head)">')
        for i, row in enumerate(grid):
            j = 0
            while j < n:
                value = row[j]
                if value is None or (isinstance(value, float) and math.isnan(value)):
                    j += 1
                    continue
                level = _level(value, limit)
                k = j + 1
                while k < n and row[k] is not None and not _isnan(row[k]):
                    if _level(row[k], limit) != level:
                        break
                    k += 1
                x, y = cx - radius + j * cell, cy - radius + i * cell
                parts.append(
                    f'<rect x="{x:.1f}" y="{y:.1f}" width="{(k - j) * cell + 0.6:.1f}" height="{cell + 0.6:.1f}" fill="{_level_colour(level)}"/>'
                )
                j = k
        parts.append("</g>")
    parts.append(
        f'<circle cx="{cx}" cy="{cy}" r="{radius:.1f}" fill="none" stroke="#1d2330" stroke-width="1.5"/>'
        f'<path d="M {cx - 12:.1f} {cy - radius + 2:.1f} L {cx:.1f} {cy - radius - 14:.1f} L {cx + 12:.1f} {cy - radius + 2:.1f}" fill="none" stroke="#1d2330" stroke-width="1.5"/>'
        f'<path d="M {cx - radius:.1f} {cy - 16:.1f} q -10 16 0 32 M {cx + radius:.1f} {cy - 16:.1f} q 10 16 0 32" fill="none" stroke="#1d2330" stroke-width="1.5"/>'
    )
    named = len(points) <= 32
    for p in points:
        x, y = cx + p["x"] * radius, cy - p["y"] * radius
        parts.append(
            f'<circle cx="{x:.1f}" cy="{y:.1f}" r="2.5" fill="#1d2330" class="electrode" data-name="{escape(p["name"])}" data-uv="{p["uv"]:.3f}"><title>{escape(p["name"])}: {p["uv"]:+.2f} µV</title></circle>'
        )
        if named:
            parts.append(
                f'<text x="{x:.1f}" y="{y - 5:.1f}" text-anchor="middle" font-size="11" fill="#1d2330">{escape(p["name"])}</text>'
            )
    # Colour bar: the steps from -limit (bottom) to +limit (top), ticks at both ends and 0.
    top, bar_h = cy - radius, 2 * radius
    step_h = bar_h / TOPO_LEVELS
    for level in range(TOPO_LEVELS):
        y = top + bar_h - (level + 1) * step_h
        parts.append(
            f'<rect x="{bar_x}" y="{y:.1f}" width="{bar_w}" height="{step_h + 0.5:.1f}" fill="{_level_colour(level)}"/>'
        )
    parts.append(
        f'<rect x="{bar_x}" y="{top:.1f}" width="{bar_w}" height="{bar_h:.1f}" fill="none" stroke="#555"/>'
    )
    for value, y in ((limit, top), (0.0, top + bar_h / 2), (-limit, top + bar_h)):
        parts.append(
            f'<text x="{bar_x + bar_w + 4}" y="{y + 4:.1f}" font-size="11" class="colour-bar-tick">{value:+.2f}</text>'
        )
    parts.append(
        f'<text x="{bar_x + bar_w + 4}" y="{top - 10:.1f}" font-size="11">µV</text>'
        f'<text x="{width / 2:.0f}" y="{size + 24}" text-anchor="middle" font-size="12">{escape(title)}</text>'
        "</svg>"
    )
    return mark_safe("".join(parts))


def _isnan(value) -> bool:
    return isinstance(value, float) and math.isnan(value)


def _level(value: float, limit: float) -> int:
    """The colour step of ``value`` on a scale from ``-limit`` to ``+limit``."""
    t = (float(value) / limit + 1) / 2
    return max(0, min(TOPO_LEVELS - 1, int(t * TOPO_LEVELS)))


def _level_colour(level: int) -> str:
    return _diverging(((level + 0.5) / TOPO_LEVELS) * 2 - 1)
