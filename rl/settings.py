"""Typed settings of every RL experiment: the agent, the observer, the reward shaping, the run.

One experiment is ``rl.experiment.train(Settings(...)) -> Result``. Every hyperparameter lives
in one of the frozen dataclasses below, each field with its docstring; the defaults were fixed
before any feedback method was run and are the same for every method (see the docstrings for
why each value was chosen). All four dataclasses round-trip through JSON::

    settings = Settings(method="robust", n_trajectories=20,
                        feedback=FeedbackSettings(kind="simulated_subject", subject="S02"))
    data = settings.to_dict()              # JSON-ready, saved beside every result
    assert Settings.from_dict(data) == settings

Methods (``Settings.method``) and the label used in results (``Settings.label``):

============  =========================================================  ===================
method        what the agent receives                                    label
============  =========================================================  ===================
no_feedback   the environment reward only (the paper's "No ErrP")        ``no_feedback``
full_access   env reward minus a penalty for every decoded ErrP; every   ``full_access``
              visited state-action pair is a query
robust        Algorithm 2: r_e + beta(e) r_a, r_a from a soft-Q model     ``robust_<K>``
              of the labels on K MCTS trajectories and a baseline t(s)
simple        r_e + beta(e) r_s, r_s from a 5-head bootstrap classifier  ``simple_<K>``
              of the same labels (FRESH)
no_baseline   Algorithm 2 with t = 0                                     ``no_baseline_<K>``
no_beta       Algorithm 2 with beta = 1                                  ``no_beta_<K>``
advantage     r_e + beta(e) r_a with the advantage-only r_a =             ``advantage_<K>``
              Q_h(s,a) - max_a' Q_h(s,a') (the baseline t cancels); the
              pre-registered primary variant (:data:`PRIMARY_METHOD`)
============  =========================================================  ===================

Protocols (``Settings.protocol``): ``"errp-lab"`` is ErrP Lab's own testbed (the paper's 10x10
maze from a fixed start, sparse reward, :class:`BDQNSettings`); ``"authors"`` is the authors'
published testbed (their 8x8 ``Qmaze`` with a random start and dense rewards, their agent,
:class:`AuthorsAgentSettings`, :mod:`rl.authors_bdqn`), the only one with published baselines
(:mod:`rl.published`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field, fields
from typing import Any, Literal, TypeVar

from games.sap import GAMES

METHODS = (
    "no_feedback",
    "full_access",
    "robust",
    "simple",
    "no_baseline",
    "no_beta",
    "advantage",
)
TRAJECTORY_METHODS = ("robust", "simple", "no_baseline", "no_beta", "advantage")
"""Methods that query the observer only on the K MCTS trajectories given before training."""
SOFT_Q_METHODS = ("robust", "no_baseline", "no_beta", "advantage")
"""The trajectory methods that fit Q_h to the labels as a soft-Q policy (J1)."""
FEEDBACK_KINDS = ("none", "flip_oracle", "simulated_subject", "stored_session", "live")
OBSERVATIONS = ("onehot", "onehot_joint", "normalised", "pixels")
PROTOCOLS = ("errp-lab", "authors")

PRIMARY_METHOD = "advantage"
"""Pre-registered (17 Dec 2026, before the grid below was run) as the primary variant of "beyond
the paper" shaping: the advantage-only auxiliary reward ``r_a = Q_h(s,a) - max_a' Q_h(s,a')``.
Why this one: it keeps the paper's soft-Q model of the labels and its beta schedule, has, for a
fixed beta, the same optimal policy as the paper's r_a (it is ``A_B``, in which ``t``
cancels, and differs from the paper's r_a by a potential difference), and removes what limits robust shaping on ErrP Lab's maze -- the J2 baseline acting as a
pessimistic potential (``rl/README.md``). Its headline figure is reported as ``primary_<K>``
beside every other method, win or lose; the grid is :data:`rl.reproduce.AUTHORS_FULL_PLAN`."""
T = TypeVar("T")


def _from_dict(cls: type[T], data: dict[str, Any]) -> T:
    """Build a settings dataclass from a dict, refusing unknown keys (typos fail loudly)."""
    names = {f.name: f for f in fields(cls)}  # type: ignore[arg-type]
    unknown = set(data) - set(names)
    if unknown:
        raise ValueError(f"unknown {cls.__name__} field(s): {', '.join(sorted(unknown))}")
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        default = getattr(cls, key, None)
        if isinstance(default, tuple) and isinstance(value, list):
            value = tuple(value)
        kwargs[key] = value
    return cls(**kwargs)


@dataclass(frozen=True)
class BDQNSettings:
    """Hyperparameters of the Bayesian DQN agent (Azizzadenesheli et al. 2018).

    The agent is a feature network ``phi(x)`` (an MLP, or a small CNN on pixels) followed by a
    Bayesian linear regression per action on ``[phi(x), 1]``. The defaults are for the paper's
    10x10 maze (sparse +1 on reaching the target, 200-step limit, 30-step shortest path) and
    are used unchanged for every method.
    """

    hidden: tuple[int, ...] = (64, 64)
    """Hidden layer widths of the feature MLP; the last one is the feature dimension d. The
    authors' small-maze agent used a 64-64 MLP."""
    gamma: float = 0.95
    """Discount factor, as in the authors' small-maze agent (a 30-step path keeps
    0.95**29 = 0.23 of the win at the start, so the gradient towards the target is visible)."""
    learning_rate: float = 1e-3
    """Adam step size of the feature network; 1e-3 is the usual value for 64-unit MLPs on
    small control tasks (SB3-zoo, CleanRL classic control use 2.5e-4 .. 2.3e-3)."""
    batch_size: int = 32
    """Transitions per gradient step (DQN and BDQN use 32)."""
    buffer_size: int = 10_000
    """Replay capacity per run. The authors used 1000 on their maze; here one losing episode is
    200 transitions, so 1000 would keep only the last five episodes and forget a first win
    before its value has propagated back along the 30-step path; 10,000 keeps ~50 of them."""
    learning_starts: int = 200
    """Environment steps (one full losing episode) before the first gradient step."""
    train_frequency: int = 4
    """Environment steps per gradient step (DQN's, SB3's and BDQN's 4). Exploration is driven
    by the posterior, which is updated every ``posterior_update_period`` steps regardless."""
    target_update_period: int = 500
    """Steps between hard copies of the feature network into the target network."""
    posterior_update_period: int = 20
    """Steps between recomputations of the per-action posteriors from the whole replay buffer
    (exactly: the target network's features of stored transitions are cached between target
    updates, so an update only adds the new transitions). Thompson sampling can only steer
    away from what the posterior already knows: with 500 steps between updates an agent
    stuck against a wall kept its stale uncertainty for two and a half episodes."""
    thompson_period: int = 1
    """Steps between Thompson samples of the head weights (BDQN's T_sample), plus a new
    sample at every episode start. In a maze where most actions bump into a wall, a sample
    held for many steps is a fixed deterministic policy that loops or pushes against a wall
    until it is re-drawn (held for 100 steps, the agent never left the first five cells in
    12,000 steps); drawn every step, the agent prefers the actions the posterior is least sure
    of in each state."""
    prior_var: float = 1e-2
    """Prior variance sigma_0^2 of the head weights. The reference used 0.001 with 512 Atari
    features; with 65 features of norm ~2-3 here, 0.01 gives an untried action a prior Q
    standard deviation of ~0.2-0.3, the scale of the maze's values (0.23 at the start, 1 at
    the target)."""
    noise_var: float = 1e-2
    """Observation noise variance sigma_n^2 of the Bayesian regression. The reference used 1
    for Atari's clipped rewards with thousands of steps per episode; the maze's returns lie in
    [0, 1] with 0.95-discounting, so a noise standard deviation of 0.1 (a tenth of the win)
    keeps the Thompson noise on the scale of the value differences between actions."""
    huber: bool = True
    """Huber (smooth L1) TD loss, as in DQN/SB3, instead of the squared error."""
    double_q: bool = True
    """Double-DQN targets: the Thompson sample with the online features selects the next
    action, the posterior mean with the target features evaluates it (BDQN's Algorithm 1)."""
    max_grad_norm: float | None = None
    """Per-run gradient norm clipping (SB3's DQN uses 10); None (default) disables it: the
    Huber loss already bounds each sample's gradient, as in DQN (Mnih et al. 2015)."""
    init: str = "orthogonal"
    """Feature-network initialisation: ``"orthogonal"`` (gain sqrt(2), zero biases, the ReLU
    networks of SB3 and CleanRL) or ``"default"`` (``nn.Linear``'s uniform weights and
    biases). On one-hot inputs the default's biases make the features of all states nearly
    parallel (cosine ~0.95), so the per-action posteriors cannot tell states apart and
    Thompson sampling explores no better than chance; orthogonal weights with zero biases
    halve that similarity."""
    conv_channels: tuple[int, ...] = (16, 32)
    """Pixel observations only: output channels of the CNN layers before the MLP."""

    def __post_init__(self) -> None:
        if not self.hidden or any(h < 1 for h in self.hidden):
            raise ValueError(f"hidden must be positive widths, got {self.hidden}")
        if not 0.0 <= self.gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1), got {self.gamma}")
        for name in ("batch_size", "buffer_size", "train_frequency", "target_update_period"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1")
        if self.posterior_update_period < 1 or self.thompson_period < 1:
            raise ValueError("posterior_update_period and thompson_period must be >= 1")
        if self.prior_var <= 0 or self.noise_var <= 0:
            raise ValueError("prior_var and noise_var must be > 0")
        if self.init not in ("orthogonal", "default"):
            raise ValueError(f"init must be 'orthogonal' or 'default', got {self.init!r}")

    def to_dict(self) -> dict[str, Any]:
        return _to_json(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BDQNSettings:
        return _from_dict(cls, data)


@dataclass(frozen=True)
class AuthorsAgentSettings:
    """The agent of the authors' testbed (``rl_errp.py``), every value theirs.

    A feature network Dense(64)-PReLU-Dense(64)-PReLU-Dense(8)-PReLU whose output ``phi`` (8
    features) feeds a fixed random linear layer (the network's own Q, fitted by MSE after every
    episode) and a Bayesian linear regression per action (what the agent acts with). See
    :mod:`rl.authors_bdqn` for the algorithm and ``rl/README.md`` for the choices made where
    their code is ambiguous. Used only when ``Settings.protocol == "authors"``.
    """

    hidden: tuple[int, ...] = (64, 64)
    """Hidden widths (their ``Dense(maze.size)`` twice)."""
    n_features: int = 8
    """Feature dimension d (their ``num_lastlayer = 2 * num_actions``)."""
    gamma: float = 0.95
    """Discount of the TD targets (their ``Experience.discount``)."""
    learning_rate: float = 1e-3
    """Adam step size (Keras' default for ``optimizer='adam'``)."""
    replay_size: int = 1000
    """Replay capacity (their ``max_memory``)."""
    posterior_batch: int = 64
    """Transitions sampled every step for the posterior update (their ``update_batch_size``);
    no update until the replay holds this many."""
    forgetting: float = 0.95
    """Their ``update_alpha``: ``phiphiT`` and ``phiY`` are multiplied by ``1 - forgetting``
    before each step's batch is added."""
    sigma_ep: float = 0.1
    """Observation noise of the Bayesian regression (their ``sigma_ep``)."""
    sigma: float = 1.0
    """Prior variance of the head weights (their ``sigma``)."""
    fit_samples: int = 1000
    """Transitions drawn (without replacement) for the network fit after each episode."""
    fit_epochs: int = 30
    """Epochs of that fit (their ``model.fit(epochs=30)``)."""
    fit_batch: int = 32
    """Minibatch size of that fit."""
    fit_min_memory: int = 64
    """No fit until the replay holds this many transitions (their ``data_size``)."""
    optimism_win_rate: float = 0.5
    """Once the win rate exceeds this, the exploration noise is 1 instead of N(0, 1)."""
    exploration_covariance: Literal["first_action", "per_action"] = "first_action"
    """Whose covariance scales action a's exploration term ``phi^T C phi eps_a``. The
    authors' (the default): their ``phi_s.dot(Cov_W).dot(phi_s.T)[0, 0]`` (``rl_errp.py``,
    ``action_selection``) on the stacked (4, 8, 8) covariances takes action 0's ``Cov_W[0]``
    for every action, so once the win rate passes 0.5 (``eps = 1``) every action gets the
    same bonus and the agent acts on the posterior mean. ``"per_action"`` is the project's
    **correction** (each action's own covariance, what a posterior per action is for); the
    first two rounds of the authors' grid and the ceiling diagnostic ran with it (their
    saved settings say so)."""
    completion_policy: Literal["network", "posterior_mean"] = "network"
    """Which greedy policy the completion check plays from every free cell: their
    ``completion_check`` plays the network's own Q (features times the fixed random last
    layer), not the posterior the agent acts with; ``"posterior_mean"`` plays ``phi . E_W``."""

    def __post_init__(self) -> None:
        if not self.hidden or any(h < 1 for h in self.hidden) or self.n_features < 1:
            raise ValueError("hidden widths and n_features must be >= 1")
        if not 0.0 <= self.gamma < 1.0 or not 0.0 <= self.forgetting <= 1.0:
            raise ValueError("gamma must be in [0, 1) and forgetting in [0, 1]")
        for name in ("replay_size", "posterior_batch", "fit_samples", "fit_epochs", "fit_batch"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1")
        if self.posterior_batch > self.replay_size:
            raise ValueError("posterior_batch must not exceed replay_size")
        if self.sigma_ep <= 0 or self.sigma <= 0:
            raise ValueError("sigma_ep and sigma must be > 0")
        if self.exploration_covariance not in ("per_action", "first_action"):
            raise ValueError("exploration_covariance must be 'per_action' or 'first_action'")
        if self.completion_policy not in ("network", "posterior_mean"):
            raise ValueError("completion_policy must be 'network' or 'posterior_mean'")

    def to_dict(self) -> dict[str, Any]:
        return _to_json(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> AuthorsAgentSettings:
        return _from_dict(cls, data)


@dataclass(frozen=True)
class FeedbackSettings:
    """Which observer labels the agent's state-action pairs (see :mod:`rl.feedback`)."""

    kind: Literal["none", "flip_oracle", "simulated_subject", "stored_session", "live"] = "none"
    """``none``: no observer; ``flip_oracle``: the game's oracle with each label flipped with
    probability 1 - accuracy (a calibration device, never decoded EEG);
    ``simulated_subject``: a simulated subject's EEG epoch for each queried pair, decoded by
    an ErrP decoder trained on another game; ``stored_session``: decoded labels of a session
    recorded earlier (a JSON file of SAP -> label); ``live``: an observer on a rig, handed
    to :func:`rl.experiment.train` as ``feedback=`` (``errp rig train``)."""
    accuracy: float = 0.8
    """``flip_oracle`` only: probability that a label equals the oracle's truth."""
    subject: str = "S01"
    """``simulated_subject`` only: subject id in the cohort (``S01`` .. ``S05``)."""
    cohort_size: int = 5
    """``simulated_subject`` only: size of the simulated cohort (5 = the paper's subjects)."""
    cohort_seed: int | None = None
    """``simulated_subject`` only: cohort seed; None = the EEG package's default cohort."""
    decoder_game: str = "catch"
    """``simulated_subject`` only: game whose labelled session trains the decoder
    (zero-shot transfer to the RL game; the paper trains on Catch)."""
    decoder_actions: int = 600
    """``simulated_subject`` only: actions in the decoder's training session (the open-loop
    protocol, 20 % errors)."""
    decoder_seed: int = 0
    """``simulated_subject`` only: seed of the decoder's training session; one decoder per
    subject, shared by every RL seed, as one calibration session per person would be."""
    session_path: str | None = None
    """``stored_session`` only: path of the decoded-labels JSON
    (``{"format": "errp-decoded-labels/v1", "labels": [{"sap": {...}, "errp": 0|1}]}``)."""
    flip_errors: Literal["independent", "per_pair"] = "independent"
    """``flip_oracle`` only: ``"independent"``, every query of a pair flipped afresh with
    probability 1 - accuracy; ``"per_pair"``, whether a pair's label is wrong is drawn once,
    at its first query, and every later query of that pair repeats it (errors fixed per
    state-action pair, as a decoder's could be: round 3, stage C)."""

    def __post_init__(self) -> None:
        if self.kind not in FEEDBACK_KINDS:
            raise ValueError(f"feedback kind must be one of {FEEDBACK_KINDS}, got {self.kind!r}")
        if not 0.0 <= self.accuracy <= 1.0:
            raise ValueError(f"accuracy must be in [0, 1], got {self.accuracy}")
        if self.decoder_game not in GAMES:
            raise ValueError(f"decoder_game must be one of {GAMES}, got {self.decoder_game!r}")
        if self.kind == "stored_session" and not self.session_path:
            raise ValueError("stored_session feedback needs session_path")
        if self.flip_errors not in ("independent", "per_pair"):
            raise ValueError("flip_errors must be 'independent' or 'per_pair'")

    @property
    def label(self) -> str:
        """Short name: ``none``, ``oracle_p0.80``, ``S02``, ``session:<file>``."""
        if self.kind == "none":
            return "none"
        if self.kind == "flip_oracle":
            per_pair = "_perpair" if self.flip_errors == "per_pair" else ""
            return f"oracle_p{self.accuracy:.2f}{per_pair}"
        if self.kind == "simulated_subject":
            return self.subject
        if self.kind == "live":
            return f"live:{self.subject}"
        return f"session:{self.session_path}"

    def to_dict(self) -> dict[str, Any]:
        data = _to_json(dataclasses.asdict(self))
        if data["flip_errors"] == "independent":
            # Left out at its default, so the labels-cache keys of earlier rounds stand.
            del data["flip_errors"]
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FeedbackSettings:
        return _from_dict(cls, data)


@dataclass(frozen=True)
class ShapingSettings:
    """How feedback becomes reward: full access and Algorithm 2 with its baselines."""

    full_access_penalty: float = 0.1
    """Full access: reward added (negated) for each decoded ErrP. A tenth of the win reward,
    below the win's discounted value at the maze start (0.95**29 = 0.23), so penalties shape
    the path without making the target look worse than wandering."""
    full_access_terminal: bool = False
    """Full access on the authors' protocol: also show, and so label, the step that ends the
    game (the win or the loss). False (default): only steps that do not end it, the reading
    of their commented-out simulation block the issue prescribes; True: the block as it sits
    in their loop, after the game-over branch, where an ErrP can replace the win's +1 (kept to
    measure that reading, see rl/README.md)."""
    mcts_c: float = 0.5
    """UCB weight of the MCTS that generates the labelled trajectories (the paper: 0.5)."""
    mcts_max_trajectories: int = 10_000
    """MCTS budget of attempted trajectories (an error if fewer than K are won)."""
    trajectory_selection: Literal["first", "coverage"] = "first"
    """Which won MCTS trajectories the observer is shown: ``"first"``, the first K (the
    paper); ``"coverage"`` (beyond the paper), from a pool of :attr:`mcts_pool` won
    trajectories (generating them asks no label), greedily the one that adds the most new
    distinct state-action pairs per pair shown, until K are chosen or none adds any (coverage
    saturated: fewer than K are shown). Every pair shown is a query, as the paper counts."""
    mcts_pool: int = 60
    """``coverage`` only: won MCTS trajectories to choose from."""
    alpha: float = 0.1
    """Temperature of the soft-Q model of the observer, pi_h = softmax(Q_h / alpha). Q_h
    differences are alpha times the labels' log-odds, so alpha sets the scale of r_a: 0.1
    puts a confidently labelled pair (log-odds ~ +-1.5) at ~0.15, the scale of the
    full-access penalty (0.1). (The paper tunes alpha empirically and gives no value; with
    alpha = 1 the auxiliary reward summed along the 30-step path is ~50 win rewards.)
    Measured since (``scripts/diagnose_shaping.py``), not changed: the baseline t of J2
    scales with alpha / (1 - gamma), not alpha -- on a wall bump s' = s, so a zero residual
    needs (1 - gamma) (V_h(s) + t(s)) = -A_h(s, a) -- and puts V_B = max_a Q_B at ~2 (S02's
    labels) to ~10 (perfect labels) on the maze; see rl/README.md, "What limits robust
    shaping"."""
    beta_scale: float = 3.0
    """a in beta(e) = a exp(-e / b) (the paper: 3)."""
    beta_decay: float = 80.0
    """b in beta(e) = a exp(-e / b) (the paper: 80 episodes)."""
    beta_at: Literal["step", "replay"] = "step"
    """When beta(e) weighs the auxiliary reward: ``"step"`` (the paper), as the transition is
    stored, with e the episode it was played in, so a transition kept in the replay keeps its
    early, large weight; ``"replay"`` (beyond the paper), the replay keeps r_e and r_a apart
    and every fit and posterior update reads r_e + beta(e_now) r_a, with e_now the learner's
    current episode, so the shaping fades from the whole replay at once. No effect on the
    no-beta ablation (beta = 1 either way)."""
    hidden: tuple[int, ...] = (64, 64)
    """Hidden widths of Q_h, t and the simple baseline's trunk (the paper: two 64-unit ReLU
    layers)."""
    learning_rate: float = 1e-3
    """Adam step size for fitting Q_h, t and the simple baseline."""
    epochs: int = 500
    """Full-batch Adam steps for each of Q_h and t (and the simple heads): enough for the loss
    of ~1000 labels to flatten, fixed so that no fit is stopped on its outcome."""
    weight_decay: float = 1e-4
    """L2 penalty on the reward models' weights: the likelihood alone would drive Q_h to
    infinity on pairs whose labels all agree."""
    baseline_fit: Literal["paper", "anchored"] = "paper"
    """How Algorithm 2's baseline t is fitted: ``"paper"``, J2 over every transition of D and
    D_R; ``"anchored"`` (beyond the paper), J2 without self-loop transitions (s' = s, wall
    bumps) and t then shifted so that max V_B = 0 over the states seen (the terminal's
    potential is 0: no bootstrap there). See rl/README.md, "What limits robust shaping"."""
    label_noise: float = 0.0
    """epsilon, the share of labels the soft-Q fit (J1) assumes are flipped. 0 (the paper):
    a label says exactly whether the action was wrong, so J1's log-likelihood of a positive
    pair is ``log pi_h(a|s)``. epsilon > 0 (beyond the paper): a label is right with
    probability 1 - epsilon, ``P(label correct) = (1 - epsilon) pi_h + epsilon (1 - pi_h)``,
    the likelihood of a decoder that errs at that rate: a lone label that contradicts the
    others of its pair is explained as a flip rather than fitted. Only the methods that fit
    Q_h by J1 (robust, advantage, no_baseline, no_beta) use it; in [0, 0.5)."""
    j1: Literal["log_likelihood", "likelihood_sum"] = "log_likelihood"
    """The objective J1 maximises over the labelled pairs (each pair's likelihood ``l`` is
    ``pi_h(a|s)`` for a positive label, ``1 - pi_h(a|s)`` for an ErrP, with
    :attr:`label_noise`'s mixture when set): ``"log_likelihood"`` (the default, the
    likelihood proper, ``sum log l``; the first two rounds ran with it) or
    ``"likelihood_sum"``, the J1 the paper prints, ``sum l`` without logs (bounded per pair,
    so a pair the model gets badly wrong costs at most its weight: arguably the "robust"
    part). Results named ``*_j1sum``. Only the methods that fit Q_h (robust, advantage,
    no_baseline, no_beta) use it."""
    n_random_transitions: int = 2000
    """Size of D_R: reward-free transitions of a uniformly random policy from the start state
    (ten 200-step maze episodes), which give t(s) the state dynamics away from the labels."""
    simple_heads: int = 5
    """Bootstrap heads of the simple (FRESH) baseline (the paper: 5)."""
    simple_reward_scale: float = 0.1
    """Simple baseline: auxiliary reward of a pair all heads are sure about (r_s in
    [-scale, scale]); 0.1, the scale of the full-access penalty and of robust's r_a."""
    simple_agreement: bool = True
    """Simple baseline: shape only where every head agrees on the sign (FRESH's confidence
    gate); elsewhere the pair gets no auxiliary reward."""

    def __post_init__(self) -> None:
        if self.j1 not in ("log_likelihood", "likelihood_sum"):
            raise ValueError(f"j1 must be 'log_likelihood' or 'likelihood_sum', got {self.j1!r}")
        if self.alpha <= 0:
            raise ValueError(f"alpha must be > 0, got {self.alpha}")
        if self.epochs < 1 or self.simple_heads < 1 or self.n_random_transitions < 0:
            raise ValueError("epochs and simple_heads must be >= 1, n_random_transitions >= 0")
        if self.baseline_fit not in ("paper", "anchored"):
            raise ValueError("baseline_fit must be 'paper' or 'anchored'")
        if self.beta_at not in ("step", "replay"):
            raise ValueError(f"beta_at must be 'step' or 'replay', got {self.beta_at!r}")
        if self.trajectory_selection not in ("first", "coverage"):
            raise ValueError("trajectory_selection must be 'first' or 'coverage'")
        if self.mcts_pool < 1:
            raise ValueError("mcts_pool must be >= 1")
        if not 0.0 <= self.label_noise < 0.5:
            raise ValueError(f"label_noise must be in [0, 0.5), got {self.label_noise}")

    def to_dict(self) -> dict[str, Any]:
        return _to_json(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ShapingSettings:
        # "labels_cache" (a folder) was a field of saved results before the folder became
        # process configuration (rl.labels.shared_labels); it never changed a result.
        return _from_dict(cls, {k: v for k, v in data.items() if k != "labels_cache"})


@dataclass(frozen=True)
class Settings:
    """One experiment: a method with an observer on a game, over several seeds."""

    game: str = "maze"
    """``"maze"``, ``"catch"`` or ``"wobble"``."""
    protocol: str = "errp-lab"
    """``"errp-lab"`` (ErrP Lab's testbed, :attr:`bdqn`) or ``"authors"`` (the authors' 8x8
    testbed and agent, :attr:`authors`; maze only). See the module docstring."""
    method: str = "no_feedback"
    """One of :data:`METHODS` (see the module docstring)."""
    n_trajectories: int = 20
    """K: labelled MCTS trajectories for the trajectory methods (the paper: 10 and 20)."""
    feedback: FeedbackSettings = field(default_factory=FeedbackSettings)
    """The observer."""
    shaping: ShapingSettings = field(default_factory=ShapingSettings)
    """Reward shaping hyperparameters."""
    bdqn: BDQNSettings = field(default_factory=BDQNSettings)
    """Agent hyperparameters (protocol ``"errp-lab"``)."""
    authors: AuthorsAgentSettings = field(default_factory=AuthorsAgentSettings)
    """Agent hyperparameters (protocol ``"authors"``)."""
    observation: str = "onehot"
    """``onehot`` (one-hot of each symbolic component, concatenated), ``normalised`` (each
    component scaled to [0, 1]) or ``pixels`` (the rendered frame, via a wrapper)."""
    pixel_cell_px: int = 4
    """``pixels`` only: pixels per grid cell of the rendered frame (4: a 40x40 maze frame)."""
    max_episodes: int = 500
    """Episode cap of a run; a run that has not completed by then is reported as not
    completed (its complete episode is censored at the cap), never dropped."""
    success_window: int = 32
    """Success rate = wins over the last this-many episodes (the paper: 32)."""
    stop_at_complete: bool = True
    """End a run at its complete episode (the paper: "training converges and terminates at
    complete episode"); False trains to ``max_episodes``."""
    max_episode_steps: int | None = None
    """Override of the game's registered step limit (None: the registration's, 200 for the
    maze)."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Extra arguments of the env (e.g. a small ``layout``, ``start``, ``target`` for tests)."""
    seeds: tuple[int, ...] = tuple(range(10))
    """RL seeds; each is an independent run (its own env, network, buffer, observer
    randomness and, for trajectory methods, its own MCTS trajectories and labels)."""
    name: str = ""
    """Free-text name of the experiment (for reports); not used by the runs."""

    def __post_init__(self) -> None:
        if self.game not in GAMES:
            raise ValueError(f"game must be one of {GAMES}, got {self.game!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"protocol must be one of {PROTOCOLS}, got {self.protocol!r}")
        if self.protocol == "authors" and self.game != "maze":
            raise ValueError("the authors' protocol is their maze: game must be 'maze'")
        if self.protocol == "authors" and self.env_kwargs:
            raise ValueError("the authors' protocol plays their maze as it is: no env_kwargs")
        if self.observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {OBSERVATIONS}")
        if self.method != "no_feedback" and self.feedback.kind == "none":
            raise ValueError(f"method {self.method!r} needs an observer (feedback.kind != 'none')")
        if self.shaping.label_noise and self.method not in SOFT_Q_METHODS:
            raise ValueError(
                f"shaping.label_noise is J1's label model (methods {', '.join(SOFT_Q_METHODS)}); "
                f"method {self.method!r} fits none"
            )
        if self.method in TRAJECTORY_METHODS and self.n_trajectories < 1:
            raise ValueError("n_trajectories must be >= 1")
        if self.max_episodes < 1 or self.success_window < 1:
            raise ValueError("max_episodes and success_window must be >= 1")
        if not self.seeds:
            raise ValueError("seeds must not be empty")
        if len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"seeds must be distinct, got {self.seeds}")
        # JSON form (tuples -> lists) so that settings equal their round trip.
        object.__setattr__(self, "env_kwargs", _to_json(dict(self.env_kwargs)))
        object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))

    @property
    def label(self) -> str:
        """The method's name in results: ``no_feedback``, ``full_access``, ``robust_20``, ...,
        ``advantage_20_coverage`` (trajectories chosen by coverage), ``advantage_20_beta_replay``
        (beta applied at replay time), ``advantage_20_noise0.2`` (J1 assumes 20 % of the
        labels flipped)."""
        if self.method in TRAJECTORY_METHODS:
            label = f"{self.method}_{self.n_trajectories}"
            if self.method in ("robust", "no_beta") and self.shaping.baseline_fit == "anchored":
                label += "_anchored"
            if self.shaping.trajectory_selection == "coverage":
                label += "_coverage"
            if self.shaping.beta_at == "replay" and self.method != "no_beta":
                label += "_beta_replay"
            if self.shaping.label_noise and self.method in SOFT_Q_METHODS:
                label += f"_noise{self.shaping.label_noise:g}"
            if self.shaping.j1 == "likelihood_sum" and self.method in SOFT_Q_METHODS:
                label += "_j1sum"
            return label
        return self.method

    def with_seeds(self, seeds: tuple[int, ...] | list[int]) -> Settings:
        return dataclasses.replace(self, seeds=tuple(int(s) for s in seeds))

    def replace(self, **changes: Any) -> Settings:
        return dataclasses.replace(self, **changes)

    def batch_key(self) -> str:
        """Runs with equal keys can train in one batched computation (same network shapes
        and agent hyperparameters; the observer and the shaping may differ)."""
        data = {
            "game": self.game,
            "protocol": self.protocol,
            "bdqn": self.bdqn.to_dict() if self.protocol == "errp-lab" else None,
            "authors": self.authors.to_dict() if self.protocol == "authors" else None,
            "observation": self.observation,
            "pixel_cell_px": self.pixel_cell_px,
            "env_kwargs": _to_json(self.env_kwargs),
        }
        return hashlib.sha1(json.dumps(data, sort_keys=True).encode()).hexdigest()[:12]

    def to_dict(self) -> dict[str, Any]:
        data = _to_json(dataclasses.asdict(self))
        data["label"] = self.label
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Settings:
        data = dict(data)
        data.pop("label", None)
        nested = {
            "feedback": FeedbackSettings,
            "shaping": ShapingSettings,
            "bdqn": BDQNSettings,
            "authors": AuthorsAgentSettings,
        }
        for key, sub in nested.items():
            if key in data and isinstance(data[key], dict):
                data[key] = sub.from_dict(data[key])
        return _from_dict(cls, data)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> Settings:
        return cls.from_dict(json.loads(text))


def _to_json(value: Any) -> Any:
    """Tuples to lists, recursively (what ``json.dumps`` would do), for stable equality."""
    if isinstance(value, dict):
        return {str(k): _to_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_to_json(v) for v in value]
    return value
