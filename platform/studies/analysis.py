"""Analysis of a manual-labelling study, as in the paper's table and survey summary.

Per interval (one instance each): the true-positive rate for correct moves (labelled
"correct") and for incorrect moves (labelled "wrong"), the latency of the responses to each
(mean and median), and the feedback rate (moves with any response). The paper then removed
"the trials for the users which had less than 50 % feedback rate" per instance, giving the
second table; both are computed here (:func:`interval_table` with ``min_feedback_rate``).

Definitions (so a reader can check them against the export):

- a move without a response counts as not detected, so TPR = hits / all moves of that kind;
- latency = keydown ``event.timeStamp`` minus the move's first-frame ``requestAnimationFrame``
  timestamp, over every response to moves of that kind (a wrong label included);
- a participant's feedback rate in an instance = moves with a response / moves shown.
"""

from __future__ import annotations

import statistics
from collections import defaultdict
from dataclasses import asdict, dataclass

from eeg.stats import mean_of
from studies.models import MoveEvent, Study, StudySession, SurveyResponse
from studies.numbers import seconds_text

PAPER_TABLE = [
    # Interval (s), subjects, TPR correct %, TPR incorrect %, latency correct ms, incorrect ms
    {"interval_s": 1.5, "subjects": 87, "tpr_correct": 74.1, "tpr_incorrect": 53.4,
     "latency_correct": 364, "latency_incorrect": 539},
    {"interval_s": 1.0, "subjects": 91, "tpr_correct": 69.8, "tpr_incorrect": 52.6,
     "latency_correct": 290, "latency_incorrect": 451},
    {"interval_s": 0.5, "subjects": 103, "tpr_correct": 56.4, "tpr_incorrect": 21.6,
     "latency_correct": 177, "latency_incorrect": 203},
]  # fmt: skip
"""The paper's Table (after removing participants under 50 % feedback), for reference."""

TEXT_ANSWERS_SHOWN = 200
"""Free-text answers the dashboard lists per item and interval (the export holds all)."""


@dataclass
class Move:
    session: int
    instance: int
    interval_s: float
    correct: bool
    response: str | None
    latency_ms: float | None


@dataclass
class IntervalRow:
    interval_s: float
    subjects: int
    removed: int
    moves: int
    correct_moves: int
    incorrect_moves: int
    tpr_correct: float | None
    tpr_incorrect: float | None
    latency_correct_mean: float | None
    latency_correct_median: float | None
    latency_incorrect_mean: float | None
    latency_incorrect_median: float | None
    feedback_rate: float | None

    @property
    def removed_pct(self) -> float | None:
        total = self.subjects + self.removed
        return 100.0 * self.removed / total if total else None

    def as_dict(self) -> dict:
        return {**asdict(self), "removed_pct": self.removed_pct}


def _sessions(
    study: Study, *, completed_only: bool, exclude_poor_timing: bool, include_pilot: bool = False
):
    sessions = StudySession.objects.filter(study=study).data(include_pilot=include_pilot)
    if completed_only:
        sessions = sessions.filter(status=StudySession.Status.COMPLETED)
    if exclude_poor_timing:
        sessions = sessions.filter(poor_timing=False)
    return sessions


def load_moves(
    study: Study,
    *,
    completed_only: bool = False,
    exclude_poor_timing: bool = False,
    include_pilot: bool = False,
) -> list[Move]:
    """The main-phase moves of a study, as plain records (pilot sessions only with
    ``include_pilot``)."""
    sessions = _sessions(
        study,
        completed_only=completed_only,
        exclude_poor_timing=exclude_poor_timing,
        include_pilot=include_pilot,
    )
    rows = MoveEvent.objects.filter(session__in=sessions, phase=MoveEvent.Phase.MAIN).values_list(
        "session_id", "instance", "interval_s", "correct", "response", "latency_ms"
    )
    return [
        Move(s, i, float(iv), bool(c), r, None if lat is None else float(lat))
        for s, i, iv, c, r, lat in rows.iterator(chunk_size=5000)
    ]


def feedback_rates(moves: list[Move]) -> dict[tuple[int, int], float]:
    """Feedback rate of each (session, instance)."""
    shown: dict[tuple[int, int], int] = defaultdict(int)
    answered: dict[tuple[int, int], int] = defaultdict(int)
    for move in moves:
        unit = (move.session, move.instance)
        shown[unit] += 1
        answered[unit] += move.response is not None
    return {unit: answered[unit] / shown[unit] for unit in shown}


def _pct(numerator: int, denominator: int) -> float | None:
    return 100.0 * numerator / denominator if denominator else None


