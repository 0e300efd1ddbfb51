"""The authors' RL protocol: their BDQN on their 8x8 testbed, as ``rl_errp.py`` trains it.

``rl.experiment.train(settings)`` comes here when ``settings.protocol == "authors"``; the
methods, feedback sources and results are the same as on ErrP Lab's own protocol
(:mod:`rl.experiment`), only the game and the agent differ. Every hyperparameter is theirs
(:class:`rl.settings.AuthorsAgentSettings`). One run, as their ``qtrain`` does it:

1. **Network.** Dense(64)-PReLU-Dense(64)-PReLU-Dense(8)-PReLU gives the features ``phi(s)``
   of the 64-cell canvas; the network's own Q is ``phi(s) @ L`` with ``L`` (8 x 4) drawn once
   from N(0, 1) and never trained. Glorot-uniform weights, zero biases, PReLU slopes 0 (Keras'
   defaults). A target network, copied from the network after every episode.
2. **Episode.** Start on a uniformly random free cell; play until won or lost.
3. **Acting.** ``a = argmax_a phi(s).w_a + (phi(s) C_a phi(s)^T) eps_a`` with the posterior
   mean ``w_a`` and covariance ``C_a`` of action a, ``eps_a ~ N(0, 1)``, and ``eps_a = 1``
   once the win rate exceeds 0.5.
4. **Posterior, every step** once the replay (1000) holds 64 transitions: sample 64 of them;
   for each action a, ``P_a = (1 - 0.95) P_a + sum phi phi^T``, ``y_a = (1 - 0.95) y_a + sum
   phi y`` over the sampled transitions that took a, with ``y = r + 0.95 max_a' Q_target(s',
   a')`` (``r`` alone at game over); ``inv = (P_a / sigma_ep + I / sigma)^-1``, ``w_a = inv y_a
   / sigma_ep``, ``C_a = sigma inv``.
5. **After the episode** (replay >= 64): fit the network 30 epochs, batch 32, Adam 1e-3, MSE
   over the 4 outputs, on ``min(replay, 1000)`` transitions drawn without replacement, with
   targets ``Q_target(s, .)`` except ``r + 0.95 max Q_target(s', .)`` (``r`` at game over) for
   the action taken; then target network = network.
6. **Win rate** = wins of the last 32 episodes, once more than 32 have been played (0 before).
   **Complete** when the last 32 episodes were all won and the greedy policy of the network's
   Q wins from every free cell (their ``completion_check``).

Exactly what changes nothing: the network only changes between episodes, so features and
target values are computed once per episode for the 64 cells (the canvas is a function of
the agent's cell) and looked up per step; a deterministic greedy policy wins from a cell iff
its path reaches the target before repeating a cell (any repeat is a loop it never leaves,
and a path without repeats costs at most 34 x 0.04 of the -32 budget), which is how the
completion check is computed. Runs are batched in numpy, episode by episode: R runs play
their e-th episode side by side and then fit together, each member with its own generator,
so a run's numbers depend only on its own seed: bitwise, whatever the batch's size and
composition and after finished runs are compacted away (the batched kernels compute each
member as alone, and Adam applies the same operations to every member, idle or not;
``tests/rl/test_rl_authors.py``).

Where their code is ambiguous or broken, the choices (``rl/README.md`` says why): each
action's own covariance scales its exploration term (theirs takes action 0's for all;
``exploration_covariance="first_action"`` reproduces that); the completion check plays the
network's Q, as theirs does (``completion_policy``); each seed draws its own last layer and
starts from an empty posterior (their five experiments share one and carry it over).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from games.sap import SAP
from rl.settings import AuthorsAgentSettings, Settings

logger = logging.getLogger(__name__)

ADAM_BETAS = (0.9, 0.999)
ADAM_EPSILON = 1e-7
"""Keras' Adam defaults (``K.epsilon()``)."""


def agent_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """Independent random streams of one run's agent: initial weights, replay sampling and
    fit order, exploration noise (the env, observer and shaping streams are
    :func:`rl.experiment.seed_streams`)."""
    names = ("network", "replay", "exploration")
    return dict(zip(names, np.random.SeedSequence([int(seed), 20211]).spawn(3), strict=True))


