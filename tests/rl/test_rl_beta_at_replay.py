"""Beta at replay time (``ShapingSettings.beta_at = "replay"``, beyond the paper): the replay
keeps r_e and r_a apart and the learner reads r_e + beta(e_now) r_a, instead of the paper's
r_e + beta(e_played) r_a baked into the stored reward."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from games.sap import SAP
from rl.authors_bdqn import _Replay, _stored_rewards
from rl.buffers import BatchedReplayBuffer
from rl.experiment import train
from rl.feedback import FlipOracle
from rl.settings import FeedbackSettings, Settings, ShapingSettings
from rl.shaping import RewardModelShaper, beta

SAP_ = SAP("maze", 0, 0, (1, 1), 3, (2, 1), "correct")


def constant_aux(value: float):
    return lambda states, actions, next_states, terminated: np.full(len(states), value)


def shaper(beta_at: str, use_beta: bool = True) -> RewardModelShaper:
    oracle = FlipOracle(1.0, np.random.default_rng(0))
    return RewardModelShaper(constant_aux(0.5), ShapingSettings(beta_at=beta_at), use_beta, oracle)


def test_at_replay_the_shaper_stores_the_parts_and_weighs_them_by_the_current_episode():
    at_replay = shaper("replay")
    assert at_replay.reward_parts(SAP_, -0.04, False, 10) == (-0.04, 0.5)
    assert at_replay.replay_weight(10) == pytest.approx(beta(10, ShapingSettings()))
    assert at_replay.replay_weight(200) < at_replay.replay_weight(10)
    assert at_replay.diagnostics()["aux_reward_mean"] == 0.5  # still counted


def test_at_step_the_paper_bakes_beta_of_the_played_episode_into_the_reward():
    at_step = shaper("step")
    stored, aux = at_step.reward_parts(SAP_, -0.04, False, 10)
    assert aux == 0.0 and stored == pytest.approx(-0.04 + beta(10, ShapingSettings()) * 0.5)
    assert at_step.replay_weight(10) == 0.0
    no_beta = shaper("replay", use_beta=False)  # beta = 1 either way
    assert no_beta.reward_parts(SAP_, -0.04, False, 10) == (pytest.approx(0.46), 0.0)


def test_the_authors_learner_reads_reward_plus_current_beta_times_aux():
    replay = _Replay(8)
    replay.add(0, 1, -0.04, 2, False, aux=0.5)
    replay.add(2, 3, 1.0, 5, True, aux=-0.25)
    pick = np.array([0, 1])
    run = SimpleNamespace(replay=replay, shaper=shaper("replay"), episode=40)
    w = beta(40, ShapingSettings())
    np.testing.assert_allclose(_stored_rewards(run, pick), [-0.04 + w * 0.5, 1.0 - w * 0.25])
    run.shaper = shaper("step")
    np.testing.assert_array_equal(_stored_rewards(run, pick), [-0.04, 1.0])


def test_the_batched_replay_adds_each_members_weighted_aux_when_read():
    rngs = [np.random.default_rng(i) for i in range(2)]
    buffer = BatchedReplayBuffer(2, 4, (3,), rngs)
    for member in (0, 1):
        buffer.add(member, np.zeros(3), 0, 0.25, np.ones(3), False, aux=1.0)
    np.testing.assert_array_equal(buffer.rewards_now(1), [[0.25], [0.25]])  # no weight yet
    buffer.aux_weight[:] = [2.0, 0.5]
    np.testing.assert_allclose(buffer.rewards_now(1), [[2.25], [0.75]])
    np.testing.assert_allclose(buffer.sample(3)["rewards"], [[2.25] * 3, [0.75] * 3])
    data, _valid = buffer.contents()
    np.testing.assert_allclose(data["rewards"], [[2.25], [0.75]])
    buffer.keep_members([1])
    np.testing.assert_allclose(buffer.rewards_now(1), [[0.75]])


def small_shaping(**changes) -> ShapingSettings:
    return ShapingSettings(epochs=20, n_random_transitions=100, **changes)


@pytest.mark.parametrize("protocol", ["authors", "errp-lab"])
def test_a_run_with_beta_at_replay_is_named_and_deterministic(protocol, tiny):
    common = {
        "method": "advantage",
        "n_trajectories": 2,
        "feedback": FeedbackSettings(kind="flip_oracle", accuracy=0.9),
        "shaping": small_shaping(beta_at="replay"),
        "seeds": (1,),
    }
    if protocol == "authors":
        settings = Settings(protocol="authors", max_episodes=3, **common)
    else:
        settings = tiny(max_episodes=8, **common)
    assert settings.label == "advantage_2_beta_replay"
    first, again = train(settings), train(settings)
    assert first.runs[0].returns == again.runs[0].returns
    assert first.runs[0].queries > 0
    step = train(settings.replace(shaping=small_shaping()))
    assert step.settings.label == "advantage_2"
    assert step.runs[0].queries == first.runs[0].queries  # the same labels either way


def test_beta_at_must_be_step_or_replay():
    with pytest.raises(ValueError, match="beta_at"):
        ShapingSettings(beta_at="later")
