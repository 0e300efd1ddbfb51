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
) -> SafeString:
    """Lines over a shared x axis, each with an optional shaded band.

    Parameters
    ----------
    x : sequence of float, shape (n,)
    series : sequence of dict
        ``{"label": str, "y": [n floats], "band": [n floats] (optional, ± half-width)}``.
    """
    left, right, top, bottom = 56, 12, 12, 42
    plot_w, plot_h = width - left - right, height - top - bottom
    xs = [float(v) for v in x]
    if not xs:
        return mark_safe(
            f'<svg viewBox="0 0 {width} {height}" class="chart"><text x="20" y="30">no data</text></svg>'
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
    colours = {
        "correct": "#2b8a3e",
        "commission": "#d9480f",
        "omission": "#e67700",
        "unknown": "#868e96",
    }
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