# --------------------------------------------------------------------------- network
class PReLUNetwork:
    """``n_members`` copies of their feature network and fixed last layer.

    Float32 (as Keras trains) in torch, whose batched products and in-place updates are what
    make 30 epochs after every episode affordable. The input is a free cell, by its index
    among the ``n_free`` free cells: its canvas is 1 on every free cell, 0 on walls, 0.5 on the
    agent's cell, so the first layer is ``sum_free_rows(W1) + b1 - 0.5 W1[cell]`` (and its
    weight gradient the matching sums), the same numbers as ``canvas @ W1 + b1`` without the
    arithmetic. The wall rows of W1 multiply inputs that are always 0: they never change and
    are not stored (their Glorot limit still counts all 64 inputs, as Keras' does).

    Parameters
    ----------
    n_inputs : int
        Cells of the canvas (64), for the Glorot limit.
    n_free : int
        Free cells (the target included): the inputs that are ever 1.
    n_actions : int
    settings : AuthorsAgentSettings
    rngs : sequence of numpy.random.Generator
        One per member, for its initial weights and last layer.
    """

    def __init__(
        self,
        n_inputs: int,
        n_free: int,
        n_actions: int,
        settings: AuthorsAgentSettings,
        rngs: Sequence[np.random.Generator],
    ) -> None:
        n = len(rngs)
        sizes = (n_inputs, *settings.hidden, settings.n_features)
        fans = list(zip(sizes[:-1], sizes[1:], strict=True))
        self.shapes: list[tuple[int, ...]] = [(n_free, fans[0][1]), *fans[1:]]
        self.n_layers = len(self.shapes)
        layout = [s for s in self.shapes] + [(1, s[1]) for s in self.shapes] * 2
        self._offsets = np.cumsum([0] + [int(np.prod(s)) for s in layout])
        self._layout = layout
        flat = np.zeros((n, int(self._offsets[-1])), np.float32)
        for m, g in enumerate(rngs):
            for i, (fan_in, fan_out) in enumerate(fans):
                limit = np.sqrt(6.0 / (fan_in + fan_out))  # Glorot uniform; biases, slopes 0
                lo, hi = self._offsets[i], self._offsets[i + 1]
                rows = self.shapes[i][0]
                flat[m, lo:hi] = g.uniform(-limit, limit, (fan_in, fan_out))[:rows].reshape(-1)
        self.flat = torch.from_numpy(flat)
        self.last = torch.from_numpy(
            np.stack([g.standard_normal((settings.n_features, n_actions)) for g in rngs]).astype(
                np.float32
            )
        )
        """The fixed random last layer, (R, d, A): their ``E_W_ ~ N(0, 1)``."""
        self.learning_rate = settings.learning_rate
        self._view_cache: dict[int, tuple[torch.Tensor, list[torch.Tensor]]] = {}
        self._eye = torch.eye(n_free)
        self._m = torch.zeros_like(self.flat)
        self._v = torch.zeros_like(self.flat)
        self._t = np.zeros(n)

    def _views(self, flat: torch.Tensor) -> list[torch.Tensor]:
        """Weights, biases and slopes of each layer as views of ``flat`` (cached per tensor:
        building them costs more than a minibatch step)."""
        cached = self._view_cache.get(id(flat))
        if cached is not None and cached[0] is flat:
            return cached[1]
        views = self._make_views(flat)
        if len(self._view_cache) > 4:
            self._view_cache.clear()
        self._view_cache[id(flat)] = (flat, views)
        return views

    def _make_views(self, flat: torch.Tensor) -> list[torch.Tensor]:
        n = flat.shape[0]
        return [
            flat[:, lo:hi].reshape(n, *shape)
            for lo, hi, shape in zip(
                self._offsets[:-1], self._offsets[1:], self._layout, strict=True
            )
        ]

    def keep_members(self, keep: Sequence[int]) -> None:
        """Drop every member not in ``keep`` (the kept ones are unchanged)."""
        index = torch.as_tensor(list(keep), dtype=torch.long)
        self.flat = self.flat[index].contiguous()
        self.last = self.last[index].contiguous()
        self._m = self._m[index].contiguous()
        self._v = self._v[index].contiguous()
        self._t = self._t[list(keep)]

    def copy_weights(self) -> torch.Tensor:
        """A frozen copy of the weights (the target network)."""
        return self.flat.clone()

    def _forward(
        self, cells: torch.Tensor, flat: torch.Tensor
    ) -> tuple[torch.Tensor, list[torch.Tensor], list[torch.Tensor], list[torch.Tensor]]:
        """Features of ``cells`` (R, B) -> (R, B, d), with what the backward pass needs:
        every layer's input, pre-activation and PReLU slope per unit and sample."""
        views = self._views(flat)
        k = self.n_layers
        ws, bs, al = views[:k], views[k : 2 * k], views[2 * k :]
        w1 = ws[0]
        onehot = self._eye[cells]  # (R, B, n_free)
        z = torch.baddbmm(w1.sum(dim=1, keepdim=True).add_(bs[0]), onehot, w1, alpha=-0.5)
        inputs, pre, slopes = [], [], []
        h = z
        for i in range(k):
            if i:
                inputs.append(h)
                z = torch.baddbmm(bs[i], h, ws[i])
            # PReLU: slope 1 where z > 0, alpha elsewhere (sign() is the cheap comparison here)
            positive = z.sign().clamp_(min=0.0)
            slope = torch.addcmul(al[i], 1.0 - al[i], positive)
            pre.append(z)
            slopes.append(slope)
            h = z * slope
        inputs.insert(0, onehot)
        return h, inputs, pre, slopes

    def features_of_cells(self, flat: torch.Tensor | None = None) -> np.ndarray:
        """``phi`` of every free cell, (R, n_free, d), with the current weights or ``flat``."""
        cells = torch.arange(self.shapes[0][0]).expand(self.flat.shape[0], -1)
        with torch.no_grad():
            phi = self._forward(cells, self.flat if flat is None else flat)[0]
        return phi.double().numpy()

    def q_of_cells(self, flat: torch.Tensor | None = None) -> np.ndarray:
        """The network's Q of every free cell, (R, n_free, A)."""
        cells = torch.arange(self.shapes[0][0]).expand(self.flat.shape[0], -1)
        with torch.no_grad():
            phi = self._forward(cells, self.flat if flat is None else flat)[0]
            return torch.bmm(phi, self.last).double().numpy()

    @torch.no_grad()
    def fit_step(
        self, cells: np.ndarray, y: np.ndarray, weight: np.ndarray, active: np.ndarray
    ) -> None:
        """One Adam step on the weighted squared error of ``phi(cell) @ last`` against ``y``.

        Parameters
        ----------
        cells : (R, B) int
        y : (R, B, A)
        weight : (R, B)
            Per-sample weight: ``1 / (n_valid * A)`` for the valid samples of the member's
            minibatch (Keras' MSE: the mean over samples and outputs), 0 for padding.
        active : (R,) bool
            Members that take this step (the others keep weights and Adam state as they are).
        """
        c = torch.from_numpy(cells)
        phi, inputs, pre, slopes = self._forward(c, self.flat)
        q = torch.bmm(phi, self.last)
        w = torch.from_numpy(weight.astype(np.float32))[:, :, None]
        err = (q - torch.from_numpy(y)).mul_(w).mul_(2.0)
        grad_h = torch.bmm(err, self.last.transpose(1, 2))
        ws = self._views(self.flat)[: self.n_layers]
        k = self.n_layers
        g_w: list[torch.Tensor] = [None] * k  # type: ignore[list-item]
        g_b: list[torch.Tensor] = [None] * k  # type: ignore[list-item]
        g_a: list[torch.Tensor] = [None] * k  # type: ignore[list-item]
        for i in range(k - 1, -1, -1):
            g_a[i] = (pre[i].clamp(max=0.0).mul_(grad_h)).sum(dim=1, keepdim=True)
            grad_z = grad_h.mul_(slopes[i])
            g_b[i] = grad_z.sum(dim=1, keepdim=True)
            if i:
                g_w[i] = torch.bmm(inputs[i].transpose(1, 2), grad_z)
                grad_h = torch.bmm(grad_z, ws[i].transpose(1, 2))
            else:
                # canvas = 1 - 0.5 e_cell on the free inputs: dW1 = 1 sum(grad) - 0.5 onehot^T grad
                g_w[0] = torch.baddbmm(g_b[0], inputs[0].transpose(1, 2), grad_z, alpha=-0.5)
        grad = torch.cat([g.reshape(g.shape[0], -1) for g in (*g_w, *g_b, *g_a)], dim=1)
        self._adam(grad, active)

    def _adam(self, grad: torch.Tensor, active: np.ndarray) -> None:
        """Keras' Adam, ``p -= lr_t m / (sqrt(v) + eps)`` with ``lr_t = lr sqrt(1 - b2^t) /
        (1 - b1^t)``, per member with its own step count; inactive members are left as they
        are.

        Every member goes through the same elementwise operations whichever members are
        active (the inactive ones' rows are put back afterwards), so a member's numbers do not
        depend on its batch: a masked update, ``v + mask (1 - b2) (g^2 - v)``, rounds
        differently from ``b2 v + (1 - b2) g^2``, and which of the two a member got used to
        depend on whether some other member was idle in that step."""
        b1, b2 = ADAM_BETAS
        self._t = self._t + active
        t = np.maximum(self._t, 1.0)
        lr_t = self.learning_rate * np.sqrt(1.0 - b2**t) / (1.0 - b1**t)
        idle = np.flatnonzero(~active)
        if len(idle):
            rows = torch.from_numpy(idle)
            saved = self.flat[rows], self._m[rows], self._v[rows]  # copies
        self._m.lerp_(grad, 1.0 - b1)
        self._v.mul_(b2).addcmul_(grad, grad, value=1.0 - b2)
        # p -= m / ((sqrt(v) + eps) / lr_t)
        # (v + 1e-30: sqrt of exact zeros takes a slow path on this CPU; the change is below
        # float32 resolution next to eps = 1e-7.)
        denom = self._v.add(1e-30).sqrt_().add_(ADAM_EPSILON)
        denom.mul_(torch.from_numpy((1.0 / lr_t).astype(np.float32))[:, None])
        self.flat.addcdiv_(self._m, denom, value=-1.0)
        if len(idle):
            self.flat[rows], self._m[rows], self._v[rows] = saved


