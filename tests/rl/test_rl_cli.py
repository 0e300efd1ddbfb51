"""The errp rl / errp reproduce command lines."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import pytest

from errp.cli import build_parser
from rl.cli import build_settings


def _args(*argv):
    return build_parser().parse_args(["rl", *argv])


def test_help_lists_rl_and_reproduce_without_importing_torch():
    code = (
        "import sys; from errp.cli import build_parser; build_parser().format_help(); "
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    text = build_parser().format_help()
    assert "rl" in text and "reproduce" in text


def test_shaping_options_reach_the_methods_they_apply_to():
    settings = build_settings(
        _args(
            "--method", "full_access,advantage", "--feedback", "oracle",
            "--selection", "coverage", "--label-noise", "0.2", "--beta-at", "replay",
        )
    )  # fmt: skip
    assert [s.label for s in settings] == [
        "full_access",
        "advantage_20_coverage_beta_replay_noise0.2",
    ]
    assert settings[0].shaping.label_noise == 0.0  # full access fits no J1
    with pytest.raises(ValueError, match="label_noise"):
        build_settings(_args("--method", "advantage", "--label-noise", "0.7"))


def test_build_settings_sweeps_over_the_product():
    args = _args(
        "--method", "robust,simple", "--subject", "S01,S02", "--trajectories", "10", "--seeds", "2"
    )
    settings = build_settings(args)
    assert [s.label for s in settings] == ["robust_10", "robust_10", "simple_10", "simple_10"]
    assert {s.feedback.subject for s in settings} == {"S01", "S02"}
    assert all(s.seeds == (0, 1) for s in settings)
    oracle = build_settings(
        _args("--method", "full_access", "--feedback", "oracle", "--accuracy", "0.6,0.9")
    )
    assert [s.feedback.accuracy for s in oracle] == [0.6, 0.9]
    assert build_settings(_args())[0].feedback.kind == "none"


def test_rl_command_runs_a_settings_file(tiny, tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text(tiny(max_episodes=3, seeds=(0, 1)).to_json())
    args = _args(
        "--settings", str(path), "--json", "--workers", "1", "--out", str(tmp_path / "out")
    )
    assert args.func(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["n_runs"] == 2 and summary["label"] == "no_feedback"
    assert (tmp_path / "out" / "result.json").exists()
    assert (tmp_path / "out" / "episodes.csv").exists()


def test_reproduce_parser():
    args = build_parser().parse_args(["reproduce", "--quick", "--out", "x"])
    assert isinstance(args, argparse.Namespace) and args.quick and args.out == "x"


def test_rl_on_the_authors_protocol_prints_medians_and_completion_rate(capsys):
    args = _args(
        "--protocol", "authors", "--method", "no_feedback", "--seeds", "1",
        "--max-episodes", "2", "--json", "--workers", "1",
    )  # fmt: skip
    assert args.func(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["protocol"] == "authors" and summary["n_runs"] == 1
    assert summary["completion_rate"] == 0.0
    assert {"median", "median_low", "median_high"} <= set(summary["complete_episode"])
    assert summary["first_win_episode"]["mean"] is not None


def test_reproduce_defaults_to_the_authors_protocol_and_checks_the_seed_list():
    parser = build_parser()
    args = parser.parse_args(["reproduce", "--out", "x", "--quick"])
    assert args.protocol == "authors"
    bad = parser.parse_args(["reproduce", "--out", "x", "--seed-list", "1,b"])
    assert bad.func(bad) == 2
