"""Reward shaping: the soft-Q likelihood, Algorithm 2's r_a, the baselines, shared labels."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from games.sap import SAP
from rl.feedback import FlipOracle
from rl.labels import LabelledTrajectories, labelled_trajectories, shared_labels
from rl.settings import FeedbackSettings, ShapingSettings
from rl.shaping import (
    FullAccessShaper,
    SimpleModel,
    _distinct,
    _transitions,
    beta,
    fit_robust,
    random_transitions,
    soft_q_log_likelihood,
    terminal_states,
)


def test_soft_q_log_likelihood_is_the_log_of_the_papers_likelihood():
    q = torch.tensor([[1.0, 2.0, 0.5], [0.0, -1.0, 3.0]])
    actions = torch.tensor([1, 0])
    errp = torch.tensor([0.0, 1.0])
    alpha = 0.7
    ll = soft_q_log_likelihood(q, actions, errp, alpha)
    pi = torch.softmax(q / alpha, dim=1)
    expected = torch.stack([torch.log(pi[0, 1]), torch.log(1 - pi[1, 0])])
    torch.testing.assert_close(ll, expected)
    # Stable where pi is ~1: log(1 - pi) stays finite.
    big = torch.tensor([[200.0, 0.0]])
    assert torch.isfinite(
        soft_q_log_likelihood(big, torch.tensor([0]), torch.tensor([1.0]), 1.0)
    ).all()


def test_label_noise_is_the_likelihood_of_labels_flipped_at_that_rate():
    q = torch.tensor([[1.0, 2.0, 0.5], [0.0, -1.0, 3.0]])
    actions = torch.tensor([1, 0])
    errp = torch.tensor([0.0, 1.0])
    eps = 0.2
    ll = soft_q_log_likelihood(q, actions, errp, 0.7, label_noise=eps)
    pi = torch.softmax(q / 0.7, dim=1)
    p_positive = (1 - eps) * pi[0, 1] + eps * (1 - pi[0, 1])
    p_errp = (1 - eps) * (1 - pi[1, 0]) + eps * pi[1, 0]
    torch.testing.assert_close(ll, torch.log(torch.stack([p_positive, p_errp])))
    # One label can no longer be certain: its likelihood is bounded by 1 - epsilon, so a
    # pair the model is sure of gains (almost) nothing by being surer.
    sure = torch.tensor([[30.0, 0.0]])
    bounded = soft_q_log_likelihood(sure, torch.tensor([0]), torch.tensor([0.0]), 1.0, eps)
    torch.testing.assert_close(bounded, torch.log(torch.tensor([1 - eps])), atol=1e-6, rtol=0)
    # And a label that contradicts a confident model costs at most log(epsilon), not -30.
    wrong = soft_q_log_likelihood(sure, torch.tensor([0]), torch.tensor([1.0]), 1.0, eps)
    assert float(wrong) >= math.log(eps) - 1e-6


def test_label_noise_reads_a_lone_contradicting_label_as_a_flip():
    """Action 0 of one state labelled correct three times and ErrP once: the paper's
    likelihood fits pi(0) = 3/4, the share of positive labels; assuming 30 % of labels
    flipped, the one ErrP is explained as a flip and pi(0) goes to ~1."""
    actions = torch.tensor([0, 0, 0, 0, 1])
    errp = torch.tensor([0.0, 0.0, 0.0, 1.0, 1.0])
    fitted = {}
    for eps in (0.0, 0.3):
        q = torch.zeros(1, 2, requires_grad=True)
        opt = torch.optim.Adam([q], lr=0.05)
        for _ in range(2000):
            loss = -soft_q_log_likelihood(q.expand(5, 2), actions, errp, 1.0, eps).sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
        fitted[eps] = float(torch.softmax(q, dim=1)[0, 0])
    assert fitted[0.0] == pytest.approx(0.8, abs=0.02)  # 4 of 5 labels favour action 0
    assert fitted[0.3] > 0.97


def test_beta_schedule():
    s = ShapingSettings()
    assert beta(0, s) == pytest.approx(3.0)
    assert beta(80, s) == pytest.approx(3.0 / math.e)


def test_full_access_penalises_decoded_errps_and_counts_every_step():
    oracle = FlipOracle(1.0, np.random.default_rng(0))
    shaper = FullAccessShaper(oracle, penalty=0.1)
    good = SAP("maze", 0, 0, (1, 1), 3, (2, 1), "correct")
    bad = SAP("maze", 0, 1, (2, 1), 0, (1, 1), "commission")
    assert shaper.reward(good, 0.0, False, 0) == 0.0
    assert shaper.reward(bad, 1.0, False, 0) == pytest.approx(0.9)
    assert shaper.n_queries == 2


@pytest.fixture
def labelled(tiny):
    settings = tiny(
        method="robust",
        n_trajectories=6,
        feedback=FeedbackSettings(kind="flip_oracle", accuracy=0.9),
    )
    oracle = FlipOracle(0.9, np.random.default_rng(0))
    data = labelled_trajectories(settings, 0, oracle, np.random.SeedSequence(1))
    return settings, data, oracle


def test_labelled_trajectories_query_every_sap(labelled):
    settings, data, oracle = labelled
    assert len(data.trajectories) == 6
    assert oracle.n_queries == data.n_saps
    assert all(len(t) == len(y) for t, y in zip(data.trajectories, data.labels, strict=True))
    assert 0.8 < data.label_accuracy() <= 1.0


def test_labels_are_shared_through_the_cache_and_prefix_consistent(tiny, tmp_path):
    fb = FeedbackSettings(kind="flip_oracle", accuracy=0.8)
    big = tiny(method="robust", n_trajectories=6, feedback=fb)
    small = big.replace(n_trajectories=3)
    fresh = labelled_trajectories(
        small, 0, FlipOracle(0.8, np.random.default_rng(5)), np.random.SeedSequence(9)
    )
    with shared_labels(tmp_path):
        labelled_trajectories(
            big, 0, FlipOracle(0.8, np.random.default_rng(5)), np.random.SeedSequence(9)
        )
        assert len(list(tmp_path.glob("labels-*.json"))) == 1
        oracle = FlipOracle(0.8, np.random.default_rng(5))
        cached = labelled_trajectories(small, 0, oracle, np.random.SeedSequence(9))
    assert oracle.n_queries == cached.n_saps  # cached labels still count as queries
    assert cached.trajectories == fresh.trajectories
    assert all((a == b).all() for a, b in zip(cached.labels, fresh.labels, strict=True))


def test_robust_model_prefers_correct_actions_and_r_a_follows_the_formula(labelled, tiny):
    settings, data, _ = labelled
    nvec = np.array([5, 6])
    d_r = random_transitions(settings, 300, np.random.default_rng(0))
    shaping = ShapingSettings(epochs=300)
    model = fit_robust(data, d_r, nvec, 4, shaping, 0.95, seed=0)
    saps, labels = data.flat()
    states = np.array([s.state for s in saps])
    actions = np.array([s.action for s in saps])
    q = model.q_h(model.q_h.encode(states))
    pi = torch.softmax(q / shaping.alpha, dim=1).gather(1, torch.from_numpy(actions)[:, None])[:, 0]
    correct = torch.from_numpy(np.array([s.outcome == "correct" for s in saps]))
    assert pi[correct].mean() > pi[~correct].mean() + 0.2
    # r_a = Q_B(s,a) - gamma * max_a' Q_B(s',a'), Q_B = Q_h + t.
    next_states = np.array([s.next_state for s in saps])
    r_a = model.aux_reward(states, actions, next_states, np.zeros(len(saps)))
    qb = model.q_b(states).gather(1, torch.from_numpy(actions)[:, None])[:, 0]
    expected = qb - 0.95 * model.q_b(next_states).max(dim=1).values
    np.testing.assert_allclose(r_a, expected.numpy(), rtol=1e-5, atol=1e-6)
    # A terminal transition has no bootstrap term.
    r_end = model.aux_reward(states[:1], actions[:1], next_states[:1], np.ones(1))
    np.testing.assert_allclose(r_end, qb[:1].numpy(), rtol=1e-5)
    assert "j2_l1" in model.info


def test_no_baseline_has_t_zero(labelled):
    settings, data, _ = labelled
    d_r = random_transitions(settings, 50, np.random.default_rng(0))
    model = fit_robust(
        data, d_r, np.array([5, 6]), 4, ShapingSettings(epochs=20), 0.95, 0, use_baseline=False
    )
    assert model.t is None
    s = np.array([[1, 1]])
    torch.testing.assert_close(model.q_b(s), model.q_h(model.q_h.encode(s)))


def test_simple_model_learns_the_labels(labelled):
    _, data, _ = labelled
    model = SimpleModel(np.array([5, 6]), 4, ShapingSettings(epochs=300), seed=0).fit(
        data, np.random.default_rng(0)
    )
    saps, _ = data.flat()
    states = np.array([s.state for s in saps])
    actions = np.array([s.action for s in saps])
    r = model.aux_reward(states, actions, states, np.zeros(len(saps)))
    correct = np.array([s.outcome == "correct" for s in saps])
    assert r[correct].mean() > r[~correct].mean()
    assert np.all(np.abs(r) <= 0.1 + 1e-6)


def test_labelled_trajectories_json_round_trip(labelled):
    _, data, _ = labelled
    again = LabelledTrajectories.from_dict(data.to_dict())
    assert again.trajectories == data.trajectories
    assert again.head(2).n_saps == sum(len(t) for t in data.trajectories[:2])


def test_only_arrivals_at_the_target_are_terminal(tiny):
    """A stored session's episode may end at the step limit or be cut short: its last pair
    is not terminal then (the old rule marked every trajectory's last maze pair terminal)."""
    settings = tiny(method="robust", feedback=FeedbackSettings(kind="flip_oracle"))
    won = [
        SAP("maze", 0, 0, (3, 3), 1, (3, 4), "correct"),  # arrives at the tiny target
    ]
    cut = [
        SAP("maze", 1, 0, (1, 1), 1, (1, 2), "correct"),
        SAP("maze", 1, 1, (1, 2), 1, (1, 3), "correct"),  # the session stopped here
    ]
    data = LabelledTrajectories([won, cut], [np.zeros(1, int), np.zeros(2, int)], 0)
    terminal = terminal_states(settings)
    assert terminal == {(3, 4)}
    _, _, _, done, _ = _transitions(data, terminal)
    np.testing.assert_array_equal(done, [1.0, 0.0, 0.0])


def test_distinct_rows_weighted_by_their_counts_give_the_plain_mean():
    """J1, J2 and the simple baseline's loss sum each distinct pair once, weighted by its
    count: the same objective as the mean over every labelled pair."""
    rng = np.random.default_rng(0)
    states = rng.integers(0, 3, (500, 2))
    actions = rng.integers(0, 2, 500)
    errp = rng.integers(0, 2, 500).astype(np.float32)
    first, inverse, counts = _distinct(states, actions, errp)
    assert counts.sum() == 500 and len(first) <= 3 * 3 * 2 * 2
    np.testing.assert_array_equal(states[first][inverse], states)
    np.testing.assert_array_equal(actions[first][inverse], actions)
    np.testing.assert_array_equal(errp[first][inverse], errp)
    value = np.sin(states[:, 0] * 1.3 + states[:, 1]) + actions * 0.7 - errp
    np.testing.assert_allclose((counts * value[first]).sum() / counts.sum(), value.mean())


def test_coverage_selection_picks_new_pairs_per_pair_shown_and_stops_when_saturated():
    from games.sap import SAP
    from rl.labels import select_by_coverage

    def traj(*pairs):
        return [SAP("maze", 0, i, s, a, s, "correct") for i, (s, a) in enumerate(pairs)]

    long_loop = traj(((0, 0), 1), ((0, 1), 2), ((0, 0), 1), ((0, 1), 2), ((0, 0), 3))  # 3 new / 5
    short = traj(((0, 0), 3), ((1, 0), 1))  # 2 new / 2
    other = traj(((2, 2), 0), ((1, 2), 0), ((0, 2), 2))  # 3 new / 3
    repeat = traj(((0, 0), 3), ((1, 0), 1))  # nothing new once `short` is shown
    pool = [long_loop, short, other, repeat]
    assert select_by_coverage(pool, 4) == [1, 2, 0]  # saturated after three
    assert select_by_coverage(pool, 2) == [1, 2]  # the first K of a longer choice


def test_coverage_selection_shows_fewer_pairs_than_the_first_k(tiny):
    from rl.experiment import seed_streams
    from rl.feedback import FlipOracle
    from rl.settings import FeedbackSettings, ShapingSettings

    fb = FeedbackSettings(kind="flip_oracle", accuracy=0.8)
    first = tiny(method="advantage", n_trajectories=5, feedback=fb)
    coverage = first.replace(shaping=ShapingSettings(trajectory_selection="coverage", mcts_pool=20))
    assert coverage.label == "advantage_5_coverage"
    streams = seed_streams(0)
    a = labelled_trajectories(
        first, 0, FlipOracle(0.8, np.random.default_rng(0)), streams["labels"]
    )
    b = labelled_trajectories(
        coverage, 0, FlipOracle(0.8, np.random.default_rng(0)), streams["labels"]
    )
    pairs = lambda data: {(s.state, s.action) for t in data.trajectories for s in t}  # noqa: E731
    assert len(b.trajectories) <= 5 and b.n_saps <= a.n_saps
    assert len(pairs(b)) / b.n_saps >= len(pairs(a)) / a.n_saps


def test_a_saturated_coverage_choice_is_read_back_from_the_cache(tiny, tmp_path, monkeypatch):
    """Coverage selection can stop before K; the cache must still answer K (and any K' <= K
    asked since) without playing MCTS and asking the observer again."""
    from rl.experiment import seed_streams
    from rl.settings import ShapingSettings

    fb = FeedbackSettings(kind="flip_oracle", accuracy=0.8)
    coverage = tiny(
        method="advantage",
        n_trajectories=50,
        feedback=fb,
        shaping=ShapingSettings(trajectory_selection="coverage", mcts_pool=50),
    )
    with shared_labels(tmp_path):
        made = labelled_trajectories(
            coverage, 0, FlipOracle(0.8, np.random.default_rng(0)), seed_streams(0)["labels"]
        )
        assert len(made.trajectories) < 50  # saturated on the tiny maze
        import games.mcts

        def no_mcts(*args, **kwargs):
            raise AssertionError("MCTS played again: the cache missed")

        monkeypatch.setattr(games.mcts, "generate_trajectories", no_mcts)
        for k in (50, 40):
            oracle = FlipOracle(0.8, np.random.default_rng(0))
            again = labelled_trajectories(
                coverage.replace(n_trajectories=k), 0, oracle, seed_streams(0)["labels"]
            )
            assert again.trajectories == made.trajectories
            assert oracle.n_queries == made.n_saps  # still counted as queries
        fewer = labelled_trajectories(
            coverage.replace(n_trajectories=1), 0, FlipOracle(0.8, np.random.default_rng(0)),
            seed_streams(0)["labels"],
        )  # fmt: skip
        assert fewer.trajectories == made.trajectories[:1]


def test_anchored_baseline_skips_self_loops_and_puts_the_best_state_at_zero(tiny):
    from rl.envs import state_nvec
    from rl.experiment import seed_streams

    fb = FeedbackSettings(kind="flip_oracle", accuracy=1.0)
    settings = tiny(method="robust", n_trajectories=3, feedback=fb)
    anchored = settings.replace(shaping=ShapingSettings(baseline_fit="anchored", epochs=100))
    assert anchored.label == "robust_3_anchored"
    streams = seed_streams(0)
    data = labelled_trajectories(
        settings, 0, FlipOracle(1.0, np.random.default_rng(0)), streams["labels"]
    )
    d_r = random_transitions(settings, 300, np.random.default_rng(1))
    model = fit_robust(
        data, d_r, state_nvec(settings), 4, anchored.shaping, 0.95, 0,
        terminal=terminal_states(settings),
    )  # fmt: skip
    states = np.unique(np.concatenate([s.reshape(-1, 2) for s in (d_r[0],)]), axis=0)
    states = np.asarray([s for s in map(tuple, states) if s != (3, 4)])
    v_b = model.q_b(states).max(dim=1).values
    assert float(v_b.max()) == pytest.approx(0.0, abs=1e-5)
    assert "t_offset" in model.info
