"""The shaping of an experiment's method for one seed (:func:`make_shaper`), and the seed
streams every trainer draws its randomness from (:func:`seed_streams`).

Shared by both trainers (:mod:`rl.experiment`, :mod:`rl.authors_bdqn`) and the rig's live
training, so a method means the same everywhere.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rl.envs import state_nvec
from rl.feedback import FeedbackSource, make_feedback
from rl.labels import labelled_trajectories
from rl.settings import TRAJECTORY_METHODS, Settings
from rl.shaping import (
    FullAccessShaper,
    NoShaping,
    RewardModelShaper,
    Shaper,
    fit_robust,
    fit_simple,
    random_transitions,
    terminal_states,
)

FULL_ACCESS_FRESH_EPOCHS = 16
"""Full access with a simulated subject: fresh EEG epochs per distinct pair before its
decoded labels are re-drawn (see :class:`rl.feedback.SimulatedSubjectFeedback`)."""


def seed_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    names = ("env", "buffer", "feedback", "labels", "random_transitions", "reward_model", "simple")
    return dict(
        zip(names, np.random.SeedSequence([int(seed), 20210]).spawn(len(names)), strict=True)
    )


AUTHORS_ERRP_REWARD = -0.75
"""Full access on the authors' protocol: the reward of a step whose label is an ErrP (their
``reward = -0.75``, the value of their invalid move)."""


_NO_RANDOM_TRANSITIONS = (
    np.zeros((0, 2), np.int64),
    np.zeros(0, np.int64),
    np.zeros((0, 2), np.int64),
    np.zeros(0, np.float32),
)


def _gamma(settings: Settings) -> float:
    """The agent's discount under the settings' protocol (r_a and J2 use it)."""
    return settings.authors.gamma if settings.protocol == "authors" else settings.bdqn.gamma


def make_shaper(
    settings: Settings, seed: int, n_actions: int, feedback: FeedbackSource | None = None
) -> Shaper:
    """The shaping of ``settings.method`` for one seed (labelling and reward fitting
    included, for the trajectory methods).

    ``feedback``, when given, is the observer instead of the one ``settings.feedback``
    describes (a live rig source: :mod:`rig.live_train`)."""
    streams = seed_streams(seed)
    method = settings.method
    if method == "no_feedback":
        return NoShaping()
    fresh = FULL_ACCESS_FRESH_EPOCHS if method == "full_access" else None
    if feedback is None:
        feedback = make_feedback(
            settings.feedback,
            np.random.default_rng(streams["feedback"]),
            fresh_epochs_per_pair=fresh,
        )
    if method == "full_access":
        if settings.protocol == "authors":
            return FullAccessShaper(
                feedback,
                settings.shaping.full_access_penalty,
                replace_with=AUTHORS_ERRP_REWARD,
                label_terminal=settings.shaping.full_access_terminal,
            )
        return FullAccessShaper(feedback, settings.shaping.full_access_penalty)
    assert method in TRAJECTORY_METHODS
    data = labelled_trajectories(settings, seed, feedback, streams["labels"])
    nvec = state_nvec(settings)
    model_seed = int(streams["reward_model"].generate_state(1)[0])
    info: dict[str, Any] = {
        "n_trajectories": len(data.trajectories),
        "n_labelled": data.n_saps,
        "label_accuracy": data.label_accuracy(),
        "mcts_attempted": data.n_attempted,
    }
    if method == "simple":
        model = fit_simple(
            data,
            nvec,
            n_actions,
            settings.shaping,
            model_seed,
            np.random.default_rng(streams["simple"]),
        )
        info.update(model.info)
        shaper: Shaper = RewardModelShaper(model.aux_reward, settings.shaping, True, feedback)
    elif method == "advantage":
        robust = fit_robust(
            data,
            _NO_RANDOM_TRANSITIONS,  # t cancels in the advantage: J2 is not fitted
            nvec,
            n_actions,
            settings.shaping,
            _gamma(settings),
            model_seed,
            use_baseline=False,
            terminal=terminal_states(settings),
        )
        info.update(robust.info)
        shaper = RewardModelShaper(robust.advantage_reward, settings.shaping, True, feedback)
    else:
        d_r = random_transitions(
            settings,
            settings.shaping.n_random_transitions,
            np.random.default_rng(streams["random_transitions"]),
        )
        robust = fit_robust(
            data,
            d_r,
            nvec,
            n_actions,
            settings.shaping,
            _gamma(settings),
            model_seed,
            use_baseline=method != "no_baseline",
            terminal=terminal_states(settings),
        )
        info.update(robust.info)
        shaper = RewardModelShaper(
            robust.aux_reward, settings.shaping, method != "no_beta", feedback
        )
    shaper.info = info
    return shaper
