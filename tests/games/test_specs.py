"""The JSON game specs are the browser study's single source: they must match the envs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym

import games
from games.specs import all_specs, game_spec, main

REPO = Path(__file__).resolve().parents[2]


def test_spec_survives_a_json_round_trip(game):
    spec = game_spec(game)
    assert json.loads(json.dumps(spec)) == spec


def test_spec_names_the_env_its_actions_and_limits(game):
    spec = game_spec(game)
    env = gym.make(spec["env_id"])
    assert spec["game"] == game == env.unwrapped.game
    assert spec["actions"] == list(env.unwrapped.action_names)
    assert len(spec["action_moves"]) == env.action_space.n
    assert spec["observation"] == list(env.unwrapped.observation_names)
    assert spec["max_episode_steps"] == env.spec.max_episode_steps
    assert set(spec["outcomes"]) == {"correct", "commission", "omission"}
    assert spec["protocol"] == {
        "p_err": 0.2,
        "action_interval_s": 1.5,
        "transition_s": 0.1,
        "initial_pause_s": 10.0,
    }
    env.close()


def test_maze_spec_draws_exactly_the_env_maze():
    spec = game_spec("maze")
    env = games.make("maze")
    obs, _ = env.reset(seed=0)
    unwrapped = env.unwrapped
    assert spec["layout"] == list(unwrapped.layout)
    assert spec["grid"] == {"rows": unwrapped.n_rows, "cols": unwrapped.n_cols}
    assert spec["start"] == list(obs) == [1, 1]
    assert spec["target"] == list(unwrapped.target) == [8, 8]
    assert spec["shortest_path_length"] == unwrapped.shortest_path_length() == 30
    # The moves in the spec, applied to the layout, agree with the env cell by cell.
    for row, line in enumerate(spec["layout"]):
        for col, char in enumerate(line):
            if char != "1":
                continue
            for action, (d_row, d_col) in enumerate(spec["action_moves"]):
                unwrapped.set_state((row, col))
                stepped = tuple(int(v) for v in env.step(action)[0])
                free = spec["layout"][row + d_row][col + d_col] == "1"
                assert stepped == ((row + d_row, col + d_col) if free else (row, col))
    env.close()


def test_all_specs_covers_every_game():
    assert set(all_specs()) == set(games.ENV_IDS)


def test_cli_prints_the_spec_as_json(capsys):
    assert main(["maze"]) == 0
    assert json.loads(capsys.readouterr().out) == game_spec("maze")


def test_python_dash_m_games_specs_works():
    done = subprocess.run(
        [sys.executable, "-m", "games.specs", "catch", "--indent", "0"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    assert json.loads(done.stdout)["grid"] == {"rows": 10, "cols": 10}