# --------------------------------------------------------------------------- replay
@dataclass
class _Replay:
    """One run's replay of (cell, action, reward, next cell, game over), first in first out."""

    capacity: int
    cell: np.ndarray = field(init=False)
    action: np.ndarray = field(init=False)
    reward: np.ndarray = field(init=False)
    next_cell: np.ndarray = field(init=False)
    done: np.ndarray = field(init=False)
    size: int = 0
    head: int = 0

    def __post_init__(self) -> None:
        self.cell = np.zeros(self.capacity, np.int64)
        self.action = np.zeros(self.capacity, np.int64)
        self.reward = np.zeros(self.capacity)
        self.aux = np.zeros(self.capacity)  # r_a weighed at replay time (beta_at="replay")
        self.next_cell = np.zeros(self.capacity, np.int64)
        self.done = np.zeros(self.capacity, bool)

    def add(
        self, cell: int, action: int, reward: float, next_cell: int, done: bool, aux: float = 0.0
    ) -> None:
        i = self.head
        self.cell[i], self.action[i], self.reward[i] = cell, action, reward
        self.aux[i] = aux
        self.next_cell[i], self.done[i] = next_cell, done
        self.head = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)


# --------------------------------------------------------------------------- one run
@dataclass
class _Run:
    settings: Settings
    seed: int
    env: Any
    shaper: Any
    result: Any
    replay: _Replay
    replay_rng: np.random.Generator
    explore_rng: np.random.Generator
    wins: list[bool] = field(default_factory=list)
    win_rate: float = 0.0
    episode: int = 0
    done: bool = False
    cell: int = 0
    """The agent's cell, as its index among the free cells (the network's input)."""
    slot_of_cell: np.ndarray | None = None
    ep_return: float = 0.0
    ep_steps: int = 0
    ep_shaping: float = 0.0
    """Sum over the episode's steps of what shaping added to the environment reward."""
    seconds: float = 0.0


