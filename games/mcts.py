"""Monte Carlo Tree Search trajectories for ErrP labelling (the paper's "Trajectory Generation").

Before the RL agent learns, a person watches K complete trajectories and their ErrPs label
every state-action pair. The trajectories must be complete (start to end of a game), cover
the state space, and stay near the optimal solution; the paper generates them with MCTS and
UCB exploration. This module implements that procedure as written:

- one node per state ``s`` holding ``Q(s, a)`` and ``N(s, a)`` for every action and
  ``N(s) = sum_a N(s, a)``, all initialised to 0;
- at every state of a trajectory the action maximises ``Q(s,a) + c*sqrt(log N(s) / N(s,a))``;
  an action with ``N(s, a) = 0`` scores +inf (untried actions first); ties, exact in float,
  are broken uniformly with the seeded generator;
- the only reward is the result of the game: ``r = 1`` for a win, ``0`` for a loss;
- after each trajectory the return is back-propagated along it,
  ``Q(s_t, a_t) := r_t + gamma * Q(s_{t+1}, a_{t+1})``, where ``r_t`` is 0 except on the last
  step (the result);
- only the first K complete, i.e. winning, trajectories are returned (``only_wins``).

How the sentences are read (the paper gives no pseudo-code):

- ``N(s, a)`` is counted when ``a`` is *taken* in ``s``, during the trajectory. Counting only at
  back-up time would make a trajectory that revisits a state (a wall bump in Maze) pick the
  same "untried" action forever.
- ``backup="mean"`` (default): the paper says the value "is estimated by the mean return from
  s in all simulations where action a was selected in state s". The back-up formula is then
  read as the return of the trajectory from step t, ``G_t = r_t + gamma * G_{t+1}`` (so
  ``G_t = gamma**(T-1-t) * r``), and ``Q(s, a)`` is the mean of ``G`` over every time ``a`` was
  taken in ``s`` (every-visit Monte Carlo): ``Q = W / N`` with ``W`` the sum of returns.
- ``backup="overwrite"``: the formula taken literally as an assignment to the node values,
  swept from the last step back to the first, so only the latest trajectory through a pair
  counts.
- A "win" is the end of one round of the game (``info["won"]``): Maze, the target reached;
  Wobble, the (first) target reached; Catch, the (first) egg caught. A loss is a Catch egg
  missed or ``max_steps`` steps without a win (the Maze's step limit). Every trajectory starts
  from ``env.reset()``; the env's own generator (seeded once) draws the Wobble targets and
  Catch eggs, so trajectories of those games start in different states.

What this gives on the paper's maze (38 free cells, shortest path 30): until a first win
every Q is 0 and the UCB counts alone steer, so the first winning trajectory is a long
wander (120-195 of the 200 allowed steps for seeds 0-5, after 100-350 attempts);
later ones approach the shortest path. For seeds 0-2, K=10 gives 520-1220 SAPs in all, i.e.
13-30 minutes of watching at one action per 1.5 s. The first trajectory already visits most
cells, so distinct states grow little with K while distinct state-action pairs keep growing.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from games.registration import env_id, make
from games.sap import SAP

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class MCTSSettings:
    """Settings of :func:`generate_trajectories`; saved beside its results."""

    game: str = "maze"
    """Game to play: ``"wobble"``, ``"catch"`` or ``"maze"``."""
    k: int = 10
    """K in the paper: how many complete (winning) trajectories to return."""
    c: float = 0.5
    """UCB exploration weight: trades reaching the target against covering the state space."""
    gamma: float = 0.95
    """Discount of the back-up ``Q(s_t,a_t) := r + gamma*Q(s_{t+1},a_{t+1})`` (not given in the
    paper; below 1 so that shorter winning paths get the larger values)."""
    max_steps: int = 200
    """Steps after which a trajectory that has not won is a loss (200 = the Maze's registered
    step limit, so "lose" means what it means in the game; Catch and Wobble rounds end well
    before). Until a first win every Q is 0 and only the UCB counts steer, so the first winning
    trajectory tends to be long; a much smaller limit makes that first win very rare."""
    max_trajectories: int = 10_000
    """Budget of trajectories attempted; fewer than ``k`` wins within it is an error."""
    only_wins: bool = True
    """Return the first ``k`` *winning* trajectories (complete games that end on the target).
    The paper says "only first K generated trajectories are used"; ``False`` returns the first
    ``k`` trajectories whether won or lost."""
    backup: Literal["mean", "overwrite"] = "mean"
    """How the return updates Q (see the module docstring): ``"mean"`` of the returns of every
    visit, as the paper describes the estimate, or a literal ``"overwrite"`` sweep."""
    seed: int = 0
    """Seeds the env (first ``reset``) and the tie-breaking generator, from independent
    streams."""

    def __post_init__(self) -> None:
        env_id(self.game)  # raises ValueError for an unknown game
        if self.k < 1:
            raise ValueError(f"k must be >= 1, got {self.k}")
        if self.c < 0:
            raise ValueError(f"c must be >= 0, got {self.c}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if self.max_steps < 1 or self.max_trajectories < self.k:
            raise ValueError("need max_steps >= 1 and max_trajectories >= k")
        if self.backup not in ("mean", "overwrite"):
            raise ValueError(f"backup must be 'mean' or 'overwrite', got {self.backup!r}")


@dataclass
class MCTSResult:
    """What :func:`generate_trajectories` found.

    Attributes
    ----------
    settings : MCTSSettings
    trajectories : list of list of SAP, length k
        The first k winning trajectories (all trajectories with ``only_wins=False``);
        ``SAP.episode`` is the trajectory's index in this
        list, ``SAP.step`` the step within it, ``SAP.outcome`` the oracle's judgement.
    n_attempted : int
        Trajectories played, won or lost, up to and including the k-th returned one.
    n_won : int
        How many of them were won.
    n_tree_states : int
        Distinct states that have a node in the tree.
    """

    settings: MCTSSettings
    trajectories: list[list[SAP]]
    n_attempted: int
    n_won: int
    n_tree_states: int

    def states_visited(self) -> set[tuple[int, ...]]:
        """Distinct states along the returned trajectories (states and next states)."""
        return state_coverage(self.trajectories)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: settings, counts and every SAP."""
        return {
            "settings": dataclasses.asdict(self.settings),
            "n_attempted": self.n_attempted,
            "n_won": self.n_won,
            "n_tree_states": self.n_tree_states,
            "trajectories": [[sap.to_dict() for sap in traj] for traj in self.trajectories],
        }


