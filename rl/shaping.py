"""From feedback to reward: full access, robust reward shaping (Algorithm 2) and baselines.

Every method is a :class:`Shaper` that turns the environment reward of one transition into
the reward the agent stores: ``reward(sap, r_env, terminated, episode) -> float``.

**Full access** (:class:`FullAccessShaper`): every visited SAP is a query; a decoded ErrP
subtracts ``full_access_penalty`` from the environment reward.

**Robust reward shaping** (:class:`RewardModelShaper` with :func:`fit_robust`, the paper's
Algorithm 2), before the agent learns:

1. MCTS (``c = 0.5``, :mod:`games.mcts`) generates K complete trajectories; the observer
   labels every SAP on them (:func:`labelled_trajectories`; these are all the queries).
2. ``Q_h`` is fitted as a soft-Q policy, ``pi_h(a|s) = exp((Q_h(s,a) - V_h(s)) / alpha)``,
   ``V_h(s) = alpha log sum_a exp(Q_h(s,a) / alpha)``, by **maximum likelihood** of the
   labels: a positive (ErrP = 0) pair has likelihood ``pi_h(a|s)``, a negative one
   ``1 - pi_h(a|s)``. The paper prints J1 as the sum of these likelihoods without logs; we
   maximise the sum of their **logarithms** (the likelihood proper, the maximum-entropy IRL
   objective the paper cites), computed stably:
   ``log(1 - pi(a|s)) = logsumexp_{b != a} Q(s,b)/alpha - logsumexp_b Q(s,b)/alpha``.
3. The baseline ``t(s)`` minimises the L1 Bellman residual (J2)
   ``|Q_h(s,a) + t(s) - gamma max_a' [Q_h(s',a') + t(s')]|`` over the labelled transitions D
   plus reward-free transitions D_R of a uniformly random policy (``Q_h`` fixed; no
   bootstrap term after a terminal transition).
4. The agent receives ``r_e + beta(e) r_a`` with
   ``r_a(s,a,s') = Q_h(s,a) + t(s) - gamma max_a' [Q_h(s',a') + t(s')]`` and
   ``beta(e) = 3 exp(-e / 80)``, e the episode index (from 0).

``Q_h`` and ``t`` are MLPs with two 64-unit ReLU layers on the one-hot symbolic state.
Ablations: **no-baseline** (``t = 0``), **no-beta** (``beta = 1``). Beyond the paper, J1 can
assume a share epsilon of the labels flipped (``label_noise``, :func:`soft_q_log_likelihood`).

**Advantage** (:meth:`RobustModel.advantage_reward`, beyond the paper, the pre-registered
primary variant :data:`rl.settings.PRIMARY_METHOD`): the same ``Q_h``, and
``r_a = Q_h(s,a) - max_a' Q_h(s,a')``, in which ``t`` cancels (so J2 is not fitted).

**Simple** (:func:`fit_simple` -> :class:`SimpleModel`, FRESH, Xiao et al. 2020): a 64-64 MLP trunk with 5 bootstrap
heads, each a logistic classifier of ``P(ErrP | s, a)`` trained (binary cross-entropy) on
its own bootstrap resample of the same labelled pairs. The auxiliary reward is
``r_s = c mean_k (1 - 2 P_k(ErrP | s, a))`` (``c = simple_reward_scale``) where every head
agrees on the sign (FRESH's confidence gate), else 0; the agent receives
``r_e + beta(e) r_s`` with the same beta.
"""

from __future__ import annotations

import logging
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from games.sap import SAP
from rl.envs import make_symbolic_env, one_hot_states
from rl.feedback import FeedbackSource
from rl.labels import LabelledTrajectories
from rl.networks import Adam, BatchedMLP, member_generators
from rl.settings import Settings, ShapingSettings

logger = logging.getLogger(__name__)

_STREAM_QH = 11
_STREAM_T = 12
_STREAM_SIMPLE = 13


