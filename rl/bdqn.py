"""Bayesian DQN (Azizzadenesheli, Brunskill & Anandkumar 2018) for R runs at once.

The Q function is linear in learned features: ``Q(x, a) = w_a . [phi_theta(x), 1]``. Each
action has its own Bayesian linear regression (BLR) on the features, with prior
``w_a ~ N(0, sigma_0^2 I)`` and noise ``sigma_n^2``. The algorithm (their Algorithm 1):

- **Acting**: greedy in ``w~_a . phi(x)``, where ``w~`` is a Thompson sample from each
  action's posterior, re-drawn every ``thompson_period`` steps and at each episode start.
- **Feature learning**: a gradient step on ``(y - wbar_a . phi_theta(x))^2`` (Huber), with
  ``wbar`` the posterior means held fixed, and the Double-DQN target
  ``y = r + gamma (1 - terminated) wbar_{a*} . phi_target(x')``,
  ``a* = argmax_a w~_a . phi_theta(x')``.
- **Target network**: ``theta_target <- theta`` every ``target_update_period`` steps.
- **Posterior**: every ``posterior_update_period`` steps, each action's posterior is
  recomputed from *all* transitions in the replay buffer that took that action, with the
  target network's features and the target network's DQN targets
  ``y = r + gamma (1 - terminated) max_a' wbar_a' . phi_target(x')``:
  ``Lambda_a = Phi_a^T Phi_a / sigma_n^2 + I / sigma_0^2``, ``Sigma_a = Lambda_a^-1``,
  ``wbar_a = Sigma_a Phi_a^T y_a / sigma_n^2``.

Every action keeps its **own** covariance ``Sigma_a`` (stored as the Cholesky factor of
``Lambda_a``); some public ports sample all actions with one action's covariance.

Everything carries a leading member dimension R (see :mod:`rl.networks`): R runs, each with
its own seed, weights, posteriors and Thompson draws, trained by the same batched calls.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np
import torch

from rl.buffers import BatchedReplayBuffer
from rl.networks import (
    Adam,
    FeatureNet,
    clip_grad_norm_per_member,
    member_generators,
    select_member_tensors,
    select_members_,
)
from rl.settings import BDQNSettings

_STREAM_INIT = 1
_STREAM_THOMPSON = 2


class BDQN:
    """The agent of R independent runs.

    Parameters
    ----------
    obs_shape : tuple of int
        One observation's shape: ``(n,)`` or ``(C, H, W)``.
    n_actions : int
    settings : BDQNSettings
    seeds : sequence of int
        One per member; the member's initial weights and Thompson draws depend only on it.

    Attributes
    ----------
    mean : torch.Tensor, shape (R, A, d + 1)
        Posterior means ``wbar`` (the "target" head weights).
    precision_chol : torch.Tensor, shape (R, A, d + 1, d + 1)
        Lower Cholesky factor of each action's posterior precision ``Lambda_a``.
    sample : torch.Tensor, shape (R, A, d + 1)
        Current Thompson sample ``w~``.
    n_updates, n_posterior_updates : int
    """

    def __init__(
        self,
        obs_shape: tuple[int, ...],
        n_actions: int,
        settings: BDQNSettings,
        seeds: Sequence[int],
    ) -> None:
        self.settings = settings
        self.n_members = len(seeds)
        self.n_actions = int(n_actions)
        self.obs_shape = tuple(obs_shape)
        self.online = FeatureNet(
            self.n_members,
            self.obs_shape,
            settings.hidden,
            member_generators(seeds, _STREAM_INIT),
            settings.conv_channels,
            init=settings.init,
        )
        self.target = copy.deepcopy(self.online)
        for p in self.target.parameters():
            p.requires_grad_(False)
        # Adam is elementwise: on stacked parameters each member moves as if alone.
        self.optimizer = Adam(self.online.parameters(), lr=settings.learning_rate)
        self.dim = self.online.out_features + 1
        r, a, d = self.n_members, self.n_actions, self.dim
        self.mean = torch.zeros(r, a, d)
        eye = torch.eye(d).expand(r, a, d, d)
        self.precision_chol = (eye / np.sqrt(settings.prior_var)).contiguous()
        # Sigma^(1/2) = L^-T (upper triangular), so that w~ = wbar + L^-T z.
        self.sample_factor = (eye * np.sqrt(settings.prior_var)).contiguous()
        self._thompson_gens = member_generators(seeds, _STREAM_THOMPSON)
        self._z = torch.zeros(self.n_members, self._Z_BLOCK, self.n_actions, self.dim, 1)
        self._z_used = np.full(self.n_members, self._Z_BLOCK, dtype=np.int64)
        self.sample = torch.zeros(r, a, d)
        self.n_updates = 0
        self.n_posterior_updates = 0
        self.resample(range(self.n_members))

    # ------------------------------------------------------------------ features and values
    def _features(self, net: FeatureNet, obs: torch.Tensor) -> torch.Tensor:
        """``[phi(x), 1]``: (R, B, d + 1)."""
        if net.conv is None:
            # The MLP's layers called directly: nn.Module dispatch costs more than the
            # arithmetic of a 64-64 network on one observation.
            phi = obs
            for layer in net.mlp.layers:
                phi = torch.relu(torch.baddbmm(layer.bias, phi, layer.weight))
        else:
            phi = net(obs)
        return torch.cat([phi, phi.new_ones(*phi.shape[:-1], 1)], dim=-1)

    @staticmethod
    def _q(features: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
        """(R, B, d) x (R, A, d) -> (R, B, A)."""
        return torch.bmm(features, weights.transpose(1, 2))

    def to_tensor(self, obs: np.ndarray) -> torch.Tensor:
        x = torch.from_numpy(np.ascontiguousarray(obs))
        if x.dtype == torch.uint8:
            x = x.float().div_(255.0)
        return x.float()

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Greedy actions under the current Thompson samples.

        Parameters
        ----------
        obs : ndarray, shape (R, *obs_shape)

        Returns
        -------
        actions : ndarray of int64, shape (R,)
        """
        if self.online.conv is None and obs.dtype == np.float32:
            # numpy on one observation per member: a tenth of torch's per-call cost.
            h = obs.reshape(self.n_members, 1, -1)
            for layer in self.online.mlp.layers:
                h = np.maximum(h @ layer.weight.detach().numpy() + layer.bias.detach().numpy(), 0.0)
            w = self.sample.numpy()
            q = h @ w[:, :, :-1].transpose(0, 2, 1) + w[:, None, :, -1]
            return q[:, 0].argmax(axis=1)
        x = self.to_tensor(obs).unsqueeze(1)
        q = self._q(self._features(self.online, x), self.sample)
        return q[:, 0].argmax(dim=1).numpy()

    @torch.no_grad()
    def q_values(self, obs: np.ndarray, which: str = "mean") -> np.ndarray:
        """Q values (R, B, A) of observations (R, B, *obs_shape) under the posterior
        ``"mean"`` or the current Thompson ``"sample"``."""
        weights = self.mean if which == "mean" else self.sample
        return self._q(self._features(self.online, self.to_tensor(obs)), weights).numpy()

    # ------------------------------------------------------------------ Thompson sampling
    _Z_BLOCK = 256
    """Thompson noise is drawn from each member's generator this many samples at a time."""

    def _noise(self, members: list[int]) -> torch.Tensor:
        """Standard normal draws (len(members), A, d, 1), each member from its own stream
        (pre-drawn in blocks of :attr:`_Z_BLOCK` per member, consumed in order)."""
        used = self._z_used
        if members == list(range(self.n_members)) and (used == used[0]).all():
            # Every member at the same point of its block (the lockstep's usual case).
            k = int(used[0])
            if k >= self._Z_BLOCK:
                for m in range(self.n_members):
                    self._z[m] = torch.randn(
                        self._Z_BLOCK,
                        self.n_actions,
                        self.dim,
                        1,
                        generator=self._thompson_gens[m],
                    )
                used[:] = k = 0
            used += 1
            return self._z[:, k]
        rows = np.asarray(members, dtype=np.int64)
        for m in rows[self._z_used[rows] >= self._Z_BLOCK]:
            self._z[m] = torch.randn(
                self._Z_BLOCK, self.n_actions, self.dim, 1, generator=self._thompson_gens[m]
            )
            self._z_used[m] = 0
        z = self._z[torch.from_numpy(rows), torch.from_numpy(self._z_used[rows])]
        self._z_used[rows] += 1
        return z

    @torch.no_grad()
    def resample(self, members: Sequence[int] | range) -> None:
        """Draw new head weights ``w~_a ~ N(wbar_a, Sigma_a)`` for ``members``, every action
        from its own posterior: ``w~ = wbar + L^-T z``, ``Lambda_a = L L^T``, z ~ N(0, I)
        from the member's own generator."""
        members = list(members)
        if not members:
            return
        z = self._noise(members).numpy()  # (M, A, d, 1)
        # In numpy, in place (the tensors share memory with these arrays): a few small
        # matrix-vector products cost less there than torch's dispatch.
        factor, mean, sample = (
            self.sample_factor.numpy(),
            self.mean.numpy(),
            self.sample.numpy(),
        )
        if len(members) == self.n_members and members == list(range(self.n_members)):
            np.add(mean, np.matmul(factor, z)[..., 0], out=sample)
            return
        rows = np.asarray(members, dtype=np.int64)
        sample[rows] = mean[rows] + np.matmul(factor[rows], z)[..., 0]

    @torch.no_grad()
    def keep_members(self, keep: Sequence[int]) -> None:
        """Drop every member not in ``keep`` (finished runs), keeping the others exactly as
        they are: weights, target, Adam state, posteriors, samples and random streams."""
        old = self.n_members
        idx = torch.as_tensor(list(keep), dtype=torch.long)
        opt = self.optimizer
        m = select_member_tensors(opt.exp_avg, old, idx)
        v = select_member_tensors(opt.exp_avg_sq, old, idx)
        select_members_(self.online, old, idx)
        select_members_(self.target, old, idx)
        self.optimizer = Adam(self.online.parameters(), lr=opt.lr, betas=opt.betas, eps=opt.eps)
        self.optimizer.exp_avg, self.optimizer.exp_avg_sq = m, v
        self.optimizer.steps = [t.clone() for t in opt.steps]
        for name in ("mean", "precision_chol", "sample_factor", "sample"):
            setattr(self, name, getattr(self, name)[idx].contiguous())
        if hasattr(self, "_gram"):
            self._phi = self._phi[idx].contiguous()
            self._phi_next = self._phi_next[idx].contiguous()
            self._gram = self._gram[idx].contiguous()
            self._slot_action = self._slot_action[idx.numpy()]
            self._seen = self._seen[idx.numpy()]
        self._thompson_gens = [self._thompson_gens[i] for i in keep]
        self._z = self._z[idx].contiguous()
        self._z_used = self._z_used[idx.numpy()].copy()
        self.n_members = len(idx)

    def covariance(self, member: int, action: int) -> torch.Tensor:
        """Posterior covariance ``Sigma_a`` of one member and action, shape (d + 1, d + 1)."""
        return torch.cholesky_inverse(self.precision_chol[member, action])

    # ------------------------------------------------------------------ learning
    def _targets(
        self, batch: dict[str, torch.Tensor], online_next: torch.Tensor | None = None
    ) -> torch.Tensor:
        """``y = r + gamma (1 - terminated) wbar_{a*} . phi_target(x')`` (R, B); ``a*`` from the
        Thompson sample on the online features (Double DQN), or from the target itself."""
        feat_target = self._features(self.target, batch["next_obs"])
        q_target = self._q(feat_target, self.mean)
        if self.settings.double_q:
            if online_next is None:
                online_next = self._features(self.online, batch["next_obs"])
            a_star = self._q(online_next, self.sample).argmax(dim=2)
        else:
            a_star = q_target.argmax(dim=2)
        q_next = q_target.gather(2, a_star.unsqueeze(2)).squeeze(2)
        return batch["rewards"] + self.settings.gamma * (1.0 - batch["terminated"]) * q_next

    def _to_torch(self, batch: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
        out = {}
        for key, value in batch.items():
            if key in ("obs", "next_obs"):
                out[key] = self.to_tensor(value)
            else:
                out[key] = torch.from_numpy(np.ascontiguousarray(value))
        return out

    def train_step(self, batch: dict[str, np.ndarray], active: np.ndarray | None = None) -> float:
        """One gradient step of every member on its own minibatch.

        Parameters
        ----------
        batch : dict of ndarray
            From :meth:`rl.buffers.BatchedReplayBuffer.sample`.
        active : ndarray of bool, shape (R,), optional
            Members whose loss counts (finished runs are left as they are).

        Returns
        -------
        loss : float
            Mean TD loss over the active members.
        """
        b = self._to_torch(batch)
        weight = None if active is None else torch.from_numpy(active.astype(np.float32))
        if self.online.conv is None:
            loss = self._mlp_gradients(b, weight)
        else:
            loss = self._autograd_gradients(b, weight)
        if self.settings.max_grad_norm is not None:
            clip_grad_norm_per_member(
                list(self.online.parameters()), self.n_members, self.settings.max_grad_norm
            )
        self.optimizer.step()
        self.n_updates += 1
        n_active = self.n_members if active is None else max(int(active.sum()), 1)
        return float(loss) / n_active

    def _td_loss(
        self, q: torch.Tensor, y: torch.Tensor, weight: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Summed per-member mean TD loss and its gradient with respect to ``q`` (R, B)."""
        diff = q - y
        n_batch = q.shape[1]
        if self.settings.huber:
            # smooth_l1_loss (beta 1): 0.5 d^2 for |d| < 1, |d| - 0.5 beyond.
            abs_diff = diff.abs()
            per = torch.where(abs_diff < 1.0, 0.5 * diff * diff, abs_diff - 0.5)
            grad = diff.clamp(-1.0, 1.0)
        else:
            per = diff * diff
            grad = 2.0 * diff
        per_member = per.mean(dim=1)
        grad = grad / n_batch
        if weight is not None:
            per_member = per_member * weight
            grad = grad * weight[:, None]
        return per_member.sum(), grad

    @torch.no_grad()
    def _mlp_gradients(self, b: dict[str, torch.Tensor], weight: torch.Tensor | None) -> float:
        """The TD loss's gradients of the feature MLP, by hand (the autograd graph of a
        64-64 network costs more than its arithmetic); equal to
        :meth:`_autograd_gradients` up to rounding (tested). Returns the loss."""
        n_batch = b["obs"].shape[1]
        layers = list(self.online.mlp.layers)
        # One online forward on [x, x'] (x' only selects a* and gets no gradient).
        acts = [torch.cat([b["obs"], b["next_obs"]], dim=1)]
        for layer in layers:
            acts.append(torch.relu(torch.baddbmm(layer.bias, acts[-1], layer.weight)))
        phi = acts[-1]
        feat_both = torch.cat([phi, phi.new_ones(*phi.shape[:-1], 1)], dim=-1)
        feat, feat_next = feat_both[:, :n_batch], feat_both[:, n_batch:]
        y = self._targets(b, feat_next)
        w_a = torch.gather(
            self.mean, 1, b["actions"].unsqueeze(2).expand(-1, -1, self.dim)
        )  # (R, B, d + 1): the posterior mean of each sample's action
        q = (feat * w_a).sum(dim=2)
        loss, dq = self._td_loss(q, y, weight)
        delta = dq.unsqueeze(2) * w_a[..., :-1]  # dL/dphi, (R, B, d)
        for i in range(len(layers) - 1, -1, -1):
            delta = delta * (acts[i + 1][:, :n_batch] > 0)
            layers[i].weight.grad = torch.bmm(acts[i][:, :n_batch].transpose(1, 2), delta)
            layers[i].bias.grad = delta.sum(dim=1, keepdim=True)
            if i:
                delta = torch.bmm(delta, layers[i].weight.transpose(1, 2))
        return float(loss)

    def _autograd_gradients(self, b: dict[str, torch.Tensor], weight: torch.Tensor | None) -> float:
        """The TD loss's gradients through autograd (any feature network). Returns the loss."""
        n_batch = b["obs"].shape[1]
        feat_both = self._features(self.online, torch.cat([b["obs"], b["next_obs"]], dim=1))
        feat, feat_next = feat_both[:, :n_batch], feat_both[:, n_batch:].detach()
        with torch.no_grad():
            y = self._targets(b, feat_next)
        q = self._q(feat, self.mean).gather(2, b["actions"].unsqueeze(2)).squeeze(2)
        if self.settings.huber:
            per = torch.nn.functional.smooth_l1_loss(q, y, reduction="none")
        else:
            per = (q - y).pow(2)
        per_member = per.mean(dim=1)
        if weight is not None:
            per_member = per_member * weight
        loss = per_member.sum()
        self.optimizer.zero_grad()
        loss.backward()
        return float(loss.detach())

    @torch.no_grad()
    def update_target(self) -> None:
        """``theta_target <- theta`` for every member (the cached posterior features of the
        replay buffer become stale and are recomputed at the next posterior update)."""
        for p_t, p in zip(self.target.parameters(), self.online.parameters(), strict=True):
            p_t.copy_(p)
        self._stats_fresh = False

    # ------------------------------------------------------------------ posterior
    def _init_stats(self, buffer: BatchedReplayBuffer) -> None:
        r, cap, d, a = self.n_members, buffer.capacity, self.dim, self.n_actions
        self._phi = torch.zeros(r, cap, d)
        self._phi_next = torch.zeros(r, cap, d)
        self._gram = torch.zeros(r, a, d, d)
        self._slot_action = np.full((r, cap), -1, dtype=np.int64)
        self._seen = np.zeros(r, dtype=np.int64)
        self._stats_fresh = False

    @torch.no_grad()
    def _refresh_stats(self, buffer: BatchedReplayBuffer) -> None:
        """Target features of every stored transition and each action's Gram matrix."""
        n = int(buffer.size.max())
        valid = np.arange(n)[None, :] < buffer.size[:, None]
        self._phi[:, :n] = self._features(self.target, self.to_tensor(buffer.obs[:, :n]))
        self._phi_next[:, :n] = self._features(self.target, self.to_tensor(buffer.next_obs[:, :n]))
        actions = np.where(valid, buffer.actions[:, :n], -1)
        self._slot_action[:, :n] = actions
        # Each action's Gram matrix from its own rows only (a masked product over all rows
        # would cost n_actions times the arithmetic).
        self._gram.zero_()
        for r in range(self.n_members):
            for a in range(self.n_actions):
                rows = torch.from_numpy(np.flatnonzero(actions[r] == a))
                if len(rows):
                    phi_a = self._phi[r].index_select(0, rows)
                    self._gram[r, a] = phi_a.T @ phi_a
        self._seen = buffer.n_added.copy()
        self._stats_fresh = True

    @torch.no_grad()
    def _add_new_transitions(self, buffer: BatchedReplayBuffer) -> None:
        """Fold the transitions stored since the last update into the cached statistics:
        their target features enter their action's Gram matrix, and those of the transitions
        they overwrote in the ring buffer leave theirs."""
        new = np.minimum(buffer.n_added - self._seen, buffer.capacity)
        k = int(new.max())
        if k == 0:
            return
        cap = buffer.capacity
        # slots[m, j]: the j-th newest-but-(k-1-j) slot of member m; padded entries repeat
        # the newest slot and are masked out.
        offsets = np.arange(k)[None, :] - k  # -k .. -1
        slots = (buffer.pos[:, None] + offsets) % cap
        use = np.arange(k)[None, :] >= (k - new)[:, None]
        rows = np.arange(self.n_members)[:, None]
        old_actions = np.where(use, self._slot_action[rows, slots], -1)
        new_actions = np.where(use, buffer.actions[rows, slots], -1)
        slots_t = torch.from_numpy(slots)
        idx = slots_t.unsqueeze(2).expand(-1, -1, self.dim)
        phi_old = torch.gather(self._phi, 1, idx)
        phi_new = self._features(self.target, self.to_tensor(buffer.obs[rows, slots]))
        phi_next_new = self._features(self.target, self.to_tensor(buffer.next_obs[rows, slots]))
        for a in range(self.n_actions):
            m_old = torch.from_numpy((old_actions == a).astype(np.float32)).unsqueeze(2)
            m_new = torch.from_numpy((new_actions == a).astype(np.float32)).unsqueeze(2)
            self._gram[:, a] -= torch.bmm((phi_old * m_old).transpose(1, 2), phi_old)
            self._gram[:, a] += torch.bmm((phi_new * m_new).transpose(1, 2), phi_new)
        use_t = torch.from_numpy(use).unsqueeze(2)
        self._phi.scatter_(1, idx, torch.where(use_t, phi_new, phi_old))
        phi_next_old = torch.gather(self._phi_next, 1, idx)
        self._phi_next.scatter_(1, idx, torch.where(use_t, phi_next_new, phi_next_old))
        self._slot_action[rows, slots] = np.where(use, new_actions, self._slot_action[rows, slots])
        self._seen = buffer.n_added.copy()

    @torch.no_grad()
    def update_posterior(self, buffer: BatchedReplayBuffer) -> None:
        """Recompute every action's posterior from all transitions in ``buffer``.

        Features are the target network's, cached between target updates (the Gram
        matrices are then updated with the new transitions only, which is exact). The
        regression targets are ``y = r + gamma (1 - terminated) max_a wbar_a . phi_target(x')``
        with the current means: the target network's own DQN target, computable from the
        cached features.
        """
        s = self.settings
        if not hasattr(self, "_gram"):
            self._init_stats(buffer)
        if self._stats_fresh:
            self._add_new_transitions(buffer)
        else:
            self._refresh_stats(buffer)
        n = int(buffer.size.max())
        if n == 0:
            return
        phi = self._phi[:, :n]
        q_next = self._q(self._phi_next[:, :n], self.mean).max(dim=2).values  # (R, N)
        rewards = torch.from_numpy(np.ascontiguousarray(buffer.rewards_now(n)))
        done = torch.from_numpy(buffer.terminated[:, :n])
        y = rewards + s.gamma * (1.0 - done) * q_next
        # rhs[r, a] = sum of phi * y over member r's transitions with action a (empty slots
        # have action -1 and no weight): one (A, N) x (N, d) product per member.
        slot_action = torch.from_numpy(self._slot_action[:, :n])
        by_action = (slot_action.unsqueeze(1) == torch.arange(self.n_actions)[None, :, None]).to(
            y.dtype
        )  # (R, A, N)
        rhs = torch.bmm(by_action * y.unsqueeze(1), phi) / s.noise_var  # (R, A, d)
        eye = torch.eye(self.dim)
        precision = self._gram / s.noise_var + eye / s.prior_var
        chol, info = torch.linalg.cholesky_ex(precision)
        if bool((info != 0).any()):
            # Round-off in the incremental Gram: recompute it exactly and retry once.
            self._refresh_stats(buffer)
            precision = self._gram / s.noise_var + eye / s.prior_var
            chol = torch.linalg.cholesky(precision)
        self.precision_chol = chol
        self.mean = torch.cholesky_solve(rhs.unsqueeze(3), chol)[..., 0]
        inv_l = torch.linalg.solve_triangular(chol, eye.expand_as(chol), upper=False)
        self.sample_factor = inv_l.transpose(-1, -2).contiguous()
        self.n_posterior_updates += 1
