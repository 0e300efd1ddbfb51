"""A decoder job's figures drawn from its stored result (the data come from
:func:`eeg.figures.decoder_figures`, computed when the job ran): the decoding dashboard and
the job's own page show the same charts.

Each chart is ``{"svg": ..., "width": px}``: the width is the chart's own, which a page keeps
as its smallest width (it scrolls within its box on a narrower screen), so no chart text is
drawn smaller than its 11 px.
"""

from __future__ import annotations

from core import svg
from eeg.labelling import pace_text

ROC_WIDTH, WAVE_WIDTH, CONFUSION_CELL = 400, 400, 72


def chart(drawing, width: int) -> dict:
    return {"svg": drawing, "width": width}


def _interval_text(auc: dict) -> str:
    if auc.get("mean") is None:
        return "—"
    if auc.get("low") is None:
        return f"{auc['mean']:.2f} (one value, no interval)"
    across = auc.get("across", "subjects")
    return (
        f"{auc['mean']:.2f} [{auc['low']:.2f}, {auc['high']:.2f}] "
        f"({auc['level']:.0%} interval across {auc['n']} {across})"
    )


def roc_chart(figure: dict) -> dict:
    roc = figure["roc"]
    fpr = roc["fpr"]
    series = [
        {
            "label": f"mean of {roc['n']} subject{'s' if roc['n'] != 1 else ''}",
            "y": roc["tpr"],
            "band": roc["tpr_sd"] if roc["n"] > 1 else None,
        },
        {"label": "chance (AUC 0.5)", "y": list(fpr), "colour": "#868e96"},
    ]
    drawing = svg.line_chart(
        fpr,
        series,
        x_label="false-positive rate (correct moves decoded as errors)",
        y_label="true-positive rate",
        width=ROC_WIDTH,
        height=380,
        y_range=(0.0, 1.0),
    )
    return chart(drawing, ROC_WIDTH)


def confusion_chart(figure: dict) -> dict:
    c = figure["confusion"]
    errors, correct = c["tp"] + c["fn"], c["tn"] + c["fp"]
    values = [
        [c["tp"] / errors if errors else None, c["fn"] / errors if errors else None],
        [c["fp"] / correct if correct else None, c["tn"] / correct if correct else None],
    ]
    drawing = svg.heatmap(
        ["error", "correct"],
        ["error", "correct"],
        values,
        low=0.0,
        high=1.0,
        cell=CONFUSION_CELL,
        row_title="oracle",
        column_title="decoded as",
        hover="oracle {row}, decoded {column}: share of the row",
    )
    return chart(drawing, 90 + 2 * CONFUSION_CELL + 10)


def waveform_chart(figure: dict) -> dict | None:
    wave = figure.get("waveform")
    if not wave:
        return None
    drawing = svg.line_chart(
        [t * 1000 for t in wave["times"]],
        [
            {
                "label": "error − correct",
                "y": wave["mean_uv"],
                "band": wave["band_uv"],
                "colour": svg.OUTCOME_COLOURS["difference"],
            }
        ],
        x_label="ms after the action",
        y_label="error − correct (µV)",
        zero_line=True,
        width=WAVE_WIDTH,
        height=300,
    )
    return chart(drawing, WAVE_WIDTH)


def decoder_charts(result: dict) -> list[dict]:
    """Per game (the result's ``figures``, absent in results from before they were stored):
    the ROC, confusion and waveform charts and the facts their captions state."""
    out = []
    for game, figure in (result.get("figures") or {}).items():
        c, wave = figure["confusion"], figure.get("waveform") or {}
        chance = figure["chance"]
        out.append(
            {
                "game": game,
                "roc": roc_chart(figure),
                "confusion": confusion_chart(figure),
                "waveform": waveform_chart(figure),
                "auc_text": _interval_text(figure["auc"]),
                "chance_text": "0.5"
                + (
                    f"; guessing stays below {chance['upper']:.2f} in {chance['level']:.0%} of "
                    "sessions of this size"
                    if chance.get("upper") is not None
                    else ""
                ),
                "confusion_counts": c,
                "threshold": c.get("threshold"),
                "wave_n": {
                    "subjects": wave.get("n_subjects"),
                    "error": wave.get("n_error"),
                    "correct": wave.get("n_correct"),
                    "channels": ", ".join(wave.get("channels", [])),
                    "band": wave.get("band"),
                },
                "pace_s": figure.get("pace_s"),
                "pace_text": pace_text(figure["pace_s"]) if figure.get("pace_s") else "",
                "subjects": figure.get("subjects", []),
            }
        )
    from games.sap import paper_order

    return sorted(out, key=lambda e: paper_order(e["game"]))