def _median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def interval_table(
    moves: list[Move], intervals: list[float], *, min_feedback_rate: float | None = None
) -> list[IntervalRow]:
    """The paper's accuracy/latency table, one row per interval.

    Parameters
    ----------
    moves : list of Move
    intervals : list of float
        Row order (the study's intervals).
    min_feedback_rate : float or None
        Leave out each participant's instance whose feedback rate is below this (0.5 in the
        paper); ``removed`` counts them.
    """
    rates = feedback_rates(moves)
    kept_units = {
        unit
        for unit, rate in rates.items()
        if min_feedback_rate is None or rate >= min_feedback_rate
    }
    by_interval: dict[float, list[Move]] = defaultdict(list)
    units_by_interval: dict[float, set] = defaultdict(set)
    for move in moves:
        units_by_interval[move.interval_s].add((move.session, move.instance))
        if (move.session, move.instance) in kept_units:
            by_interval[move.interval_s].append(move)
    rows = []
    for interval in intervals:
        interval = float(interval)
        kept = by_interval.get(interval, [])
        all_units = units_by_interval.get(interval, set())
        subjects = len({(m.session, m.instance) for m in kept})
        correct = [m for m in kept if m.correct]
        incorrect = [m for m in kept if not m.correct]
        lat_c = [m.latency_ms for m in correct if m.latency_ms is not None]
        lat_i = [m.latency_ms for m in incorrect if m.latency_ms is not None]
        rows.append(
            IntervalRow(
                interval_s=interval,
                subjects=subjects,
                removed=len(all_units) - subjects,
                moves=len(kept),
                correct_moves=len(correct),
                incorrect_moves=len(incorrect),
                tpr_correct=_pct(sum(m.response == "correct" for m in correct), len(correct)),
                tpr_incorrect=_pct(sum(m.response == "wrong" for m in incorrect), len(incorrect)),
                latency_correct_mean=mean_of(lat_c),
                latency_correct_median=_median(lat_c),
                latency_incorrect_mean=mean_of(lat_i),
                latency_incorrect_median=_median(lat_i),
                feedback_rate=_pct(sum(m.response is not None for m in kept), len(kept)),
            )
        )
    return rows


def survey_summary(
    study: Study,
    intervals: list[float],
    *,
    completed_only: bool = False,
    exclude_poor_timing: bool = False,
    include_pilot: bool = False,
) -> list[dict]:
    """Per interval, per survey item: mean/SD and distribution (Likert), % yes, % per option,
    and the answers themselves for free-text items (``answers``, the first
    :data:`TEXT_ANSWERS_SHOWN`, blank ones left out; the export has all).

    Likert items also get the paper's three-way split: below the midpoint ("decrease"), at it
    ("no change") and above it ("increase"), in percent.
    """
    sessions = _sessions(
        study,
        completed_only=completed_only,
        exclude_poor_timing=exclude_poor_timing,
        include_pilot=include_pilot,
    )
    answers: dict[float, list[dict]] = defaultdict(list)
    for interval, data in SurveyResponse.objects.filter(session__in=sessions).values_list(
        "interval_s", "answers"
    ):
        answers[float(interval)].append(data)
    summary = []
    for interval in intervals:
        interval = float(interval)
        responses = answers.get(interval, [])
        items = []
        for item in study.survey_items:
            values = [r[item["key"]] for r in responses if item["key"] in r]
            entry = {
                "key": item["key"],
                "text": item["text"],
                "type": item["type"],
                "n": len(values),
            }
            if item["type"] == "likert" and values:
                lo, hi = item["min"], item["max"]
                mid = (lo + hi) / 2
                entry.update(
                    mean=statistics.fmean(values),
                    sd=statistics.stdev(values) if len(values) > 1 else 0.0,
                    distribution={v: _pct(values.count(v), len(values)) for v in range(lo, hi + 1)},
                    below=_pct(sum(v < mid for v in values), len(values)),
                    middle=_pct(sum(v == mid for v in values), len(values)),
                    above=_pct(sum(v > mid for v in values), len(values)),
                    min=lo,
                    max=hi,
                )
            elif item["type"] == "yesno" and values:
                entry.update(yes=_pct(sum(bool(v) for v in values), len(values)))
            elif item["type"] == "choice" and values:
                entry.update(
                    distribution={o: _pct(values.count(o), len(values)) for o in item["options"]}
                )
            elif item["type"] == "text":
                texts = [str(v).strip() for v in values if str(v or "").strip()]
                entry.update(answers=texts[:TEXT_ANSWERS_SHOWN], answered=len(texts))
            items.append(entry)
        summary.append({"interval_s": interval, "n": len(responses), "items": items})
    return summary


