"""Each game's rules as JSON-ready data: the one source the browser study draws from.

The browser study (JavaScript) must draw exactly the maze the Python env plays and label
actions by the same rules, so it reads :func:`game_spec` instead of copying constants::

    python -m games.specs maze            # JSON of one game
    python -m games.specs --all           # {"wobble": ..., "catch": ..., "maze": ...}

Every value here is taken from the env modules and the registration, never restated.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from games import catch, maze, observed_agent, wobble
from games.registration import ENV_IDS, MAX_EPISODE_STEPS, env_id

SPEC_VERSION = 1
"""Bumped whenever the shape of the spec changes, so a cached copy can be detected."""


def _protocol() -> dict[str, float]:
    return {
        "p_err": observed_agent.P_ERR,
        "action_interval_s": observed_agent.ACTION_INTERVAL_S,
        "transition_s": observed_agent.TRANSITION_S,
        "initial_pause_s": observed_agent.INITIAL_PAUSE_S,
    }


def _outcomes() -> dict[str, str]:
    return {
        "correct": "one of the oracle's correct actions",
        "commission": "moves to a wrong cell",
        "omission": "stays in place: a wall or edge bump, or a NOOP when a move was needed",
    }


def _maze_spec() -> dict[str, Any]:
    distances = maze.bfs_distances(maze.LAYOUT, maze.TARGET)
    return {
        "grid": {"rows": len(maze.LAYOUT), "cols": len(maze.LAYOUT[0])},
        "layout": list(maze.LAYOUT),
        "legend": {maze.FREE: "free", maze.WALL: "wall"},
        "start": list(maze.START),
        "target": list(maze.TARGET),
        "actions": list(maze.ACTION_NAMES),
        "action_moves": [list(move) for move in maze.MOVES],
        "observation": ["row", "col"],
        "shortest_path_length": int(distances[maze.START]),
        "rules": [
            "Coordinates are (row, col), row-major, row 0 at the top.",
            "Each action moves the agent one cell; a move into a wall leaves it in place "
            "(a bump, shown as a quick blink of the agent).",
            "Reaching the target wins and ends the episode; reaching the step limit loses.",
            "Correct actions are those on a shortest path (BFS) from the agent to the target.",
        ],
        "rewards": {
            "win": maze.WIN_REWARD,
            "other": 0.0,
            "shaped_option": {
                "step": maze.SHAPED_STEP_REWARD,
                "bump": maze.SHAPED_BUMP_REWARD,
                "default": False,
            },
        },
    }


def _catch_spec() -> dict[str, Any]:
    return {
        "grid": {"rows": catch.N_ROWS, "cols": catch.N_COLS},
        "cart_row": catch.CART_ROW,
        "cart_start_col": catch.CART_START,
        "eggs_per_episode": catch.N_EGGS,
        "steps_per_egg": catch.STEPS_PER_EGG,
        "actions": list(catch.ACTION_NAMES),
        "action_moves": list(catch.CART_MOVES),
        "observation": ["egg_row", "egg_col", "cart_col"],
        "rules": [
            "One egg at a time appears in a uniformly random column of row 0.",
            "Each step the cart moves (NOOP, left, right; it stays at an edge), then the egg "
            "falls one row.",
            "An egg that reaches the cart row has landed: caught if the cart is in its column. "
            "The next egg appears at once; the episode ends when the last egg has landed.",
            "The correct action moves the cart towards the egg's column, NOOP under it; "
            "under the egg at an edge, pushing into the edge looks like NOOP and is correct.",
        ],
        "rewards": {"catch": catch.CATCH_REWARD, "miss": catch.MISS_REWARD, "other": 0.0},
    }


def _wobble_spec() -> dict[str, Any]:
    return {
        "grid": {"rows": 1, "cols": wobble.N_CELLS},
        "cursor_start": wobble.CURSOR_START,
        "target_distance": [1, wobble.MAX_TARGET_DISTANCE],
        "targets_per_episode": wobble.N_TARGETS,
        "actions": list(wobble.ACTION_NAMES),
        "action_moves": list(wobble.CURSOR_MOVES),
        "observation": ["cursor", "target"],
        "rules": [
            "A cursor and a target on a line of cells; the cursor moves one cell per step "
            "and stays at an edge.",
            "A target appears 1 to 3 cells from the cursor (uniformly among those cells on "
            "the line); when the cursor reaches it, a new one appears with the cursor in place.",
            "The episode ends when the last target is reached or at the step limit.",
            "The correct action moves towards the target.",
        ],
        "rewards": {"target": wobble.TARGET_REWARD, "other": 0.0},
    }


_BUILDERS = {"wobble": _wobble_spec, "catch": _catch_spec, "maze": _maze_spec}


def game_spec(game: str) -> dict[str, Any]:
    """The rules, geometry and constants of one game as JSON-serialisable data.

    Parameters
    ----------
    game : str
        ``"wobble"``, ``"catch"`` or ``"maze"``.

    Returns
    -------
    spec : dict
        Keys common to every game: ``spec_version``, ``game``, ``env_id``, ``grid``
        (``rows``, ``cols``), ``actions`` (names in action-index order), ``action_moves``,
        ``observation`` (field names), ``rules`` (sentences), ``rewards``,
        ``max_episode_steps`` (``None`` where the episode length is fixed), ``outcomes`` and
        ``protocol`` (the recording protocol's error rate and timings). Maze adds
        ``layout`` (row strings, ``"1"`` free, ``"0"`` wall), ``legend``, ``start``,
        ``target`` and ``shortest_path_length``.
    """
    spec: dict[str, Any] = {
        "spec_version": SPEC_VERSION,
        "game": game,
        "env_id": env_id(game),
        "max_episode_steps": MAX_EPISODE_STEPS[game],
    }
    spec.update(_BUILDERS[game]())
    spec["outcomes"] = _outcomes()
    spec["protocol"] = _protocol()
    return spec


def all_specs() -> dict[str, dict[str, Any]]:
    """:func:`game_spec` of every game, keyed by game name."""
    return {game: game_spec(game) for game in ENV_IDS}


def main(argv: list[str] | None = None) -> int:
    """Command line: print one game's spec (or all) as JSON on stdout."""
    parser = argparse.ArgumentParser(
        prog="python -m games.specs",
        description="Print the rules and layout of an ErrP Lab game as JSON "
        "(the data the browser study draws the game from).",
    )
    parser.add_argument("game", nargs="?", choices=tuple(ENV_IDS), help="game to describe")
    parser.add_argument("--all", action="store_true", help="print every game, keyed by name")
    parser.add_argument("--indent", type=int, default=2, help="JSON indent (default 2)")
    args = parser.parse_args(argv)
    if args.all == (args.game is not None):
        parser.error("give exactly one of GAME or --all")
    data = all_specs() if args.all else game_spec(args.game)
    json.dump(data, sys.stdout, indent=args.indent)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
