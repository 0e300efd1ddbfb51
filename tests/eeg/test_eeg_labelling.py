"""Decoded labels measured like people's (:mod:`eeg.labelling`): the TPRs on correct and wrong
moves, the counts per state, the single-epoch decoding time and the comparison row."""

from __future__ import annotations

import time

import numpy as np
import pytest

from eeg.labelling import (
    DECODE_TIMING_REPEATS,
    decode_time_ms,
    decoded_rates,
    errp_figure,
    pace_text,
    session_source,
    tally_states,
)
from games.sap import SAP


def test_decoded_rates_are_the_shares_of_correct_and_of_wrong_moves_labelled_right():
    y = [0, 0, 0, 1, 1, 0]
    predicted = [0, 1, 0, 1, 0, 0]
    tpr_correct, tpr_incorrect = decoded_rates(y, predicted)
    assert tpr_correct == pytest.approx(3 / 4)  # 3 of the 4 correct moves left unflagged
    assert tpr_incorrect == pytest.approx(1 / 2)  # 1 of the 2 wrong moves flagged


def test_decoded_rates_of_a_missing_kind_of_move_are_none():
    assert decoded_rates([0, 0], [1, 0]) == (0.5, None)
    assert decoded_rates(np.array([1, 1, 1]), np.array([1, 1, 0])) == (None, pytest.approx(2 / 3))


def _sap(state, outcome, step=0):
    return SAP("maze", 0, step, state, 0, state, outcome)


def test_tally_states_counts_moves_wrong_and_decoded_errors_per_state():
    saps = [
        _sap((1, 1), "correct"),
        _sap((1, 1), "commission"),
        _sap((1, 1), "omission"),
        _sap((2, 3), "correct"),
    ]
    y = [0, 1, 1, 0]
    predicted = [1, 1, 0, 0]
    counts = tally_states(saps, y, predicted)
    assert counts == {
        (1, 1): {"actions": 3, "wrong": 2, "decoded_error": 2, "commission": 1, "omission": 1},
        (2, 3): {"actions": 1, "wrong": 0, "decoded_error": 0, "commission": 0, "omission": 0},
    }
    # a second subject's moves add to the same table
    tally_states([_sap((2, 3), "commission")], [1], [1], counts)
    assert counts[(2, 3)] == {
        "actions": 2, "wrong": 1, "decoded_error": 1, "commission": 1, "omission": 0,
    }  # fmt: skip


class _TimedModel:
    """A model whose first decision takes 0.2 s and the others none: the median ignores it."""

    def __init__(self):
        self.calls = []

    def decision_function(self, X):
        if not self.calls:
            time.sleep(0.2)
        self.calls.append(X)
        return np.zeros(len(X))


def test_decode_time_ms_is_the_median_of_single_epoch_calls_in_ms():
    X = np.arange(3 * 2 * 4, dtype=float).reshape(3, 2, 4)
    model = _TimedModel()
    ms = decode_time_ms(model, X)
    assert len(model.calls) == DECODE_TIMING_REPEATS
    assert all(call.shape == (1, 2, 4) for call in model.calls)  # one epoch per call
    np.testing.assert_array_equal(model.calls[4][0], X[1])  # cycled through the epochs
    assert 0 <= ms < 100  # the one 200 ms call is not the median


def test_decode_time_ms_is_in_milliseconds():
    class Slow:
        def decision_function(self, X):
            time.sleep(0.002)

    assert decode_time_ms(Slow(), np.zeros((2, 1, 1))) >= 2.0


def test_session_source_is_simulated_only_when_every_recording_is():
    assert session_source([{"simulated": True}, {"simulated": True}]) == "simulated cohort"
    assert session_source([{"simulated": True}, {"simulated": False}]) == "lab sessions"
    assert session_source([]) == "lab sessions"
    assert session_source(r for r in [{"simulated": True}]) == "simulated cohort"


def test_pace_text():
    assert pace_text(1.5) == "1.5 s pace"
    assert pace_text(0.75) == "0.75 s pace"
    assert pace_text(None) == "pace unknown"


def test_errp_figure_averages_subjects_and_adds_the_decoding_time_to_the_epoch_end():
    row = errp_figure(
        game="maze", label="decoder job, 10-fold CV, 3 subjects (lab sessions)",
        source="lab sessions", per_subject_rates=[(0.9, 0.7), (0.8, None), (0.7, 0.5)],
        epoch_end_s=0.8, decode_ms=[1.0, 3.0, 2.0], pace_s=1.5, settings={"n_splits": 10},
    )  # fmt: skip
    assert row["label"] == "maze, 1.5 s pace, decoder job, 10-fold CV, 3 subjects (lab sessions)"
    assert row["n_subjects"] == 3
    assert row["tpr_correct"] == pytest.approx(0.8)
    assert row["tpr_incorrect"] == pytest.approx(0.6)  # the subject without wrong moves left out
    assert row["epoch_end_ms"] == pytest.approx(800.0)
    assert row["decode_ms"] == 2.0  # the median of the models' times
    assert row["latency_ms"] == pytest.approx(802.0)
    assert row["settings"] == {"n_splits": 10} and row["pace_s"] == 1.5


def test_errp_figure_without_pace_or_timing():
    row = errp_figure(
        game="catch", label="x", source="simulated cohort", per_subject_rates=[],
        epoch_end_s=0.6, decode_ms=[],
    )  # fmt: skip
    assert row["label"] == "catch, x"
    assert row["decode_ms"] is None and row["latency_ms"] is None
    assert row["tpr_correct"] is None and row["n_subjects"] == 0 and row["settings"] == {}
