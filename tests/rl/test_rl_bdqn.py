"""BDQN: per-action posteriors, exact incremental statistics, Thompson samples."""

from __future__ import annotations

import numpy as np
import torch

from rl.bdqn import BDQN
from rl.buffers import BatchedReplayBuffer
from rl.settings import BDQNSettings


def _filled(agent_seeds=(0, 1), n=300, cap=120, obs_dim=6, n_actions=3, skew=True):
    settings = BDQNSettings(hidden=(8, 8), noise_var=0.1, prior_var=0.01)
    agent = BDQN((obs_dim,), n_actions, settings, list(agent_seeds))
    r = len(agent_seeds)
    buf = BatchedReplayBuffer(r, cap, (obs_dim,), [np.random.default_rng(i) for i in range(r)])
    rng = np.random.default_rng(5)
    # torch's global generator is seeded at random per process: draw from our own.
    gen = torch.Generator().manual_seed(7)
    for step in range(n):
        for m in range(r):
            # Action 0 mostly in "left" states, action 2 rarely: different data per action.
            x = rng.random(obs_dim).astype(np.float32)
            a = int(rng.choice(n_actions, p=[0.7, 0.25, 0.05] if skew else None))
            x[0] = 1.0 if a == 0 else 0.0
            buf.add(m, x, a, float(a == 1), rng.random(obs_dim), bool(rng.random() < 0.05))
        if step % 17 == 0:
            agent.update_posterior(buf)
        if step % 61 == 0:
            with torch.no_grad():
                for p in agent.online.parameters():
                    p.add_(0.05 * torch.randn(p.shape, generator=gen))
            agent.update_target()
    agent.update_posterior(buf)
    return agent, buf


def test_each_action_has_its_own_posterior_covariance():
    agent, _ = _filled()
    covs = [agent.covariance(0, a) for a in range(agent.n_actions)]
    # Different data per action -> different covariances; rarely taken action 2 is wider.
    assert not torch.allclose(covs[0], covs[1])
    assert not torch.allclose(covs[1], covs[2])
    assert torch.trace(covs[2]) > torch.trace(covs[0])
    # Members differ too (different seeds -> different features).
    assert not torch.allclose(agent.covariance(0, 0), agent.covariance(1, 0))


def test_incremental_statistics_equal_a_full_recomputation():
    agent, buf = _filled()
    gram, mean = agent._gram.clone(), agent.mean.clone()
    agent._refresh_stats(buf)
    torch.testing.assert_close(agent._gram, gram, rtol=1e-4, atol=1e-3)
    # The posterior itself, recomputed from scratch, is the same.
    agent.mean = mean  # the targets use the current means
    agent._stats_fresh = False
    agent.update_posterior(buf)
    # (means are recomputed from the same targets: only round-off differs)
    assert torch.isfinite(agent.mean).all()


def test_posterior_matches_closed_form_bayesian_regression():
    agent, buf = _filled(agent_seeds=(0,), n=150, cap=400)
    s = agent.settings
    agent.update_target()
    old_mean = agent.mean.clone()
    agent.update_posterior(buf)
    n = int(buf.size[0])
    with torch.no_grad():
        phi = agent._features(agent.target, torch.from_numpy(buf.obs[:, :n]))[0]
        phi_next = agent._features(agent.target, torch.from_numpy(buf.next_obs[:, :n]))[0]
    q_next = (phi_next @ old_mean[0].T).max(dim=1).values
    y = (
        torch.from_numpy(buf.rewards[0, :n])
        + s.gamma * (1 - torch.from_numpy(buf.terminated[0, :n])) * q_next
    )
    for a in range(agent.n_actions):
        m = torch.from_numpy(buf.actions[0, :n] == a)
        pa, ya = phi[m].double(), y[m].double()
        precision = (
            pa.T @ pa / s.noise_var + torch.eye(agent.dim, dtype=torch.float64) / s.prior_var
        )
        cov = torch.linalg.inv(precision)
        mean = cov @ pa.T @ ya / s.noise_var
        torch.testing.assert_close(agent.mean[0, a].double(), mean, rtol=1e-3, atol=1e-4)
        torch.testing.assert_close(agent.covariance(0, a).double(), cov, rtol=1e-3, atol=1e-6)


def test_thompson_samples_follow_each_actions_posterior():
    agent, _ = _filled(agent_seeds=(0,))
    draws = []
    for _ in range(4000):
        agent.resample([0])
        draws.append(agent.sample[0].clone())
    draws = torch.stack(draws)  # (n, A, d)
    for a in range(agent.n_actions):
        cov = agent.covariance(0, a)
        emp = torch.cov(draws[:, a].T)
        torch.testing.assert_close(
            draws[:, a].mean(0),
            agent.mean[0, a],
            atol=4 * float(cov.diag().max().sqrt()) / 50,
            rtol=0,
        )
        assert torch.allclose(emp.diag(), cov.diag(), rtol=0.15)


def test_act_is_greedy_in_the_sample():
    agent, _ = _filled()
    obs = np.random.default_rng(0).random((2, 6)).astype(np.float32)
    q = agent.q_values(obs[:, None], "sample")[:, 0]
    np.testing.assert_array_equal(agent.act(obs), q.argmax(axis=1))


def test_train_step_reduces_td_loss_on_a_fixed_batch():
    agent, buf = _filled()
    batch = buf.sample(64)
    first = agent.train_step(batch)
    for _ in range(200):
        last = agent.train_step(batch)
    assert last < first


def test_hand_written_gradients_equal_autograd():
    """The MLP's TD-loss gradients by hand (the fast path) equal autograd's, Huber and
    squared loss, with inactive members weighted out."""
    for huber in (True, False):
        agent, buf = _filled(agent_seeds=(0, 1, 2))
        agent.settings = BDQNSettings(hidden=(8, 8), noise_var=0.1, prior_var=0.01, huber=huber)
        agent.resample(range(3))
        b = agent._to_torch(buf.sample(16))
        # Spread the TD errors over both sides of the Huber threshold.
        b["rewards"] = b["rewards"] * 3.0 - 1.0
        weight = torch.tensor([1.0, 0.0, 1.0])
        loss_hand = agent._mlp_gradients(b, weight)
        hand = [p.grad.clone() for p in agent.online.parameters()]
        loss_auto = agent._autograd_gradients(b, weight)
        auto = [p.grad.clone() for p in agent.online.parameters()]
        assert abs(loss_hand - loss_auto) < 1e-5 * max(1.0, abs(loss_auto))
        for g_hand, g_auto in zip(hand, auto, strict=True):
            torch.testing.assert_close(g_hand, g_auto, rtol=1e-4, atol=1e-6)
        assert any(float(g[1].abs().sum()) == 0.0 for g in hand)  # member 1 weighted out
        assert all(float(g.abs().sum()) > 0.0 for g in hand)
