"""The paper's analysis: TPR per move kind, latency, feedback rate, the < 50 % filter, surveys."""

from __future__ import annotations

import pytest

from studies import analysis
from studies.analysis import Move, interval_table
from studies.validation import parse_batch


def unit(session, instance, interval, pattern):
    """Moves from a pattern of (correct?, response, latency)."""
    return [Move(session, instance, interval, c, r, lat) for c, r, lat in pattern]


def test_tpr_latency_and_feedback_rate_per_interval():
    moves = unit(
        1,
        0,
        1.5,
        [
            (True, "correct", 300.0),
            (True, "correct", 400.0),
            (True, "wrong", 500.0),
            (True, None, None),
            (False, "wrong", 600.0),
            (False, "correct", 700.0),
        ],
    ) + unit(2, 1, 0.5, [(True, "correct", 200.0), (False, None, None)])
    rows = interval_table(moves, [1.5, 0.5])
    slow, fast = rows
    assert slow.subjects == 1 and slow.moves == 6
    assert slow.tpr_correct == pytest.approx(50.0)  # 2 of 4 correct moves marked correct
    assert slow.tpr_incorrect == pytest.approx(50.0)  # 1 of 2 wrong moves marked wrong
    assert slow.latency_correct_mean == pytest.approx(400.0)  # every response to correct moves
    assert slow.latency_correct_median == pytest.approx(400.0)
    assert slow.latency_incorrect_mean == pytest.approx(650.0)
    assert slow.feedback_rate == pytest.approx(100 * 5 / 6)
    assert fast.tpr_correct == 100.0 and fast.tpr_incorrect == 0.0
    assert fast.latency_incorrect_mean is None and fast.feedback_rate == 50.0


def test_participants_under_half_feedback_are_removed_per_instance():
    active = unit(1, 0, 1.0, [(True, "correct", 300.0)] * 3 + [(False, None, None)])
    inert = unit(2, 0, 1.0, [(True, "correct", 900.0)] + [(False, None, None)] * 3)
    # The inert participant is active in another instance: only that instance counts.
    inert_elsewhere = unit(2, 1, 0.5, [(True, "correct", 250.0)] * 2)
    moves = active + inert + inert_elsewhere
    all_rows = interval_table(moves, [1.0, 0.5])
    kept = interval_table(moves, [1.0, 0.5], min_feedback_rate=0.5)
    assert all_rows[0].subjects == 2 and all_rows[0].removed == 0
    assert kept[0].subjects == 1 and kept[0].removed == 1 and kept[0].removed_pct == 50.0
    assert kept[0].latency_correct_mean == pytest.approx(300.0)
    assert kept[1].subjects == 1 and kept[1].removed == 0
    assert all_rows[0].latency_correct_mean == pytest.approx((300 * 3 + 900) / 4)


def test_empty_intervals_give_empty_rows():
    (row,) = interval_table([], [1.5])
    assert row.subjects == 0 and row.tpr_correct is None and row.feedback_rate is None


@pytest.mark.django_db
def test_the_study_analysis_reads_the_database(started, browser_records):
    from studies import services

    session, _ = started
    _, parsed = parse_batch({"batch": 1, "records": browser_records(session, label="mixed")})
    services.records_ingest(session=session, batch=1, records=parsed)
    result = analysis.study_analysis(session.study)
    assert [r.interval_s for r in result["all"]] == [1.0, 0.5]
    for row in result["all"]:
        assert row.subjects == 1 and row.feedback_rate == 100.0
        assert row.latency_correct_mean == pytest.approx(300.0)
        assert 0 < row.moves == row.correct_moves + row.incorrect_moves
    survey = {block["interval_s"]: block for block in result["surveys"]}
    first = session.order[0]
    comfort = next(i for i in survey[first]["items"] if i["key"] == "comfort")
    assert comfort["mean"] == 6 and comfort["n"] == 1
    able = next(i for i in survey[first]["items"] if i["key"] == "able_all")
    assert able["yes"] == 100.0
    ideal = next(i for i in survey[first]["items"] if i["key"] == "ideal_interval")
    assert ideal["distribution"]["1.5-3.0 s"] == 100.0
    shorter = next(i for i in survey[first]["items"] if i["key"] == "shorter_accuracy")
    assert shorter["below"] == 100.0  # "decrease"
    axes, series = result["radar"]["axes"], result["radar"]["series"]
    assert "Comfort" in axes and len(series) == 2
    assert all(v is None or 0 <= v <= 1 for s in series for v in s["values"])


@pytest.mark.django_db
def test_the_comparison_has_no_errp_figures_until_evaluations_are_stored(started):
    from studies.selectors import errp_decoding_figures

    assert errp_decoding_figures() == []
    comparison = analysis.manual_vs_errp(started[0].study)
    assert comparison["errp"] == [] and len(comparison["manual"]) == 2
