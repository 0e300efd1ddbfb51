"""A finished job's result, shaped for its page: tables, curves and files, not a JSON dump.

:func:`result_blocks` turns any kind's ``Job.result`` (JSON) into display blocks, by the
shape of each value rather than by kind, so a new kind's result shows without a template:

- the top level's plain values -> one "summary" table of name / value;
- an object whose values are objects of plain values (per subject, per game, per method)
  -> one table, a row per key, a column per inner name;
- a list of objects (rows) -> a table;
- a list of numbers longer than a few (a learning curve) -> a line chart;
- anything deeper -> the same rules one level down, titled by its path.

The raw JSON stays on the page, folded, for whoever wants it.
"""

from __future__ import annotations

from typing import Any

MAX_DEPTH = 4
MAX_ROWS = 200
"""Rows shown per table (the rest is in the raw JSON and the job's files)."""
CHART_MIN_POINTS = 8


def _plain(value: Any) -> bool:
    return value is None or isinstance(value, (str, int, float, bool))


def _numbers(value: Any) -> bool:
    return (
        isinstance(value, list)
        and len(value) >= CHART_MIN_POINTS
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    )


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, dict)):
        text = repr(value) if len(repr(value)) <= 80 else f"{type(value).__name__} of {len(value)}"
        return text
    return "—" if value is None else str(value)


def _table(title: str, columns: list[str], rows: list[list[Any]], total: int) -> dict:
    return {
        "type": "table",
        "title": title,
        "columns": columns,
        "rows": [[_cell(v) for v in row] for row in rows[:MAX_ROWS]],
        "more": max(0, total - MAX_ROWS),
    }


def _object_table(title: str, mapping: dict) -> dict | None:
    """``{key: {name: plain}}`` as one table; None when the values are not such objects."""
    if not mapping or not all(isinstance(v, dict) and v for v in mapping.values()):
        return None
    if not all(_plain(x) for v in mapping.values() for x in v.values()):
        return None
    columns: list[str] = []
    for inner in mapping.values():
        columns.extend(k for k in inner if k not in columns)
    rows = [[key] + [inner.get(c) for c in columns] for key, inner in mapping.items()]
    return _table(title, [""] + columns, rows, len(rows))


def _rows_table(title: str, rows: list) -> dict | None:
    if not rows or not all(isinstance(r, dict) for r in rows):
        return None
    if not all(_plain(v) or isinstance(v, list) for r in rows for v in r.values()):
        return None
    columns: list[str] = []
    for row in rows[:MAX_ROWS]:
        columns.extend(k for k in row if k not in columns)
    return _table(title, columns, [[r.get(c) for c in columns] for r in rows], len(rows))


def _chart(title: str, series: dict[str, list]) -> dict:
    from core import svg

    length = max(len(y) for y in series.values())
    return {
        "type": "chart",
        "title": title,
        "svg": svg.line_chart(
            list(range(1, length + 1)),
            [{"label": name, "y": [float(v) for v in y]} for name, y in series.items()],
            x_label="index",
            height=220,
        ),
    }


def _blocks(title: str, value: Any, depth: int, out: list[dict]) -> None:
    if isinstance(value, dict):
        table = _object_table(title, value)
        if table is not None:
            out.append(table)
            return
        plain = {k: v for k, v in value.items() if _plain(v)}
        if plain:
            out.append(
                _table(title or "summary", ["name", "value"], list(plain.items()), len(plain))
            )
        curves = {k: v for k, v in value.items() if _numbers(v)}
        if curves:
            out.append(_chart(title or "series", curves))
        if depth >= MAX_DEPTH:
            return
        for key, inner in value.items():
            if key in plain or key in curves:
                continue
            _blocks(f"{title}.{key}" if title else str(key), inner, depth + 1, out)
    elif isinstance(value, list):
        if _numbers(value):
            out.append(_chart(title, {title: value}))
            return
        table = _rows_table(title, value)
        if table is not None:
            out.append(table)
        elif value and all(_plain(v) for v in value):
            out.append(_table(title, ["value"], [[v] for v in value], len(value)))
        elif depth < MAX_DEPTH:
            for i, inner in enumerate(value[:20]):
                _blocks(f"{title}[{i}]", inner, depth + 1, out)


def decoder_block(result: Any) -> dict | None:
    """A decoding result's settings and figures (ROC, confusion, waveform per game), drawn as
    the decoding dashboard draws them; None for other results and for decoder results from
    before they stored their figures' data."""
    if not isinstance(result, dict) or not result.get("figures") or "within_game" not in result:
        return None
    from dashboards.charts import decoder_charts
    from dashboards.labels import settings_rows

    return {
        "type": "decoder",
        "title": "figures",
        "settings": settings_rows(result.get("settings") or {}),
        "charts": decoder_charts(result),
    }


def result_blocks(result: Any) -> list[dict]:
    """Display blocks of a job's result (see the module docstring).

    Returns a list of ``{"type": "table", "title", "columns", "rows", "more"}`` (cells are
    display strings) and ``{"type": "chart", "title", "svg"}``; a decoding result's figures
    come first as one ``{"type": "decoder", "settings", "charts"}`` block
    (:func:`decoder_block`), and its figures' data are not shown again as tables.
    """
    out: list[dict] = []
    decoder = decoder_block(result)
    if decoder is not None:
        out.append(decoder)
        result = {k: v for k, v in result.items() if k not in ("figures", "settings")}
    if result is not None:
        _blocks("", result, 0, out)
    return out


IMAGE_SUFFIXES = (".svg", ".png", ".jpg", ".jpeg")


def file_rows(artifacts) -> list[dict]:
    """A job's files: name, size, whether the page shows it as a figure."""
    rows = []
    for artifact in artifacts:
        try:
            size = artifact.file.size
        except (OSError, ValueError):  # a file gone from storage: still listed
            size = None
        rows.append(
            {
                "name": artifact.name,
                "size": size,
                "figure": artifact.name.lower().endswith(IMAGE_SUFFIXES),
            }
        )
    return rows
