"""Server-rendered SVG charts: no JavaScript library, no CDN, readable without a script.

Each function returns an SVG string (marked safe for templates) sized by its ``viewBox`` so it
scales with the page. Values are escaped; a ``<title>`` on each mark gives the exact number on
hover.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from html import escape

from django.utils.safestring import SafeString, mark_safe

PALETTE = ("#2f6fde", "#d9480f", "#2b8a3e", "#862e9c", "#c2255c", "#5c940d", "#1098ad", "#e67700")

OUTCOME_COLOURS = {
    "correct": "#2b8a3e",
    "error": "#d9480f",
    "commission": "#d9480f",
    "omission": "#6741d9",
    "unknown": "#868e96",
    "difference": "#1d2330",
}
"""One colour per outcome on every chart: correct green, commission (and errors in general)
red-orange, omission violet (told apart from commission at a glance), unknown grey."""


def _ticks(low: float, high: float, count: int = 5) -> list[float]:
    if not math.isfinite(low) or not math.isfinite(high) or high <= low:
        return [low]
    raw_step = (high - low) / count
    magnitude = 10 ** math.floor(math.log10(raw_step))
    step = min(
        (m * magnitude for m in (1, 2, 2.5, 5, 10) if m * magnitude >= raw_step), default=raw_step
    )
    start = math.ceil(low / step) * step
    ticks, value = [], start
    while value <= high + 1e-9 * step:
        ticks.append(round(value, 10))
        value += step
    return ticks


def _fmt(value: float) -> str:
    return f"{value:g}" if abs(value) >= 0.01 or value == 0 else f"{value:.2g}"


def line_chart(
    x: Sequence[float],
    series: Sequence[dict],
    *,
    x_label: str = "",
    y_label: str = "",
    width: int = 640,
    height: int = 300,
    y_range: tuple[float, float] | None = None,
    zero_line: bool = False,
    empty: str = "no data yet",
) -> SafeString:
    """Lines over a shared x axis, each with an optional shaded band.

    Parameters
    ----------
    x : sequence of float, shape (n,)
    series : sequence of dict
        ``{"label": str, "y": [n floats], "band": [n floats] (optional, ± half-width),
        "colour": str (optional)}``.
    y_range : (low, high) or None
        The valid range of y (a rate: (0, 1)): the axis, and bands clipped to it.
    empty : str
        What an empty chart says, between its labelled axes.
    """
    left, right, top, bottom = 56, 12, 12, 42
    plot_w, plot_h = width - left - right, height - top - bottom
    xs = [float(v) for v in x]
    if not xs or not any(s.get("y") for s in series):
        return mark_safe(
            f'<svg viewBox="0 0 {width} {height}" class="chart" role="img" xmlns="http://www.w3.org/2000/svg">'
            f'<rect x="{left}" y="{top}" width="{plot_w}" height="{plot_h}" fill="none" stroke="#ced4da"/>'
            f'<text x="{left + plot_w / 2:.0f}" y="{top + plot_h / 2:.0f}" text-anchor="middle" font-size="13" fill="#666">{escape(empty)}</text>'
            f'<text x="{left + plot_w / 2:.0f}" y="{height - 6}" text-anchor="middle" font-size="12">{escape(x_label)}</text>'
            f'<text x="14" y="{top + plot_h / 2:.0f}" text-anchor="middle" font-size="12" transform="rotate(-90 14 {top + plot_h / 2:.0f})">{escape(y_label)}</text>'
            "</svg>"
        )
    values = [
        v
        for s in series
        for i, y in enumerate(s["y"])
        for v in ((y,) if not s.get("band") else (y - s["band"][i], y + s["band"][i]))
        if y is not None and math.isfinite(y)
    ]
    y_low, y_high = y_range or (min(values, default=0.0), max(values, default=1.0))
    if y_high <= y_low:
        y_low, y_high = y_low - 1, y_high + 1
    x_low, x_high = min(xs), max(xs)
    x_span = (x_high - x_low) or 1.0

    def px(value: float) -> float:
        return left + (value - x_low) / x_span * plot_w

    def py(value: float) -> float:
        value = min(max(value, y_low), y_high)  # a band never leaves the valid range
        return top + (1 - (value - y_low) / (y_high - y_low)) * plot_h

    parts = [
        f'<svg viewBox="0 0 {width} {height}" class="chart" role="img" xmlns="http://www.w3.org/2000/svg">'
    ]
    for tick in _ticks(y_low, y_high):
        parts.append(
            f'<line x1="{left}" x2="{width - right}" y1="{py(tick):.1f}" y2="{py(tick):.1f}" stroke="#e3e6ee"/>'
        )
        parts.append(
            f'<text x="{left - 6}" y="{py(tick) + 4:.1f}" text-anchor="end" font-size="11">{_fmt(tick)}</text>'
        )
    for tick in _ticks(x_low, x_high, 6):
        parts.append(
            f'<text x="{px(tick):.1f}" y="{height - bottom + 16}" text-anchor="middle" font-size="11">{_fmt(tick)}</text>'
        )
    if zero_line and y_low < 0 < y_high:
        parts.append(
            f'<line x1="{left}" x2="{width - right}" y1="{py(0):.1f}" y2="{py(0):.1f}" stroke="#888"/>'
        )
    for index, s in enumerate(series):
        colour = s.get("colour") or PALETTE[index % len(PALETTE)]
        points = [
            (px(xv), py(yv))
            for xv, yv in zip(xs, s["y"], strict=False)
            if yv is not None and math.isfinite(yv)
        ]
        if s.get("band"):
            upper = [(px(xv), py(yv + b)) for xv, yv, b in zip(xs, s["y"], s["band"], strict=False)]
            lower = [(px(xv), py(yv - b)) for xv, yv, b in zip(xs, s["y"], s["band"], strict=False)]
            polygon = " ".join(f"{a:.1f},{b:.1f}" for a, b in upper + lower[::-1])
            parts.append(f'<polygon points="{polygon}" fill="{colour}" opacity="0.18"/>')
        path = " ".join(f"{a:.1f},{b:.1f}" for a, b in points)
        parts.append(
            f'<polyline points="{path}" fill="none" stroke="{colour}" stroke-width="2"><title>{escape(s["label"])}</title></polyline>'
        )
        parts.append(
            f'<text x="{left + 8 + 150 * (index % 4)}" y="{top + 14 + 14 * (index // 4)}" fill="{colour}" font-size="12">■ {escape(s["label"])}</text>'
        )
    parts.append(
        f'<text x="{left + plot_w / 2:.0f}" y="{height - 6}" text-anchor="middle" font-size="12">{escape(x_label)}</text>'
    )
    parts.append(
        f'<text x="14" y="{top + plot_h / 2:.0f}" text-anchor="middle" font-size="12" transform="rotate(-90 14 {top + plot_h / 2:.0f})">{escape(y_label)}</text>'
    )
    parts.append("</svg>")
    return mark_safe("".join(parts))


def heatmap(
    rows: Sequence[str],
    columns: Sequence[str],
    values: Sequence[Sequence[float | None]],
    *,
    low: float = 0.5,
    high: float = 1.0,
    cell: int = 64,
    row_title: str = "",
    column_title: str = "",
    hover: str = "{row} → {column}",
    show_values: bool = True,
) -> SafeString:
    """A labelled matrix (e.g. zero-shot AUC, train game x test game), colour from low to high.

    ``hover`` formats each cell's tooltip title (``{row}``, ``{column}``; the value follows);
    ``show_values`` prints the value in the cell (off for small cells). Missing values (None,
    NaN) are drawn grey.
    """
    left, top = 90, 40
    width, height = left + cell * len(columns) + 10, top + cell * len(rows) + 10
    parts = [
        f'<svg viewBox="0 0 {width} {height}" class="chart heatmap" role="img" xmlns="http://www.w3.org/2000/svg">'
    ]
    parts.append(
        f'<text x="{left + cell * len(columns) / 2:.0f}" y="12" text-anchor="middle" font-size="12">{escape(column_title)}</text>'
    )
    for j, name in enumerate(columns):
        parts.append(
            f'<text x="{left + cell * j + cell / 2:.0f}" y="{top - 8}" text-anchor="middle" font-size="12">{escape(name)}</text>'
        )
    for i, name in enumerate(rows):
        parts.append(
            f'<text x="{left - 8}" y="{top + cell * i + cell / 2 + 4:.0f}" text-anchor="end" font-size="12">{escape(name)}</text>'
        )
        for j, value in enumerate(values[i]):
            x, y = left + cell * j, top + cell * i
            if value is None or not math.isfinite(value):
                parts.append(
                    f'<rect x="{x}" y="{y}" width="{cell}" height="{cell}" fill="#f1f3f5" stroke="#fff"/>'
                )
                continue
            t = min(max((value - low) / ((high - low) or 1), 0.0), 1.0)
            colour = f"rgb({int(255 - 208 * t)},{int(255 - 144 * t)},{int(255 - 33 * t)})"
            ink = "#fff" if t > 0.6 else "#1d2330"
            parts.append(
                f'<rect x="{x}" y="{y}" width="{cell}" height="{cell}" fill="{colour}" stroke="#fff"><title>{escape(hover.format(row=rows[i], column=columns[j]))}: {value:.3f}</title></rect>'
            )
            if show_values:
                parts.append(
                    f'<text x="{x + cell / 2:.0f}" y="{y + cell / 2 + 4:.0f}" text-anchor="middle" font-size="{13 if cell >= 48 else 10}" fill="{ink}">{value:.2f}</text>'
                )
    if row_title:
        parts.append(
            f'<text x="12" y="{top + cell * len(rows) / 2:.0f}" font-size="12" transform="rotate(-90 12 {top + cell * len(rows) / 2:.0f})" text-anchor="middle">{escape(row_title)}</text>'
        )
    parts.append("</svg>")
    return mark_safe("".join(parts))


def timeline(
    events: Sequence[dict], *, duration: float, width: int = 640, height: int = 46
) -> SafeString:
    """Marker ticks over a session: ``events`` are ``{"t": seconds, "outcome": str}``."""
    colours = OUTCOME_COLOURS
    span = duration or 1.0
    parts = [
        f'<svg viewBox="0 0 {width} {height}" class="chart timeline" role="img" xmlns="http://www.w3.org/2000/svg">'
    ]
    parts.append(f'<line x1="0" x2="{width}" y1="24" y2="24" stroke="#ced4da"/>')
    for event in events:
        x = event["t"] / span * (width - 2) + 1
        colour = colours.get(event["outcome"], "#868e96")
        tall = 16 if event["outcome"] != "correct" else 8
        parts.append(
            f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{24 - tall}" y2="{24 + tall}" stroke="{colour}" stroke-width="1.5"><title>{event["t"]:.2f} s {escape(event["outcome"])}</title></line>'
        )
    parts.append(
        f'<text x="0" y="{height - 2}" font-size="10">0 s</text><text x="{width}" y="{height - 2}" font-size="10" text-anchor="end">{span:.0f} s</text>'
    )
    parts.append("</svg>")
    return mark_safe("".join(parts))


# --- the study staff pages' charts (radar of survey scales, bars of latencies) ---------------


def _fmt_unit(value: float | None, unit: str = "") -> str:
    """A measured value with its unit, or n/a."""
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
            f'<text x="{left - 6}" y="{y + 4:.1f}" font-size="11" text-anchor="end">'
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
                f"{_fmt_unit(value, unit)}</title></rect>"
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


# --- the session page: raw traces and the scalp map ---------------------------------------


def scalp_map(points: Sequence[dict], *, size: int = 360, title: str = "") -> SafeString:
    """Channel values on a head seen from above (nose up): ``points`` are ``{"name", "x",
    "y", "uv"}`` with x, y in the unit circle; a diverging scale symmetric about 0 (blue
    negative, red positive), the value on hover."""
    if not points:
        return line_chart([], [], empty="no channel with a known position")
    half = size / 2
    radius = half * 0.8
    top_value = max(abs(p["uv"]) for p in points) or 1.0

    def colour(value: float) -> str:
        t = max(-1.0, min(1.0, value / top_value))
        if t < 0:  # white -> blue
            r, g, b = int(255 * (1 + t)), int(255 * (1 + t * 0.55)), 255
        else:  # white -> red
            r, g, b = 255, int(255 * (1 - t * 0.75)), int(255 * (1 - t))
        return f"rgb({r},{g},{b})"

    parts = [
        f'<svg viewBox="0 0 {size} {size + 30}" class="chart scalp" role="img" xmlns="http://www.w3.org/2000/svg">',
        f'<circle cx="{half}" cy="{half}" r="{radius:.1f}" fill="none" stroke="#1d2330" stroke-width="1.5"/>',
        f'<path d="M {half - 14} {half - radius + 3:.1f} L {half} {half - radius - 14:.1f} L {half + 14} {half - radius + 3:.1f}" fill="none" stroke="#1d2330" stroke-width="1.5"/>',
    ]
    for p in points:
        cx, cy = half + p["x"] * radius, half - p["y"] * radius  # x to the right, y to the nose
        parts.append(
            f'<circle cx="{cx:.1f}" cy="{cy:.1f}" r="13" fill="{colour(p["uv"])}" stroke="#555"><title>{escape(p["name"])}: {p["uv"]:+.2f} µV</title></circle>'
            f'<text x="{cx:.1f}" y="{cy + 3:.1f}" text-anchor="middle" font-size="8">{escape(p["name"])}</text>'
        )
    parts.append(
        f'<text x="{half}" y="{size + 20}" text-anchor="middle" font-size="11">{escape(title)} (blue − / red +, ±{_fmt(top_value)} µV)</text>'
    )
    parts.append("</svg>")
    return mark_safe("".join(parts))
