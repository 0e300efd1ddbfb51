"""The authors' agent exactly: their exploration term, the printed J1, per-pair oracle errors."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from rl.authors_bdqn import exploration_scale
from rl.feedback import SAP, FlipOracle, make_feedback
from rl.settings import FeedbackSettings, Settings, ShapingSettings
from rl.shaping import j1_terms, soft_q_log_likelihood

ROOT = Path(__file__).resolve().parents[2]

# Fixed inputs: d = 2 features, 4 actions with distinct covariances.
PHI = np.array([[1.0, 2.0]])
COV = np.array(
    [
        [[2.0, 0.0], [0.0, 1.0]],  # phi C_0 phi = 2 * 1 + 1 * 4 = 6
        [[5.0, 0.0], [0.0, 5.0]],  # 5 + 20 = 25
        [[1.0, 1.0], [1.0, 1.0]],  # (1 + 2)^2 = 9
        [[0.0, 0.0], [0.0, 0.5]],  # 0.5 * 4 = 2
    ]
)


def test_their_exploration_term_takes_action_zeros_covariance_for_every_action():
    # Their action_selection evaluates phi_s.dot(Cov_W).dot(phi_s.T)[0, 0] on the stacked
    # (A, d, d) covariances: numpy's dot of (1, d) with (A, d, d) is (1, A, d), so [0, 0]
    # is action 0's quadratic form, whatever the action.
    theirs = PHI.dot(COV).dot(PHI.T)[0, 0]
    assert theirs.shape == (1,) and theirs[0] == 6.0
    ours = exploration_scale(PHI, COV[None], "first_action")
    assert ours.shape == (1, 1) and ours[0, 0] == 6.0
    assert np.array_equal(np.broadcast_to(ours, (1, 4)), np.full((1, 4), 6.0))
    assert exploration_scale(PHI, COV[None], "per_action").tolist() == [[6.0, 25.0, 9.0, 2.0]]
    with pytest.raises(ValueError):
        exploration_scale(PHI, COV[None], "both")


def test_with_eps_one_their_term_acts_on_the_posterior_mean():
    # Once the win rate passes 0.5 eps = 1: the same bonus for every action, so argmax of
    # mean + bonus is argmax of the mean; the per-action correction can overturn it.
    mean_q = np.array([[1.0, 0.0, 0.5, 0.9]])
    first = mean_q + exploration_scale(PHI, COV[None], "first_action") * 1.0
    per = mean_q + exploration_scale(PHI, COV[None], "per_action") * 1.0
    assert int(np.argmax(first)) == int(np.argmax(mean_q)) == 0
    assert int(np.argmax(per)) == 1


def test_the_authors_protocol_defaults_to_their_term_and_the_correction_is_named():
    assert Settings(protocol="authors").authors.exploration_covariance == "first_action"
    from rl.reproduce import AUTHORS_QUICK_PLAN, ROUNDS_1_2_AGENT, experiments

    assert ROUNDS_1_2_AGENT.exploration_covariance == "per_action"
    assert {s.authors.exploration_covariance for s in experiments(AUTHORS_QUICK_PLAN)} == {
        "first_action"
    }


def test_the_committed_rounds_rebuild_with_the_per_action_term_they_ran_with():
    sys.path.insert(0, str(ROOT / "scripts"))
    import authors_grid

    saved = json.loads((ROOT / "rl/results/authors-grid/runs-oracle.json").read_text())
    ran = {Settings.from_dict(r["settings"]).to_json() for r in saved["results"]}
    assert ran == {s.to_json() for s in authors_grid.stage_experiments("oracle")}
    assert {
        s.authors.exploration_covariance for s in authors_grid.stage_experiments("primary")
    } == {"per_action"}


def test_j1_as_printed_is_the_sum_of_likelihoods():
    # q = (log 3, 0), alpha = 1: pi(a=0) = 3 / 4. A positive label's likelihood is 3/4, an
    # ErrP's 1/4; the printed J1 sums them, the log-likelihood sums their logs.
    q = torch.tensor([[math.log(3.0), 0.0], [math.log(3.0), 0.0]])
    ll = soft_q_log_likelihood(q, torch.tensor([0, 0]), torch.tensor([0.0, 1.0]), 1.0)
    assert torch.allclose(j1_terms(ll, "likelihood_sum"), torch.tensor([0.75, 0.25]))
    assert torch.allclose(j1_terms(ll, "log_likelihood"), torch.log(torch.tensor([0.75, 0.25])))
    with pytest.raises(ValueError):
        j1_terms(ll, "sum")
    with pytest.raises(ValueError):
        ShapingSettings(j1="sum")
    s = Settings(
        protocol="authors",
        method="robust",
        feedback=FeedbackSettings(kind="flip_oracle"),
        shaping=ShapingSettings(j1="likelihood_sum"),
    )
    assert s.label == "robust_20_j1sum"
    assert Settings.from_json(s.to_json()) == s


def _saps(n_pairs, repeats):
    return [
        SAP("maze", 0, i, (1, i % 5), i % 4, (i % 3, (i + 1) % 5), ("correct", "commission")[i % 2])
        for _ in range(repeats)
        for i in range(n_pairs)
    ]


def test_per_pair_oracle_repeats_each_pairs_first_error_and_independent_does_not():
    saps = _saps(40, 5)
    per_pair = make_feedback(
        FeedbackSettings(kind="flip_oracle", accuracy=0.7, flip_errors="per_pair"),
        np.random.default_rng(3),
    )
    assert isinstance(per_pair, FlipOracle) and per_pair.per_pair
    labels = per_pair.label(saps).reshape(5, 40)
    assert (labels == labels[0]).all()  # every query of a pair repeats its first label
    assert (per_pair.label(_saps(40, 1)) == labels[0]).all()  # across calls too
    independent = FlipOracle(0.7, np.random.default_rng(3)).label(saps).reshape(5, 40)
    assert not (independent == independent[0]).all()
    # Same accuracy either way: about 70 % of first labels equal the truth.
    truth = FlipOracle(1.0, np.random.default_rng(0)).label(_saps(40, 1))
    assert 0.5 < np.mean(labels[0] == truth) < 0.9
    fb = FeedbackSettings(kind="flip_oracle", accuracy=0.83, flip_errors="per_pair")
    assert fb.label == "oracle_p0.83_perpair" and FeedbackSettings.from_dict(fb.to_dict()) == fb
    # At its default the field is left out, so earlier rounds' labels-cache keys stand.
    assert "flip_errors" not in FeedbackSettings(kind="flip_oracle").to_dict()
