"""The authors' protocol (rl.authors_bdqn): their agent on their testbed, exactly and fast."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from games.authors_maze import AuthorsMazeEnv
from games.sap import SAP
from rl.authors_bdqn import PReLUNetwork, update_posterior, wins_from_every_cell
from rl.experiment import train, train_runs
from rl.feedback import FeedbackSource
from rl.settings import AuthorsAgentSettings, FeedbackSettings, Settings
from rl.shaping import FullAccessShaper, NoShaping


def authors(**changes) -> Settings:
    values = {"protocol": "authors", "max_episodes": 3, "seeds": (0,)}
    values.update(changes)
    return Settings(**values)


def free_slots() -> tuple[np.ndarray, np.ndarray]:
    env = AuthorsMazeEnv()
    free = np.flatnonzero(env.canvases.max(axis=0) == 1.0)
    return env.canvases.astype(np.float32), free


def test_network_gradient_equals_autograd_on_the_canvas():
    canvases, free = free_slots()
    members = 3
    net = PReLUNetwork(
        64, len(free), 4, AuthorsAgentSettings(), [np.random.default_rng(i) for i in range(members)]
    )
    # Non-zero PReLU slopes, so every branch of the backward pass is exercised.
    net.flat[:, net._offsets[3] :] = torch.randn(members, net.flat.shape[1] - net._offsets[3]) * 0.2
    slots = np.random.default_rng(0).integers(len(free) - 1, size=(members, 32))
    y = np.random.default_rng(1).standard_normal((members, 32, 4)).astype(np.float32)
    weight = np.full((members, 32), 1 / (32 * 4))

    flat = net.flat.clone().requires_grad_(True)
    views = net._make_views(flat)
    h = torch.from_numpy(canvases[free[slots]][:, :, free])  # the canvas on the free inputs
    for i in range(3):
        z = torch.bmm(h, views[i]) + views[3 + i]
        h = torch.where(z > 0, z, views[6 + i] * z)
    q = torch.bmm(h, net.last)
    loss = (
        ((q - torch.from_numpy(y)) ** 2) * torch.from_numpy(weight.astype(np.float32))[:, :, None]
    ).sum()
    loss.backward()

    captured = {}
    net._adam = lambda grad, active: captured.setdefault("grad", grad)
    net.fit_step(slots, y, weight, np.ones(members, bool))
    assert torch.allclose(captured["grad"], flat.grad, atol=1e-5, rtol=1e-4)
    assert np.allclose(
        net.q_of_cells()[np.arange(members)[:, None], slots], q.detach().numpy(), atol=1e-5
    )


def test_adam_leaves_inactive_members_as_they_are():
    _, free = free_slots()
    net = PReLUNetwork(
        64, len(free), 4, AuthorsAgentSettings(), [np.random.default_rng(i) for i in range(2)]
    )
    before = net.flat.clone()
    slots = np.zeros((2, 4), np.int64)
    net.fit_step(
        slots, np.ones((2, 4, 4), np.float32), np.full((2, 4), 1 / 16), np.array([True, False])
    )
    assert not torch.equal(net.flat[0], before[0])
    assert torch.equal(net.flat[1], before[1])


def test_posterior_is_their_forgetting_bayesian_regression():
    """One update by hand: P = 0.05 P + sum phi phi^T; mean = (P/0.1 + I)^-1 phiY / 0.1."""
    agent = AuthorsAgentSettings(posterior_batch=5, replay_size=5)
    rng = np.random.default_rng(0)

    class Replay:
        size = 5
        cell = np.array([0, 1, 2, 1, 0])
        action = np.array([0, 0, 1, 3, 0])
        reward = np.array([-0.04, -0.25, 1.0, -0.04, -0.25])
        next_cell = np.array([1, 2, 3, 0, 0])
        done = np.array([False, False, True, False, False])

    class Run:
        replay = Replay()
        replay_rng = np.random.default_rng(1)
        shaper = NoShaping()  # the stored rewards as they are (no beta at replay time)
        episode = 0

    phi = rng.standard_normal((1, 4, 8))
    best_next = rng.standard_normal((1, 4))
    phiphi = rng.standard_normal((1, 4, 8, 8))
    phiphi = phiphi @ np.swapaxes(phiphi, 2, 3)
    phiy = rng.standard_normal((1, 4, 8))
    start_pp, start_py = phiphi.copy(), phiy.copy()
    mean_w, cov_w = np.zeros((1, 4, 8)), np.zeros((1, 4, 8, 8))
    update_posterior([Run()], [0], phi, best_next, agent, phiphi, phiy, mean_w, cov_w, np.eye(8))
    y = Replay.reward + np.where(Replay.done, 0.0, 0.95 * best_next[0, Replay.next_cell])
    for a in range(4):
        rows = Replay.action == a  # a batch of the whole replay, in any order
        feats = phi[0, Replay.cell[rows]]
        expect_pp = 0.05 * start_pp[0, a] + feats.T @ feats
        expect_py = 0.05 * start_py[0, a] + feats.T @ y[rows]
        inv = np.linalg.inv(expect_pp / 0.1 + np.eye(8))
        assert np.allclose(phiphi[0, a], expect_pp)
        assert np.allclose(mean_w[0, a], inv @ expect_py / 0.1)
        assert np.allclose(cov_w[0, a], inv)


def test_completion_check_plays_the_greedy_policy_from_every_free_cell():
    env = AuthorsMazeEnv(observation="cell")
    env.reset(seed=0)
    optimal = np.zeros(64, np.int64)
    for cell in env.free_cells:
        env.set_state(divmod(cell, 8))
        (optimal[cell],) = env.correct_actions()
    assert wins_from_every_cell(env, optimal)
    looping = optimal.copy()
    looping[2] = 2  # (0, 2) left: a wall bump, the walk from there stays forever
    assert not wins_from_every_cell(env, looping)


def test_same_seed_same_run_and_a_run_does_not_depend_on_its_batch():
    settings = authors(max_episodes=4)
    alone = train_runs([(settings, 3)])[0]
    again = train_runs([(settings, 3)])[0]
    oracle = settings.replace(
        method="full_access", feedback=FeedbackSettings(kind="flip_oracle", accuracy=0.8)
    )
    batch = train_runs([(settings, 4), (settings, 3), (oracle, 5)])
    assert alone.returns == again.returns and alone.steps == again.steps
    assert batch[1].returns == alone.returns and batch[1].steps == alone.steps
    assert batch[0].returns != alone.returns
    assert batch[2].queries > 0 and alone.queries == 0


def test_a_members_fit_does_not_depend_on_the_other_members_of_its_batch():
    """Bitwise: the same member fitted alone, and beside others that sit some steps out (as
    members with smaller replays do at the end of each epoch) or train on other data."""
    _, free = free_slots()
    rng = np.random.default_rng(0)
    steps = [
        (
            rng.integers(len(free), size=(5, 32)),
            rng.standard_normal((5, 32, 4)).astype(np.float32),
            rng.random(5) < 0.5,
        )
        for _ in range(20)
    ]

    def fit(seeds: list[int], rows: list[int]) -> PReLUNetwork:
        net = PReLUNetwork(
            64, len(free), 4, AuthorsAgentSettings(), [np.random.default_rng(s) for s in seeds]
        )
        for cells, y, idle in steps:
            active = ~idle[rows]
            active[0] = True  # the member under test takes every step
            net.fit_step(cells[rows], y[rows], np.full((len(rows), 32), 1 / 128), active)
        return net

    alone = fit([7], [0])
    for seeds, rows in (([7, 1, 2], [0, 1, 2]), ([7, 3, 4, 5, 6], [0, 4, 3, 2, 1])):
        batched = fit(seeds, rows)
        assert torch.equal(batched.flat[0], alone.flat[0])
        assert torch.equal(batched._v[0], alone._v[0])


def test_a_runs_episodes_do_not_depend_on_the_runs_batched_with_it():
    """Seed 0 alone, and seed 0 among runs of other seeds, methods and budgets (the shorter
    ones finish and are compacted away from the batch): the same episodes, bitwise. A short
    fit (3 epochs) so that enough episodes fit the test: before Adam treated every member
    alike, this batch changed seed 0's episodes (at float32 rounding) within these 20."""
    settings = authors(max_episodes=20, authors=AuthorsAgentSettings(fit_epochs=3))
    oracle = settings.replace(
        method="full_access", feedback=FeedbackSettings(kind="flip_oracle", accuracy=0.8)
    )
    alone = train_runs([(settings, 0)])[0]
    specs = [(settings.replace(max_episodes=2), 1), (settings.replace(max_episodes=3), 2)]
    specs += [(settings, 0), (oracle, 10), (oracle.replace(max_episodes=9), 11)]
    in_batch = train_runs(specs)[2]
    assert in_batch.steps == alone.steps
    assert in_batch.returns == alone.returns
    assert in_batch.success_rate == alone.success_rate