def beta(episode: int, settings: ShapingSettings) -> float:
    """``beta(e) = a exp(-e / b)`` (the paper: a = 3, b = 80)."""
    return settings.beta_scale * math.exp(-episode / settings.beta_decay)


# --------------------------------------------------------------------------- shapers
class Shaper(ABC):
    """Turns the environment reward of one transition into the agent's reward."""

    feedback: FeedbackSource | None = None
    queries_before_training: int = 0
    needs_sap: bool = True
    """False when :meth:`reward` ignores the transition (the trainer then builds no SAP)."""
    info: dict[str, Any]

    def __init__(self) -> None:
        self.info = {}

    @property
    def n_queries(self) -> int:
        """Every label asked of the observer by this run (before and during training)."""
        return 0 if self.feedback is None else self.feedback.n_queries

    @abstractmethod
    def reward(self, sap: SAP, r_env: float, terminated: bool, episode: int) -> float: ...

    def reward_parts(
        self, sap: SAP, r_env: float, terminated: bool, episode: int
    ) -> tuple[float, float]:
        """What the replay stores for one transition: ``(reward, aux)``; the learner reads
        ``reward + replay_weight(e_now) * aux``. Shapers that weigh nothing at replay time
        store their whole reward and ``aux = 0``."""
        return self.reward(sap, r_env, terminated, episode), 0.0

    def replay_weight(self, episode: int) -> float:
        """Weight of the stored ``aux`` at the learner's episode ``episode`` (0: none)."""
        return 0.0


class NoShaping(Shaper):
    """The environment reward as it is (no feedback)."""

    needs_sap = False

    def reward(self, sap: SAP, r_env: float, terminated: bool, episode: int) -> float:
        return r_env


class FullAccessShaper(Shaper):
    """Query every visited SAP; ``r_env - penalty`` when the decoded label is an ErrP.

    ``replace_with`` (the authors' protocol): an ErrP *replaces* the reward by this value
    (their -0.75), and only steps that do not end the episode are shown and queried, as in
    their script (the ErrP check sits in the "game not over" branch)."""

    def __init__(
        self,
        feedback: FeedbackSource,
        penalty: float,
        replace_with: float | None = None,
        label_terminal: bool = False,
    ) -> None:
        super().__init__()
        self.feedback = feedback
        self.penalty = float(penalty)
        self.replace_with = replace_with
        self.label_terminal = label_terminal
        self.n_errp = 0

    def reward(self, sap: SAP, r_env: float, terminated: bool, episode: int) -> float:
        if self.replace_with is not None and terminated and not self.label_terminal:
            return r_env
        errp = int(self.feedback.label([sap])[0])  # type: ignore[union-attr]
        self.n_errp += errp
        if self.replace_with is not None:
            return self.replace_with if errp else r_env
        return r_env - self.penalty * errp


