"""Settings: JSON round trip, validation, labels."""

from __future__ import annotations

import json

import pytest

from rl.settings import BDQNSettings, FeedbackSettings, Settings, ShapingSettings


def test_round_trip_through_json():
    settings = Settings(
        method="robust",
        n_trajectories=10,
        feedback=FeedbackSettings(kind="flip_oracle", accuracy=0.7),
        shaping=ShapingSettings(alpha=0.5),
        bdqn=BDQNSettings(hidden=(32, 32)),
        seeds=(3, 4),
        env_kwargs={"shaped": True},
    )
    data = json.loads(json.dumps(settings.to_dict()))
    assert data["label"] == "robust_10"
    assert Settings.from_dict(data) == settings
    assert Settings.from_json(settings.to_json()) == settings


@pytest.mark.parametrize("noise", [-0.1, 0.5, 0.7])
def test_label_noise_outside_0_to_half_is_refused(noise):
    with pytest.raises(ValueError, match="label_noise"):
        ShapingSettings(label_noise=noise)


def test_unknown_fields_are_refused():
    with pytest.raises(ValueError, match="unknown"):
        Settings.from_dict({"gamee": "maze"})
    with pytest.raises(ValueError, match="unknown"):
        BDQNSettings.from_dict({"lr": 0.1})


@pytest.mark.parametrize(
    "kwargs",
    [
        {"game": "pong"},
        {"method": "magic"},
        {"method": "full_access"},  # needs an observer
        {"seeds": ()},
        {"seeds": (1, 1)},
        {"observation": "audio"},
        # J1's label model on a method that fits no Q_h
        {
            "method": "simple",
            "feedback": FeedbackSettings(kind="flip_oracle"),
            "shaping": ShapingSettings(label_noise=0.2),
        },
    ],
)
def test_invalid_settings(kwargs):
    with pytest.raises(ValueError):
        Settings(**kwargs)


def test_labels():
    oracle = FeedbackSettings(kind="flip_oracle", accuracy=0.9)
    assert Settings().label == "no_feedback"
    assert Settings(method="full_access", feedback=oracle).label == "full_access"
    assert Settings(method="no_beta", feedback=oracle, n_trajectories=20).label == "no_beta_20"
    noisy = ShapingSettings(label_noise=0.2)
    assert (
        Settings(method="advantage", feedback=oracle, shaping=noisy).label
        == "advantage_20_noise0.2"
    )
    assert oracle.label == "oracle_p0.90"
    assert FeedbackSettings(kind="simulated_subject", subject="S03").label == "S03"


def test_batch_key_ignores_method_and_observer():
    a = Settings()
    b = Settings(method="full_access", feedback=FeedbackSettings(kind="flip_oracle"))
    assert a.batch_key() == b.batch_key()
    assert a.batch_key() != Settings(observation="normalised").batch_key()
    assert a.batch_key() != Settings(bdqn=BDQNSettings(gamma=0.9)).batch_key()


def test_every_field_is_documented():
    import ast
    import inspect

    import rl.settings as module

    tree = ast.parse(inspect.getsource(module))
    for cls in (n for n in tree.body if isinstance(n, ast.ClassDef)):
        body = cls.body
        for i, node in enumerate(body):
            if isinstance(node, ast.AnnAssign):
                following = body[i + 1] if i + 1 < len(body) else None
                documented = isinstance(following, ast.Expr) and isinstance(
                    getattr(following, "value", None), ast.Constant
                )
                assert documented, f"{cls.name}.{node.target.id} has no docstring"