def train_runs_authors(
    specs: Sequence[tuple[Settings, int]],
    progress: Callable[[int], None] | None = None,
    feedback: Any = None,
) -> list[Any]:
    """Train runs ``(settings, seed)`` of the authors' protocol together.

    Parameters
    ----------
    specs : sequence of (Settings, int)
        Runs sharing ``Settings.batch_key()`` (the same agent settings).
    progress : callable, optional
        As :func:`rl.experiment.train_runs`: 1 per episode, plus the rest of the budget when
        a run completes early.
    feedback : FeedbackSource, optional
        The observer of a single run (a live rig).

    Returns
    -------
    results : list of rl.experiment.RunResult, in the order of ``specs``
    """
    from rl.envs import make_env
    from rl.methods import make_shaper, seed_streams
    from rl.result import RunResult

    if feedback is not None and len(specs) != 1:
        raise ValueError("an explicit feedback source observes one run, not a batch")
    agent = specs[0][0].authors
    runs: list[_Run] = []
    net_rngs = []
    for settings, seed in specs:
        started = time.perf_counter()
        env = make_env(settings)
        shaper = make_shaper(settings, seed, int(env.action_space.n), feedback)
        result = RunResult(seed=int(seed))
        result.queries_before_training = shaper.n_queries
        result.info = dict(shaper.info)
        streams = agent_streams(seed)
        env.reset(seed=int(seed_streams(seed)["env"].generate_state(1)[0]))
        run = _Run(
            settings,
            int(seed),
            env,
            shaper,
            result,
            _Replay(agent.replay_size),
            np.random.default_rng(streams["replay"]),
            np.random.default_rng(streams["exploration"]),
        )
        run.cell = env.unwrapped.cell
        run.seconds = time.perf_counter() - started
        runs.append(run)
        net_rngs.append(np.random.default_rng(streams["network"]))

    torch.set_num_threads(1)
    u0 = runs[0].env.unwrapped
    n_cells, n_actions, d = u0.canvases.shape[0], int(u0.action_space.n), agent.n_features
    n = len(runs)
    # The network's inputs are the free cells (the target included); cells are stored and
    # looked up by their index among them.
    free = np.flatnonzero(u0.canvases.max(axis=0) == 1.0)
    slot_of_cell = np.full(n_cells, -1)
    slot_of_cell[free] = np.arange(len(free))
    for run in runs:
        run.slot_of_cell = slot_of_cell
        run.cell = int(slot_of_cell[run.cell])
    net = PReLUNetwork(n_cells, len(free), n_actions, agent, net_rngs)
    target = net.copy_weights()
    phiphi = np.zeros((n, n_actions, d, d))
    phiy = np.zeros((n, n_actions, d))
    mean_w = np.zeros((n, n_actions, d))
    cov_w = np.broadcast_to(np.eye(d), (n, n_actions, d, d)).copy()
    eye = np.eye(d)

    t0 = time.perf_counter()
    active = list(runs)  # the runs of the batch's members, in member order
    while active:
        tick = time.perf_counter()
        members = range(len(active))
        # The network is fixed during an episode: its features and target values per cell.
        phi_cells = net.features_of_cells()  # (R, n_free, d)
        best_next = net.q_of_cells(target).max(axis=2)  # (R, n_free)
        playing = list(members)
        while playing:
            idx = np.asarray(playing)
            cells = np.asarray([active[j].cell for j in playing])
            phi_s = phi_cells[idx, cells]  # (P, d)
            mean_q = np.einsum("pd,pad->pa", phi_s, mean_w[idx])
            var = exploration_scale(phi_s, cov_w[idx], agent.exploration_covariance)
            eps = np.ones((len(playing), n_actions))
            for row, j in enumerate(playing):
                if active[j].win_rate <= agent.optimism_win_rate:
                    eps[row] = active[j].explore_rng.standard_normal(n_actions)
            actions = np.argmax(mean_q + var * eps, axis=1)
            still = [j for row, j in enumerate(playing) if _step(active[j], int(actions[row]))]
            # Posterior update of every run that just stored a transition (their BayesReg).
            updating = [j for j in playing if active[j].replay.size >= agent.posterior_batch]
            if updating:
                update_posterior(
                    active, updating, phi_cells, best_next, agent, phiphi, phiy, mean_w, cov_w, eye
                )
            playing = still
        # After the episode: fit, copy the target, win rate, completion check.
        fitting = np.asarray([r.replay.size >= agent.fit_min_memory for r in active])
        if fitting.any():
            _fit(net, target, active, fitting, agent)
        target = net.copy_weights()
        q_cells = net.q_of_cells()
        for j in members:
            run = active[j]
            window = agent_window(run.settings)
            if len(run.wins) > window:
                run.win_rate = sum(run.wins[-window:]) / window
            complete = False
            if len(run.wins) >= window and all(run.wins[-window:]):
                if agent.completion_policy == "network":
                    greedy = q_cells[j].argmax(axis=1)
                else:
                    greedy = np.einsum("cd,ad->ca", phi_cells[j], mean_w[j]).argmax(axis=1)
                complete = wins_from_every_cell(run.env.unwrapped, greedy[slot_of_cell])
                _record_check(run, greedy[slot_of_cell])
            _end_episode(run, complete, progress)
        share = (time.perf_counter() - tick) / len(active)
        for run in active:
            run.seconds += share
        keep = [j for j in members if not active[j].done]
        if len(keep) < len(active):
            # Finished runs leave the batch; the others' numbers are exactly as before.
            net.keep_members(keep)
            target = target[keep]
            phiphi, phiy, mean_w, cov_w = phiphi[keep], phiy[keep], mean_w[keep], cov_w[keep]
            active = [active[j] for j in keep]
    logger.info("authors' protocol: %d runs in %.1f s", n, time.perf_counter() - t0)
    out = []
    for run in runs:
        res = run.result
        res.queries = run.shaper.n_queries
        res.wall_time_s = run.seconds
        if hasattr(run.shaper, "n_errp"):
            res.info["n_errp"] = run.shaper.n_errp
        if hasattr(run.shaper, "diagnostics"):
            res.info.update(run.shaper.diagnostics())
        run.env.close()
        out.append(res)
    return out