class RewardModelShaper(Shaper):
    """``r_env + beta(e) * aux(s, a, s', terminated)`` with a fitted auxiliary reward.

    Parameters
    ----------
    aux : callable
        ``aux(states, actions, next_states, terminated) -> ndarray (N,)`` on symbolic states.
    settings : ShapingSettings
    use_beta : bool
        False: ``beta = 1`` (the no-beta ablation).
    feedback : FeedbackSource
        The source that labelled the trajectories (for the query count).
    """

    def __init__(
        self,
        aux: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray],
        settings: ShapingSettings,
        use_beta: bool,
        feedback: FeedbackSource,
    ) -> None:
        super().__init__()
        self.aux = aux
        self.settings = settings
        self.use_beta = use_beta
        self.feedback = feedback
        self.queries_before_training = feedback.n_queries
        self._cache: dict[tuple, float] = {}
        self.n_steps = 0
        self.n_positive = 0
        self.aux_sum = 0.0

    def aux_reward(self, sap: SAP, terminated: bool) -> float:
        key = (sap.state, sap.action, sap.next_state, bool(terminated))
        value = self._cache.get(key)
        if value is None:
            value = float(
                self.aux(
                    np.asarray([sap.state]),
                    np.asarray([sap.action]),
                    np.asarray([sap.next_state]),
                    np.asarray([float(terminated)]),
                )[0]
            )
            self._cache[key] = value
        return value

    def reward(self, sap: SAP, r_env: float, terminated: bool, episode: int) -> float:
        weight = beta(episode, self.settings) if self.use_beta else 1.0
        aux = self._counted_aux(sap, terminated)
        return r_env + weight * aux

    def _counted_aux(self, sap: SAP, terminated: bool) -> float:
        aux = self.aux_reward(sap, terminated)
        self.n_steps += 1
        self.n_positive += aux > 0
        self.aux_sum += aux
        return aux

    @property
    def beta_at_replay(self) -> bool:
        """beta(e) weighs r_a when it is read from the replay, not when it is stored."""
        return self.use_beta and self.settings.beta_at == "replay"

    def reward_parts(
        self, sap: SAP, r_env: float, terminated: bool, episode: int
    ) -> tuple[float, float]:
        if not self.beta_at_replay:
            return self.reward(sap, r_env, terminated, episode), 0.0
        return r_env, self._counted_aux(sap, terminated)

    def replay_weight(self, episode: int) -> float:
        return beta(episode, self.settings) if self.beta_at_replay else 0.0

    def diagnostics(self) -> dict[str, float]:
        """Mean auxiliary reward over the steps taken and the share of steps where it was
        positive (a share near 1 means the agent is paid for simply moving around)."""
        n = max(self.n_steps, 1)
        return {
            "aux_reward_mean": self.aux_sum / n,
            "aux_reward_positive_share": self.n_positive / n,
        }