def state_coverage(trajectories: list[list[SAP]]) -> set[tuple[int, ...]]:
    """Distinct symbolic states (``state`` and ``next_state``) along ``trajectories``."""
    states: set[tuple[int, ...]] = set()
    for trajectory in trajectories:
        for sap in trajectory:
            states.add(sap.state)
            states.add(sap.next_state)
    return states


class _Node:
    """One state: ``Q(s,a)``, ``N(s,a)``, ``W(s,a)`` (sum of returns) and ``N(s)``."""

    __slots__ = ("q", "n", "w", "n_total", "untried")

    def __init__(self, n_actions: int) -> None:
        self.q = [0.0] * n_actions
        self.n = [0] * n_actions
        self.w = [0.0] * n_actions
        self.n_total = 0
        self.untried = list(range(n_actions))


class _Tree:
    """The nodes of every state met so far, and the UCB rule."""

    _UNIFORM_BATCH = 4096

    def __init__(self, n_actions: int, c: float, rng: np.random.Generator) -> None:
        self.n_actions = n_actions
        self.c = c
        self.rng = rng
        self.nodes: dict[tuple[int, ...], _Node] = {}
        # Tie-breaking draws come from a pre-drawn batch: one Generator call per scalar would
        # cost more than the rest of the selection.
        self._uniforms: list[float] = []

    def _pick(self, candidates: list[int]) -> int:
        if len(candidates) == 1:
            return candidates[0]
        if not self._uniforms:
            self._uniforms = self.rng.random(self._UNIFORM_BATCH).tolist()
        return candidates[int(self._uniforms.pop() * len(candidates))]

    def select(self, state: tuple[int, ...]) -> int:
        """UCB action in ``state``; counts the visit (``N(s,a)`` and ``N(s)``)."""
        node = self.nodes.get(state)
        if node is None:
            node = self.nodes[state] = _Node(self.n_actions)
        if node.untried:
            # N(s,a) = 0 makes the bonus infinite: untried actions come first.
            action = self._pick(node.untried)
            node.untried.remove(action)
        else:
            q, n = node.q, node.n
            scale = self.c * math.sqrt(math.log(node.n_total))
            best_score = -math.inf
            best: list[int] = []
            for a in range(self.n_actions):
                score = q[a] + scale / math.sqrt(n[a])
                if score > best_score:
                    best_score, best = score, [a]
                elif score == best_score:
                    best.append(a)
            action = self._pick(best)
        node.n[action] += 1
        node.n_total += 1
        return action

    def backup(
        self, pairs: list[tuple[tuple[int, ...], int]], result: float, gamma: float, mode: str
    ) -> None:
        """Back-propagate the game result along the trajectory's (state, action) pairs."""
        nodes = self.nodes
        if mode == "mean":
            ret = result
            for state, action in reversed(pairs):
                node = nodes[state]
                node.w[action] += ret
                node.q[action] = node.w[action] / node.n[action]
                ret *= gamma
        else:
            next_value = None
            for state, action in reversed(pairs):
                value = result if next_value is None else gamma * next_value
                nodes[state].q[action] = value
                next_value = value