def agent_window(settings: Settings) -> int:
    """Episodes of the win rate and of the completion streak (theirs: ``maze.size // 2``)."""
    return settings.success_window


def _step(run: _Run, action: int) -> bool:
    """One environment step of one run; True while its episode goes on."""
    u = run.env.unwrapped
    cell = run.cell  # its slot among the free cells
    if run.shaper.needs_sap:
        state = u.symbolic_state()
        outcome = u.classify(action)
        _, r_env, terminated, _, info = run.env.step(action)
        sap = SAP("maze", run.episode, run.ep_steps, state, action, u.symbolic_state(), outcome)
        reward, aux = run.shaper.reward_parts(sap, float(r_env), bool(terminated), run.episode)
        run.ep_shaping += reward - float(r_env)
    else:
        _, r_env, terminated, _, info = run.env.step(action)
        reward, aux = float(r_env), 0.0
    run.cell = int(run.slot_of_cell[u.cell])
    run.replay.add(cell, action, reward, run.cell, bool(terminated), aux)
    run.ep_return += float(r_env)
    run.ep_steps += 1
    run.result.env_steps += 1
    if terminated:
        run.wins.append(bool(info["won"]))
        run.env.reset()
        run.cell = int(run.slot_of_cell[u.cell])
        return False
    return True


