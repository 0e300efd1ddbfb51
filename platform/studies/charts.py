"""Server-rendered SVG charts for the staff pages (no JavaScript library, no CDN).

Each mark carries a ``<title>``, so hovering shows its exact value in any browser.
"""

from __future__ import annotations

import math

from django.utils.html import escape
from django.utils.safestring import SafeString, mark_safe

PALETTE = ["#2f6fde", "#e07b00", "#1c8a4a", "#b03aa8", "#c0392b", "#5b6475"]


def _fmt(value: float | None, unit: str = "") -> str:
    return "n/a" if value is None else f"{value:.1f}{unit}"


def _nice_top(value: float) -> float:
    """A round axis top just above ``value`` (four ticks of a round step: 500, 600, 100 ...)."""
    if value <= 0:
        return 1.0
    magnitude = 10 ** math.floor(math.log10(value / 4))
    for step in (1, 1.25, 1.5, 2, 2.5, 3, 4, 5, 7.5, 10):
        if 4 * step * magnitude >= value * 1.05:
            return 4 * step * magnitude
    return 40 * magnitude


def radar_svg(axes: list[str], series: list[dict], *, size: int = 360) -> SafeString:
    """A radar chart: one polygon per series, values in [0, 1] on each axis."""
    if not axes or not series:
        return mark_safe("")
    cx = cy = size / 2
    radius = size / 2 - 40
    n = len(axes)

    def point(index: int, value: float) -> tuple[float, float]:
        angle = -math.pi / 2 + 2 * math.pi * index / n
        return cx + radius * value * math.cos(angle), cy + radius * value * math.sin(angle)

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" class="chart radar" width="{size + 160}" '
        f'height="{size + 30}" viewBox="-80 0 {size + 160} {size + 30}" '
        f'role="img" aria-label="Radar chart comparing the instances">'
    ]
    for ring in (0.25, 0.5, 0.75, 1.0):
        points = " ".join(f"{x:.1f},{y:.1f}" for x, y in (point(i, ring) for i in range(n)))
        parts.append(f'<polygon points="{points}" fill="none" stroke="#d6d9e2"/>')
    for index, label in enumerate(axes):
        x, y = point(index, 1.0)
        lx, ly = point(index, 1.18)
        anchor = "middle" if abs(lx - cx) < 5 else ("start" if lx > cx else "end")
        parts.append(f'<line x1="{cx}" y1="{cy}" x2="{x:.1f}" y2="{y:.1f}" stroke="#d6d9e2"/>')
        parts.append(
            f'<text x="{lx:.1f}" y="{ly:.1f}" font-size="11" text-anchor="{anchor}">'
            f"{escape(label)}</text>"
        )
    for s_index, item in enumerate(series):
        colour = PALETTE[s_index % len(PALETTE)]
        values = [0.0 if v is None else max(0.0, min(1.0, v)) for v in item["values"]]
        points = " ".join(
            f"{x:.1f},{y:.1f}" for x, y in (point(i, v) for i, v in enumerate(values))
        )
        parts.append(
            f'<polygon points="{points}" fill="{colour}" fill-opacity="0.12" stroke="{colour}" '
            f'stroke-width="2"><title>{escape(item["label"])}</title></polygon>'
        )
        for index, value in enumerate(item["values"]):
            x, y = point(index, 0.0 if value is None else max(0.0, min(1.0, value)))
            shown = "n/a" if value is None else f"{100 * value:.0f} %"
            parts.append(
                f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3.5" fill="{colour}"><title>'
                f"{escape(item['label'])} - {escape(axes[index])}: {shown}</title></circle>"
            )
        parts.append(
            f'<rect x="{10 + 90 * s_index}" y="{size + 8}" width="12" height="12" fill="{colour}"/>'
            f'<text x="{26 + 90 * s_index}" y="{size + 19}" font-size="12">'
            f"{escape(item['label'])}</text>"
        )
    parts.append("</svg>")
    return mark_safe("".join(parts))


def bars_svg(
    groups: list[str],
    series: list[dict],
    *,
    unit: str = "",
    maximum: float | None = None,
    width: int = 560,
    height: int = 240,
    title: str = "",
) -> SafeString:
    """Grouped vertical bars: ``series`` = ``[{"label", "values": [per group]}]``."""
    if not groups or not series:
        return mark_safe("")
    values = [v for s in series for v in s["values"] if v is not None]
    top = maximum if maximum is not None else _nice_top(max(values) if values else 1.0)
    left, bottom, plot_h = 48, 40, height - 70
    plot_w = width - left - 10
    group_w = plot_w / len(groups)
    bar_w = group_w * 0.8 / len(series)
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" class="chart bars" width="{width}" '
        f'height="{height}" viewBox="0 0 {width} {height}" role="img" '
        f'aria-label="{escape(title)}">'
    ]
    for tick in range(5):
        value = top * tick / 4
        y = height - bottom - plot_h * tick / 4
        parts.append(
            f'<line x1="{left}" y1="{y:.1f}" x2="{width - 10}" y2="{y:.1f}" stroke="#e3e6ee"/>'
            f'<text x="{left - 6}" y="{y + 4:.1f}" font-size="10" text-anchor="end">'
            f"{value:.0f}{escape(unit)}</text>"
        )
    for g_index, group in enumerate(groups):
        gx = left + g_index * group_w + group_w * 0.1
        parts.append(
            f'<text x="{gx + group_w * 0.4:.1f}" y="{height - bottom + 16}" font-size="11" '
            f'text-anchor="middle">{escape(group)}</text>'
        )
        for s_index, item in enumerate(series):
            value = item["values"][g_index]
            if value is None:
                continue
            h = plot_h * min(value, top) / top
            x = gx + s_index * bar_w
            y = height - bottom - h
            colour = PALETTE[s_index % len(PALETTE)]
            parts.append(
                f'<rect x="{x:.1f}" y="{y:.1f}" width="{bar_w * 0.92:.1f}" height="{h:.1f}" '
                f'fill="{colour}"><title>{escape(item["label"])}, {escape(group)}: '
                f"{_fmt(value, unit)}</title></rect>"
            )
    x = left
    for s_index, item in enumerate(series):
        colour = PALETTE[s_index % len(PALETTE)]
        if s_index:
            x += 30 + 6.5 * len(series[s_index - 1]["label"])
        parts.append(
            f'<rect x="{x}" y="{height - 16}" width="12" height="12" fill="{colour}"/>'
            f'<text x="{x + 16}" y="{height - 6}" font-size="12">{escape(item["label"])}</text>'
        )
    parts.append("</svg>")
    return mark_safe("".join(parts))