def generate_trajectories(settings: MCTSSettings, env: gym.Env | None = None) -> MCTSResult:
    """Run MCTS until ``settings.k`` winning trajectories (any ``k`` with ``only_wins=False``)
    have been played.

    Parameters
    ----------
    settings : MCTSSettings
    env : gymnasium.Env or None
        The game to play, e.g. with a custom maze; by default
        ``games.make(settings.game, max_episode_steps=settings.max_steps)``. It is reset
        (seeded) at the start and closed only when made here.

    Returns
    -------
    result : MCTSResult

    Raises
    ------
    RuntimeError
        When ``settings.max_trajectories`` trajectories yield fewer than ``k`` wins.
    """
    logger.info("MCTS trajectories: %s", settings)
    own_env = env is None
    if env is None:
        env = make(settings.game, max_episode_steps=settings.max_steps)
    unwrapped = env.unwrapped
    if unwrapped.game != settings.game:
        raise ValueError(f"env plays {unwrapped.game!r}, settings say {settings.game!r}")
    env_seq, tree_seq = np.random.SeedSequence(settings.seed).spawn(2)
    tree = _Tree(int(unwrapped.action_space.n), settings.c, np.random.default_rng(tree_seq))

    trajectories: list[list[SAP]] = []
    attempted = 0
    n_won = 0
    try:
        env.reset(seed=int(env_seq.generate_state(1)[0]))
        while len(trajectories) < settings.k:
            if attempted >= settings.max_trajectories:
                raise RuntimeError(
                    f"MCTS on {settings.game} found {len(trajectories)} of {settings.k} winning "
                    f"trajectories in {attempted} attempts; raise max_trajectories or max_steps"
                )
            if attempted:
                env.reset()
            attempted += 1
            pairs: list[tuple[tuple[int, ...], int]] = []
            steps: list[tuple[tuple[int, ...], int, tuple[int, ...], str]] = []
            state = unwrapped.symbolic_state()
            won = False
            for _ in range(settings.max_steps):
                action = tree.select(state)
                outcome = unwrapped.classify(action)
                _, _, terminated, truncated, info = env.step(action)
                next_state = unwrapped.symbolic_state()
                pairs.append((state, action))
                steps.append((state, action, next_state, outcome))
                state = next_state
                if info["round_over"] or terminated or truncated:
                    won = bool(info["won"])
                    break
            tree.backup(pairs, 1.0 if won else 0.0, settings.gamma, settings.backup)
            n_won += won
            if won or not settings.only_wins:
                index = len(trajectories)
                trajectories.append(
                    [
                        SAP(settings.game, index, t, s, a, s_next, outcome)
                        for t, (s, a, s_next, outcome) in enumerate(steps)
                    ]
                )
    finally:
        if own_env:
            env.close()
    logger.info(
        "MCTS on %s: %d trajectories returned, %d won of %d attempted, %d tree states",
        settings.game,
        len(trajectories),
        n_won,
        attempted,
        len(tree.nodes),
    )
    return MCTSResult(settings, trajectories, attempted, n_won, len(tree.nodes))