def _stored_rewards(run: _Run, pick: np.ndarray) -> np.ndarray:
    """The rewards of replay entries ``pick`` as the learner reads them now: the stored
    reward, plus r_a weighed by beta at the current episode when beta is applied at replay
    time (``ShapingSettings.beta_at``)."""
    weight = run.shaper.replay_weight(run.episode)
    rep = run.replay
    return rep.reward[pick] + weight * rep.aux[pick] if weight else rep.reward[pick]


def exploration_scale(phi_s: np.ndarray, cov_w: np.ndarray, mode: str) -> np.ndarray:
    """The factor ``phi^T C phi`` of each action's exploration term ``phi^T C phi eps_a``.

    Parameters
    ----------
    phi_s : ndarray, shape (P, d)
        Features of each playing run's state.
    cov_w : ndarray, shape (P, A, d, d)
        Each run's posterior covariance per action.
    mode : {"first_action", "per_action"}
        ``"first_action"``: the authors' term, ``phi_s.dot(Cov_W).dot(phi_s.T)[0, 0]`` in
        ``rl_errp.py``'s ``action_selection``, which on the stacked covariances is action 0's
        ``phi^T C_0 phi`` for every action; ``"per_action"``: each action's own
        ``phi^T C_a phi`` (the project's correction,
        :attr:`rl.settings.AuthorsAgentSettings.exploration_covariance`).

    Returns
    -------
    scale : ndarray, shape (P, A) or (P, 1)
        (P, 1) for ``"first_action"`` (one value, broadcast over the actions).
    """
    if mode == "first_action":
        return np.einsum("pd,pdk,pk->p", phi_s, cov_w[:, 0], phi_s)[:, None]
    if mode == "per_action":
        return np.einsum("pd,padk,pk->pa", phi_s, cov_w, phi_s)
    raise ValueError(f"exploration_covariance must be 'first_action' or 'per_action', got {mode!r}")