def random_transitions(
    settings: Settings, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """D_R: ``n`` reward-free transitions of a uniformly random policy from the start state.

    Returns
    -------
    states, actions, next_states, terminated : ndarray
        Shapes (n, k), (n,), (n, k), (n,) (terminated as float 0/1).
    """
    env = make_symbolic_env(settings)
    states, actions, next_states, terms = [], [], [], []
    try:
        u = env.unwrapped
        env.reset(seed=int(rng.integers(2**31)))
        n_actions = int(env.action_space.n)
        while len(actions) < n:
            state = u.symbolic_state()
            action = int(rng.integers(n_actions))
            _, _, terminated, truncated, _ = env.step(action)
            states.append(state)
            actions.append(action)
            next_states.append(u.symbolic_state())
            terms.append(float(terminated))
            if terminated or truncated:
                env.reset()
    finally:
        env.close()
    return (
        np.asarray(states, dtype=np.int64).reshape(n, -1),
        np.asarray(actions, dtype=np.int64),
        np.asarray(next_states, dtype=np.int64).reshape(n, -1),
        np.asarray(terms, dtype=np.float32),
    )


# --------------------------------------------------------------------------- models
class StateMLP(nn.Module):
    """An MLP on one-hot symbolic states: (N, k) ints -> (N, out)."""

    def __init__(self, nvec: np.ndarray, hidden: Sequence[int], out: int, seed: int, stream: int):
        super().__init__()
        self.nvec = np.asarray(nvec, dtype=np.int64)
        gens = member_generators([seed], stream)
        self.net = BatchedMLP(1, (int(self.nvec.sum()), *hidden, out), gens)

    def encode(self, states: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(one_hot_states(states, self.nvec))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x.unsqueeze(0))[0]


def _fit(
    module: nn.Module, loss_fn: Callable[[], torch.Tensor], settings: ShapingSettings
) -> list[float]:
    """Full-batch Adam for ``settings.epochs`` steps with L2 weight decay on the weight
    matrices (not the biases); returns the losses (without the penalty)."""
    opt = Adam(module.parameters(), lr=settings.learning_rate)
    weights = [p for n, p in module.named_parameters() if n.endswith("weight")]
    losses = []
    for _ in range(settings.epochs):
        loss = loss_fn()
        total = loss
        if settings.weight_decay:
            total = loss + settings.weight_decay * sum((p**2).sum() for p in weights)
        opt.zero_grad()
        total.backward()
        opt.step()
        losses.append(float(loss.detach()))
    return losses


def soft_q_log_likelihood(
    q: torch.Tensor,
    actions: torch.Tensor,
    errp: torch.Tensor,
    alpha: float,
    label_noise: float = 0.0,
) -> torch.Tensor:
    """Per-pair log-likelihood of the labels under the soft-Q policy ``softmax(q / alpha)``.

    Parameters
    ----------
    q : Tensor, shape (N, A)
    actions : Tensor of int64, shape (N,)
    errp : Tensor of float, shape (N,)
        1 = ErrP (negative sample), 0 = positive.
    alpha : float
    label_noise : float
        epsilon, the share of labels assumed flipped (:attr:`ShapingSettings.label_noise`);
        0, the paper's likelihood.

    Returns
    -------
    ll : Tensor, shape (N,)
        ``(1 - errp) log P(positive) + errp log P(ErrP)`` with ``P(positive) = pi(a|s)`` for
        epsilon = 0 and ``(1 - epsilon) pi(a|s) + epsilon (1 - pi(a|s))`` otherwise.
    """
    logits = q / alpha
    log_z = torch.logsumexp(logits, dim=1)
    chosen = logits.gather(1, actions[:, None])[:, 0]
    log_pi = chosen - log_z
    others = logits.scatter(1, actions[:, None], float("-inf"))
    log_not_pi = torch.logsumexp(others, dim=1) - log_z
    if label_noise:
        # Mixtures in log space: log((1 - e) x + e y) = logaddexp(log(1 - e) + log x, log e + log y).
        keep, flip = math.log1p(-label_noise), math.log(label_noise)
        log_pi, log_not_pi = (
            torch.logaddexp(keep + log_pi, flip + log_not_pi),
            torch.logaddexp(keep + log_not_pi, flip + log_pi),
        )
    return (1.0 - errp) * log_pi + errp * log_not_pi


def j1_terms(log_likelihood: torch.Tensor, j1: str) -> torch.Tensor:
    """Per-pair terms of J1 (maximised, weighted by the pairs' counts) from the per-pair
    log-likelihoods: ``log l`` (``"log_likelihood"``) or ``l`` itself (``"likelihood_sum"``,
    the J1 the paper prints, :attr:`rl.settings.ShapingSettings.j1`)."""
    if j1 == "log_likelihood":
        return log_likelihood
    if j1 == "likelihood_sum":
        return torch.exp(log_likelihood)
    raise ValueError(f"j1 must be 'log_likelihood' or 'likelihood_sum', got {j1!r}")


@dataclass
class RobustModel:
    """Fitted ``Q_h`` and ``t`` of Algorithm 2 (``t`` is None for no-baseline)."""

    q_h: StateMLP
    t: StateMLP | None
    gamma: float
    info: dict[str, Any]
    t_offset: float = 0.0
    """Added to ``t`` everywhere (the anchored baseline's level, see :func:`fit_robust`)."""

    @torch.no_grad()
    def advantage_reward(
        self,
        states: np.ndarray,
        actions: np.ndarray,
        next_states: np.ndarray,
        terminated: np.ndarray,
    ) -> np.ndarray:
        """The advantage-only ``r_a = Q_B(s,a) - max_a' Q_B(s,a') = Q_h(s,a) - max_a' Q_h(s,a')``
        (``t(s)`` cancels), shape (N,); <= 0, and 0 exactly for the action the model of the
        labels prefers. For a fixed beta the same optimal policy as the paper's r_a: it is the
        paper's r_a minus the potential difference ``V_B(s) - gamma V_B(s')``."""
        q = self.q_h(self.q_h.encode(states))
        a = torch.from_numpy(np.asarray(actions, dtype=np.int64))[:, None]
        return (q.gather(1, a)[:, 0] - q.max(dim=1).values).numpy()

    @torch.no_grad()
    def q_b(self, states: np.ndarray) -> torch.Tensor:
        """``Q_B(s, .) = Q_h(s, .) + t(s)``, shape (N, A)."""
        x = self.q_h.encode(states)
        q = self.q_h(x)
        if self.t is not None:
            q = q + self.t(x) + self.t_offset
        return q

    @torch.no_grad()
    def aux_reward(
        self,
        states: np.ndarray,
        actions: np.ndarray,
        next_states: np.ndarray,
        terminated: np.ndarray,
    ) -> np.ndarray:
        """``r_a = Q_B(s,a) - gamma (1 - terminated) max_a' Q_B(s',a')``, shape (N,)."""
        q = self.q_b(states).gather(
            1, torch.from_numpy(np.asarray(actions, dtype=np.int64))[:, None]
        )
        q_next = self.q_b(next_states).max(dim=1).values
        done = torch.from_numpy(np.asarray(terminated, dtype=np.float32))
        return (q[:, 0] - self.gamma * (1.0 - done) * q_next).numpy()


def terminal_states(settings: Settings) -> frozenset[tuple[int, ...]]:
    """Symbolic states whose arrival ends an episode: the maze's target; none in catch and
    wobble (a won round there does not end the episode)."""
    if settings.game != "maze":
        return frozenset()
    env = make_symbolic_env(settings)
    try:
        return frozenset({tuple(int(v) for v in env.unwrapped.target)})
    finally:
        env.close()


def _transitions(
    data: LabelledTrajectories, terminal: frozenset[tuple[int, ...]] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The labelled pairs as arrays (states, actions, next states, terminated, errp).

    A pair is terminal when its next state is in ``terminal`` (default: the target of the
    paper's maze for maze pairs). Not "the last pair of a trajectory": a stored session's
    episode can end by the step limit or be cut short, and bootstrapping must go on there.
    """
    if terminal is None:
        from games.maze import TARGET

        terminal = frozenset({TARGET})
    saps, labels = data.flat()
    states = np.asarray([s.state for s in saps], dtype=np.int64)
    actions = np.asarray([s.action for s in saps], dtype=np.int64)
    next_states = np.asarray([s.next_state for s in saps], dtype=np.int64)
    terminated = np.asarray(
        [float(s.game == "maze" and s.next_state in terminal) for s in saps], dtype=np.float32
    )
    return states, actions, next_states, terminated, labels.astype(np.float32)


def _distinct(*columns: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distinct rows of the columns side by side (each column (N,) or (N, k)).

    Returns
    -------
    first : ndarray of int64, shape (U,)
        Index of each distinct row's first occurrence (in the rows' sorted order).
    inverse : ndarray of int64, shape (N,)
        Which distinct row each row is.
    counts : ndarray of int64, shape (U,)
    """
    n = len(columns[0])
    table = np.concatenate(
        [np.asarray(c, dtype=np.float64).reshape(n, -1) for c in columns], axis=1
    )
    _, first, inverse, counts = np.unique(
        table, axis=0, return_index=True, return_inverse=True, return_counts=True
    )
    return first, inverse.reshape(-1), counts


def fit_robust(
    data: LabelledTrajectories,
    d_r: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    nvec: np.ndarray,
    n_actions: int,
    settings: ShapingSettings,
    gamma: float,
    seed: int,
    use_baseline: bool = True,
    terminal: frozenset[tuple[int, ...]] | None = None,
) -> RobustModel:
    """Algorithm 2, lines 3-5: ``Q_h`` by maximum likelihood, then ``t`` by the L1 residual.

    Parameters
    ----------
    data : LabelledTrajectories
    d_r : tuple of ndarray
        Reward-free transitions (:func:`random_transitions`).
    nvec : ndarray
        Sizes of the symbolic state components.
    n_actions : int
    settings : ShapingSettings
    gamma : float
        The agent's discount (the r_a and J2 formula use it).
    seed : int
        Initial weights of ``Q_h`` and ``t``.
    use_baseline : bool
        False: ``t = 0`` (the no-baseline ablation; J2 is not optimised).
    terminal : frozenset of tuple, optional
        Symbolic states that end an episode (:func:`terminal_states`; default: the paper's
        maze target).
    """
    states, actions, next_states, terminated, errp = _transitions(data, terminal)
    q_h = StateMLP(nvec, settings.hidden, n_actions, seed, _STREAM_QH)
    # J1 and J2 are means over pairs; equal pairs are summed once with their count (the same
    # objectives, a small fraction of the arithmetic: a maze has ~150 distinct transitions).
    first, _, counts = _distinct(states, actions, errp)
    x = q_h.encode(states[first])
    a = torch.from_numpy(actions[first])
    y = torch.from_numpy(errp[first])
    w1 = torch.from_numpy((counts / counts.sum()).astype(np.float32))

    def j1() -> torch.Tensor:
        ll = soft_q_log_likelihood(q_h(x), a, y, settings.alpha, settings.label_noise)
        return -(w1 * j1_terms(ll, settings.j1)).sum()

    j1_losses = _fit(q_h, j1, settings)
    for p in q_h.parameters():
        p.requires_grad_(False)
    info: dict[str, Any] = {"j1_nll": j1_losses[-1], "n_labelled": len(actions)}
    t_model = None
    if use_baseline:
        s_all = np.concatenate([states, d_r[0]])
        a_np = np.concatenate([actions, d_r[1]])
        ns_all = np.concatenate([next_states, d_r[2]])
        done_np = np.concatenate([terminated, d_r[3]]).astype(np.float32)
        if settings.baseline_fit == "anchored":
            # A self-loop (a wall bump, s' = s) asks (1 - gamma)(V_h + t) = -A_h of the
            # residual, which drives t to ~|A_h| / (1 - gamma): fit J2 on moves only.
            moves = np.any(s_all != ns_all, axis=1)
            s_all, a_np, ns_all, done_np = s_all[moves], a_np[moves], ns_all[moves], done_np[moves]
        first, _, counts = _distinct(s_all, a_np, ns_all, done_np)
        a_all = torch.from_numpy(a_np[first])
        done_all = torch.from_numpy(done_np[first])
        w2 = torch.from_numpy((counts / counts.sum()).astype(np.float32))
        t_model = StateMLP(nvec, settings.hidden, 1, seed, _STREAM_T)
        xs, xn = t_model.encode(s_all[first]), t_model.encode(ns_all[first])
        with torch.no_grad():
            qs = q_h(xs).gather(1, a_all[:, None])[:, 0]
            qn = q_h(xn)

        def j2() -> torch.Tensor:
            ts = t_model(xs)[:, 0]
            tn = t_model(xn)
            target = (qn + tn).max(dim=1).values
            return (w2 * (qs + ts - gamma * (1.0 - done_all) * target).abs()).sum()

        j2_losses = _fit(t_model, j2, settings)
        for p in t_model.parameters():
            p.requires_grad_(False)
        info["j2_l1"] = j2_losses[-1]
        info["n_random"] = int(len(d_r[1]))
    model = RobustModel(q_h, t_model, gamma, info)
    if t_model is not None and settings.baseline_fit == "anchored":
        # The level of t is free in J2's optimum only up to the residuals; anchor it so the
        # potential -V_B is 0 at its best state (max V_B = 0) and 0 at the terminal (no
        # bootstrap there), so it can only pay for progress, not start everything ~V_B low.
        seen = [
            s
            for s in {tuple(r) for r in np.concatenate([states, d_r[0]])}
            if s not in (terminal or ())
        ]
        if seen:
            v_b = model.q_b(np.asarray(seen, dtype=np.int64)).max(dim=1).values
            model.t_offset = -float(v_b.max())
            info["t_offset"] = model.t_offset
    return model


class SimpleModel:
    """The simple (FRESH) baseline: a 64-64 trunk with bootstrap heads of ``P(ErrP|s,a)``."""

    def __init__(self, nvec: np.ndarray, n_actions: int, settings: ShapingSettings, seed: int):
        self.settings = settings
        self.n_actions = n_actions
        self.heads = settings.simple_heads
        self.net = StateMLP(nvec, settings.hidden, n_actions * self.heads, seed, _STREAM_SIMPLE)
        self.info: dict[str, Any] = {}

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        """(N, heads, A) logits of P(ErrP | s, a)."""
        return self.net(x).reshape(-1, self.heads, self.n_actions)

    def fit(self, data: LabelledTrajectories, rng: np.random.Generator) -> SimpleModel:
        states, actions, _, _, errp = _transitions(data)
        n = len(actions)
        # Bootstrap: head k weighs pair i by its count in a resample of size n.
        weights = np.stack(
            [np.bincount(rng.integers(0, n, n), minlength=n) for _ in range(self.heads)], axis=1
        )
        # Equal (state, action, label) pairs are summed once with their summed weights.
        first, inverse, _ = _distinct(states, actions, errp)
        summed = np.zeros((len(first), self.heads))
        np.add.at(summed, inverse, weights)
        u = len(first)
        w = torch.from_numpy(summed.astype(np.float32))  # (U, heads)
        x = self.net.encode(states[first])
        a = torch.from_numpy(actions[first])
        y = torch.from_numpy(errp[first])[:, None].expand(u, self.heads)
        bce = nn.BCEWithLogitsLoss(reduction="none")

        def loss() -> torch.Tensor:
            chosen = self.logits(x).gather(2, a[:, None, None].expand(u, self.heads, 1))[..., 0]
            return (bce(chosen, y) * w).sum() / w.sum()

        losses = _fit(self.net, loss, self.settings)
        for p in self.net.parameters():
            p.requires_grad_(False)
        self.info = {"bce": losses[-1], "n_labelled": n}
        return self

    @torch.no_grad()
    def aux_reward(
        self,
        states: np.ndarray,
        actions: np.ndarray,
        next_states: np.ndarray,
        terminated: np.ndarray,
    ) -> np.ndarray:
        x = self.net.encode(states)
        p = torch.sigmoid(self.logits(x))  # (N, heads, A)
        a = torch.from_numpy(np.asarray(actions, dtype=np.int64))
        p_a = p.gather(2, a[:, None, None].expand(len(a), self.heads, 1))[..., 0]  # (N, heads)
        value = self.settings.simple_reward_scale * (1.0 - 2.0 * p_a).mean(dim=1)
        if self.settings.simple_agreement:
            agree = ((p_a > 0.5).all(dim=1)) | ((p_a < 0.5).all(dim=1))
            value = torch.where(agree, value, torch.zeros_like(value))
        return value.numpy()


def fit_simple(
    data: LabelledTrajectories,
    nvec: np.ndarray,
    n_actions: int,
    settings: ShapingSettings,
    seed: int,
    rng: np.random.Generator,
) -> SimpleModel:
    """The simple (FRESH) baseline fitted on the labels: the counterpart of :func:`fit_robust`
    (same data, sizes and settings in; a model with ``info`` and a reward out).

    Parameters
    ----------
    seed : int
        Initial weights of the trunk and heads.
    rng : numpy.random.Generator
        The bootstrap resamples of the heads.
    """
    return SimpleModel(nvec, n_actions, settings, seed).fit(data, rng)