def test_a_run_records_their_win_rate_and_the_episode_budget():
    result = train(authors(max_episodes=5, seeds=(0, 1)))
    for run in result.runs:
        assert run.n_episodes == 5 and not run.completed
        assert run.success_rate == [0.0] * 5  # their win rate is 0 until 32 episodes are played
        assert all(s > 0 for s in run.steps) and run.env_steps == sum(run.steps)
        assert all(r <= 1.0 for r in run.returns)
    summary = result.summary()
    assert summary["protocol"] == "authors" and summary["completion_rate"] == 0.0
    assert summary["complete_episode"]["median"] is None


class Always(FeedbackSource):
    name = "always"

    def _label(self, saps):
        return np.ones(len(saps), dtype=np.int64)


def test_full_access_on_their_protocol_replaces_the_reward_on_steps_that_do_not_end_the_game():
    shaper = FullAccessShaper(Always(), penalty=0.1, replace_with=-0.75)
    sap = SAP("maze", 0, 0, (0, 0), 3, (1, 0), "correct")
    assert shaper.reward(sap, -0.04, False, 0) == -0.75
    assert shaper.reward(sap, 1.0, True, 0) == 1.0  # the winning step is not shown
    assert shaper.n_queries == 1 and shaper.n_errp == 1
    literal = FullAccessShaper(Always(), penalty=0.1, replace_with=-0.75, label_terminal=True)
    assert literal.reward(sap, 1.0, True, 0) == -0.75  # their block as placed: the win too
    lab = FullAccessShaper(Always(), penalty=0.1)
    assert lab.reward(sap, 0.0, True, 0) == pytest.approx(-0.1)


def test_their_protocol_is_their_maze_only():
    with pytest.raises(ValueError, match="game must be 'maze'"):
        Settings(protocol="authors", game="catch")
    with pytest.raises(ValueError, match="protocol must be one of"):
        Settings(protocol="theirs")
    with pytest.raises(ValueError, match="env_kwargs"):
        Settings(protocol="authors", env_kwargs={"start": [0, 0]})
    assert Settings(protocol="authors").batch_key() != Settings().batch_key()


def test_settings_round_trip_with_the_authors_agent():
    settings = authors(authors=AuthorsAgentSettings(exploration_covariance="first_action"))
    assert Settings.from_dict(settings.to_dict()) == settings
    with pytest.raises(ValueError, match="exploration_covariance"):
        AuthorsAgentSettings(exploration_covariance="mine")