def update_posterior(
    runs: list[_Run],
    members: list[int],
    phi_cells: np.ndarray,
    best_next: np.ndarray,
    agent: AuthorsAgentSettings,
    phiphi: np.ndarray,
    phiy: np.ndarray,
    mean_w: np.ndarray,
    cov_w: np.ndarray,
    eye: np.ndarray,
) -> None:
    """Their ``BayesReg`` for the given members (in place on the posterior arrays)."""
    k = agent.posterior_batch
    n_actions = phiphi.shape[1]
    idx = np.asarray(members)
    cells = np.empty((len(members), k), np.int64)
    actions = np.empty((len(members), k), np.int64)
    targets = np.empty((len(members), k))
    for row, i in enumerate(members):
        rep = runs[i].replay
        pick = runs[i].replay_rng.choice(rep.size, k, replace=False)
        cells[row] = rep.cell[pick]
        actions[row] = rep.action[pick]
        bootstrap = np.where(rep.done[pick], 0.0, agent.gamma * best_next[i, rep.next_cell[pick]])
        targets[row] = _stored_rewards(runs[i], pick) + bootstrap
    phi = phi_cells[idx[:, None], cells]  # (M, k, d)
    onehot = (actions[:, :, None] == np.arange(n_actions)).astype(float)  # (M, k, A)
    keep = 1.0 - agent.forgetting
    phiphi[idx] = keep * phiphi[idx] + np.einsum("mka,mkd,mke->made", onehot, phi, phi)
    phiy[idx] = keep * phiy[idx] + np.einsum("mka,mkd,mk->mad", onehot, phi, targets)
    inv = np.linalg.inv(phiphi[idx] / agent.sigma_ep + eye / agent.sigma)
    mean_w[idx] = np.einsum("made,mae->mad", inv, phiy[idx]) / agent.sigma_ep
    cov_w[idx] = agent.sigma * inv