def radar_axes(rows: list[IntervalRow], surveys: list[dict]) -> tuple[list[str], list[dict]]:
    """Axes (0-1) of the radar chart comparing the instances, like the paper's figure.

    Returns
    -------
    axes : list of str
    series : list of dict
        ``{"label": "1.5 s", "values": [...]}`` per interval, each value in [0, 1] or None.
    """
    axes = ["TPR correct", "TPR incorrect", "Feedback rate", "Time left after response"]
    survey_by_interval = {s["interval_s"]: {i["key"]: i for i in s["items"]} for s in surveys}
    has_comfort = any("comfort" in items for items in survey_by_interval.values())
    has_able = any("able_all" in items for items in survey_by_interval.values())
    if has_comfort:
        axes.append("Comfort")
    if has_able:
        axes.append("Able to mark all")
    series = []
    for row in rows:
        latencies = [
            v for v in (row.latency_correct_mean, row.latency_incorrect_mean) if v is not None
        ]
        speed = None
        if latencies:
            speed = max(0.0, 1.0 - statistics.fmean(latencies) / (row.interval_s * 1000.0))
        values = [
            None if row.tpr_correct is None else row.tpr_correct / 100,
            None if row.tpr_incorrect is None else row.tpr_incorrect / 100,
            None if row.feedback_rate is None else row.feedback_rate / 100,
            speed,
        ]
        items = survey_by_interval.get(row.interval_s, {})
        if has_comfort:
            comfort = items.get("comfort", {})
            values.append(
                (comfort["mean"] - comfort["min"]) / (comfort["max"] - comfort["min"])
                if "mean" in comfort
                else None
            )
        if has_able:
            able = items.get("able_all", {})
            values.append(able["yes"] / 100 if "yes" in able else None)
        series.append({"label": f"{seconds_text(row.interval_s)} s", "values": values})
    return axes, series


def study_analysis(
    study: Study,
    *,
    completed_only: bool = False,
    exclude_poor_timing: bool = False,
    include_pilot: bool = False,
) -> dict:
    """Everything the dashboard shows: both tables, the survey summary and the radar data
    (pilot sessions only with ``include_pilot``)."""
    intervals = [float(v) for v in study.intervals_s]
    moves = load_moves(
        study,
        completed_only=completed_only,
        exclude_poor_timing=exclude_poor_timing,
        include_pilot=include_pilot,
    )
    all_rows = interval_table(moves, intervals)
    active_rows = interval_table(moves, intervals, min_feedback_rate=0.5)
    surveys = survey_summary(
        study,
        intervals,
        completed_only=completed_only,
        exclude_poor_timing=exclude_poor_timing,
        include_pilot=include_pilot,
    )
    axes, series = radar_axes(active_rows, surveys)
    return {
        "intervals": intervals,
        "all": all_rows,
        "active": active_rows,
        "surveys": surveys,
        "radar": {"axes": axes, "series": series},
        "n_moves": len(moves),
    }


def manual_vs_errp(study: Study, *, include_pilot: bool = False) -> dict:
    """Manual labelling (this study) beside ErrP decoding (stored decoder evaluations).

    The manual side is the table after removing participants under 50 % feedback (as the
    paper contrasts it); ErrP rows come only from
    :func:`studies.selectors.errp_decoding_figures`, each labelled with its source.
    """
    from studies.selectors import errp_decoding_figures

    intervals = [float(v) for v in study.intervals_s]
    rows = interval_table(
        load_moves(study, include_pilot=include_pilot), intervals, min_feedback_rate=0.5
    )
    manual = [
        {
            "label": f"manual, {seconds_text(row.interval_s)} s interval",
            "source": f"this study ({row.subjects} participant-instances)",
            "tpr_correct": row.tpr_correct,
            "tpr_incorrect": row.tpr_incorrect,
            "latency_ms": mean_of(
                [v for v in (row.latency_correct_mean, row.latency_incorrect_mean) if v is not None]
            ),
        }
        for row in rows
    ]
    errp = [
        {
            **figure,
            "tpr_correct": None
            if figure.get("tpr_correct") is None
            else 100 * figure["tpr_correct"],
            "tpr_incorrect": (
                None if figure.get("tpr_incorrect") is None else 100 * figure["tpr_incorrect"]
            ),
        }
        for figure in errp_decoding_figures(game="maze")
    ]
    return {"manual": manual, "errp": errp}