def _fit(
    net: PReLUNetwork,
    target: torch.Tensor,
    runs: list[_Run],
    fitting: np.ndarray,
    agent: AuthorsAgentSettings,
) -> None:
    """Their ``model.fit(inputs, targets, epochs=30, batch_size=32)`` for the fitting members.

    Each member fits its own sample of its replay, shuffled every epoch, in minibatches of
    32 (the last one smaller); members with fewer minibatches skip the extra steps."""
    n = len(runs)
    members = np.flatnonzero(fitting)
    sizes = np.zeros(n, np.int64)
    x_cells = np.zeros((n, agent.fit_samples), np.int64)
    y = np.zeros((n, agent.fit_samples, net.last.shape[2]), np.float32)
    q_cells = net.q_of_cells(target)  # (R, n_free, A): the target network's Q per cell
    best_next = q_cells.max(axis=2)
    for i in members:
        rep = runs[i].replay
        size = min(rep.size, agent.fit_samples)
        pick = runs[i].replay_rng.choice(rep.size, size, replace=False)
        cells, actions = rep.cell[pick], rep.action[pick]
        targets = q_cells[i, cells].copy()
        bootstrap = np.where(rep.done[pick], 0.0, agent.gamma * best_next[i, rep.next_cell[pick]])
        targets[np.arange(size), actions] = _stored_rewards(runs[i], pick) + bootstrap
        sizes[i] = size
        x_cells[i, :size] = cells
        y[i, :size] = targets
    batch = agent.fit_batch
    n_batches = -(-sizes // batch)  # ceil
    most = int(n_batches.max())
    n_out = net.last.shape[2]
    rows = np.arange(n)[:, None]
    for _ in range(agent.fit_epochs):
        order = np.zeros((n, most * batch), np.int64)
        valid = np.zeros((n, most * batch), bool)
        for i in members:
            order[i, : sizes[i]] = runs[i].replay_rng.permutation(sizes[i])
            valid[i, : sizes[i]] = True
        for b in range(most):
            cols = slice(b * batch, (b + 1) * batch)
            sel = order[:, cols]
            ok = valid[:, cols]
            count = ok.sum(axis=1)
            active = fitting & (count > 0)
            weight = np.where(ok, 1.0 / (np.maximum(count, 1)[:, None] * n_out), 0.0)
            net.fit_step(x_cells[rows, sel], y[rows, sel], weight, active)


def wins_from_every_cell(env: Any, greedy: np.ndarray) -> bool:
    """Does the deterministic policy ``greedy`` (an action per cell) win from every free cell?

    From a cell it wins iff its path reaches the target before visiting a cell twice: a
    repeated cell repeats its action, so the walk loops (and, every step a revisit, loses);
    a path without repeats is at most 34 moves, far within the -32 budget."""
    target = env._target_cell
    for start in env.free_cells:
        seen = set()
        cell = start
        while cell != target:
            if cell in seen:
                return False
            seen.add(cell)
            cell = env.next_cell(cell, int(greedy[cell]))
    return True


def greedy_check_failures(env: Any, greedy: np.ndarray) -> dict[str, int]:
    """Why the completion check fails: from how many free cells the deterministic policy
    ``greedy`` does not reach the target, by the loop its walk ends in.

    Returns
    -------
    counts : dict
        ``failing_cells`` (0 exactly when :func:`wins_from_every_cell`), and of those,
        ``wall`` (the walk ends pushing into a wall: a loop of one cell), ``two_cycle`` (two
        cells back and forth) and ``longer_loop`` (a loop of three or more cells).
    """
    counts = {"failing_cells": 0, "wall": 0, "two_cycle": 0, "longer_loop": 0}
    target = env._target_cell
    for start in env.free_cells:
        at: dict[int, int] = {}
        cell = start
        while cell != target:
            if cell in at:
                loop = len(at) - at[cell]
                kind = "wall" if loop == 1 else "two_cycle" if loop == 2 else "longer_loop"
                counts[kind] += 1
                counts["failing_cells"] += 1
                break
            at[cell] = len(at)
            cell = env.next_cell(cell, int(greedy[cell]))
    return counts


def _record_check(run: _Run, greedy: np.ndarray) -> None:
    """The mechanism diagnostic of the completion wait: every episode whose completion check
    runs (the streak holds) appends to ``info["check_diagnostic"]`` its 1-based episode,
    :func:`greedy_check_failures`, beta(e) of the shaping schedule and the mean per step of
    what shaping added to the environment reward (``beta r_a`` for Algorithm 2). Changes no
    number of the run."""
    from rl.shaping import beta

    entry: dict[str, Any] = {"episode": run.episode + 1}
    entry.update(greedy_check_failures(run.env.unwrapped, greedy))
    entry["beta"] = beta(run.episode, run.settings.shaping)
    entry["shaping_mean"] = run.ep_shaping / run.ep_steps if run.ep_steps else 0.0
    run.result.info.setdefault("check_diagnostic", []).append(entry)


def _end_episode(run: _Run, complete: bool, progress: Callable[[int], None] | None) -> None:
    res = run.result
    s = run.settings
    res.returns.append(run.ep_return)
    res.successes.append(bool(run.wins[-1]))
    res.steps.append(run.ep_steps)
    res.success_rate.append(run.win_rate)
    res.queries_per_episode.append(run.shaper.n_queries)
    run.episode += 1
    run.ep_return = 0.0
    run.ep_steps = 0
    run.ep_shaping = 0.0
    finished = False
    if complete and res.complete_episode is None:
        res.complete_episode = run.episode
        finished = s.stop_at_complete
    if run.episode >= s.max_episodes:
        finished = True
    run.done = finished
    if progress is not None:
        progress(1 + (s.max_episodes - run.episode if finished else 0))
