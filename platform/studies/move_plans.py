"""The study's maze: the game spec from :mod:`games`, validation, and the agent's move plans.

Everything the browser draws and everything the analysis judges by comes from the games
package: the layout/start/target/colours from the maze's exported spec, and the agent's moves
from :class:`games.observed_agent.ObservedAgent` playing the real Gymnasium env, whose oracle
gives each move's outcome (``correct``, ``commission``, ``omission`` = wall bump). The server
draws the whole plan of a session once, stores it, and sends the browser only what it must
show (the cells), never the outcomes.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np


def maze_spec() -> dict:
    """The maze's rules and looks as plain data, from :func:`games.specs.game_spec`.

    That spec is the single source shared with the env: layout, start, target, action names.
    The colours are the games' own palette (the spec's ``colours`` when it carries them, else
    :data:`games.rendering.COLOURS`), normalised to ``#rrggbb`` strings.
    """
    from games import rendering
    from games.specs import game_spec

    spec = dict(game_spec("maze"))
    colours = spec.get("colours") or rendering.COLOURS
    spec["colours"] = {name: _hex(value) for name, value in dict(colours).items()}
    spec["layout"] = [str(row) for row in spec["layout"]]
    spec["start"] = [int(v) for v in spec["start"]]
    spec["target"] = [int(v) for v in spec["target"]]
    return spec


def _hex(colour) -> str:
    if isinstance(colour, str):
        return colour
    r, g, b = (int(v) for v in colour[:3])
    return f"#{r:02x}{g:02x}{b:02x}"


def validate_maze(maze: dict) -> dict:
    """Check a study's maze (``{"layout": [...], "start": [r, c], "target": [r, c]}``).

    The env itself validates it (rectangular, only ``0``/``1``, start and target free, target
    reachable), so a maze that the study accepts is one the game can play.

    Raises
    ------
    ValueError
        With a message naming the problem.
    """
    from games.maze import MazeEnv

    if not isinstance(maze, dict):
        raise ValueError("maze must be an object with layout, start and target")
    missing = {"layout", "start", "target"} - set(maze)
    if missing:
        raise ValueError(f"maze lacks {sorted(missing)}")
    layout = maze["layout"]
    if not isinstance(layout, list) or not all(isinstance(row, str) for row in layout):
        raise ValueError("maze layout must be a list of strings of 0 (wall) and 1 (free)")
    if not 3 <= len(layout) <= 30 or not 3 <= len(layout[0]) <= 30:
        raise ValueError("maze layout must have 3 to 30 rows and columns")
    cells = []
    for name in ("start", "target"):
        value = maze[name]
        if not (isinstance(value, list | tuple) and len(value) == 2):
            raise ValueError(f"maze {name} must be [row, col]")
        cells.append((int(value[0]), int(value[1])))
    MazeEnv(layout=layout, start=cells[0], target=cells[1])
    return {"layout": list(layout), "start": list(cells[0]), "target": list(cells[1])}


def _maze_env(maze: dict, max_moves: int):
    import games

    return games.make(
        "maze",
        layout=tuple(maze["layout"]),
        start=tuple(maze["start"]),
        target=tuple(maze["target"]),
        max_episode_steps=int(max_moves),
    )


def trial_moves(
    maze: dict, *, p_correct: float, max_moves: int, seed: Sequence[int] | int, env=None
) -> list[dict]:
    """The agent's moves in one trial: one episode of the maze from the start cell.

    The episode ends when the agent reaches the target or after ``max_moves`` moves.

    Parameters
    ----------
    maze : dict
        ``layout``, ``start``, ``target``.
    p_correct : float
        Probability of a correct move (the agent errs with ``1 - p_correct``, uniformly among
        the wrong actions, wall bumps included).
    max_moves : int
        Upper bound on the number of moves.
    seed : int or sequence of int
        Entropy for :class:`numpy.random.SeedSequence` (e.g. ``[session_seed, instance,
        trial]``).
    env : gymnasium.Env or None
        A maze env made for ``maze`` and ``max_moves`` to reuse (it is reset with the trial's
        seed; building one costs more than the episode); a new one when None.

    Returns
    -------
    moves : list of dict
        ``{"action", "from": [r, c], "to": [r, c], "outcome"}``; ``from == to`` is a wall bump.
    """
    from games.observed_agent import iter_observation

    own_env = env is None
    if own_env:
        env = _maze_env(maze, max_moves)
    entropy = [int(seed)] if isinstance(seed, int) else [int(v) for v in seed]
    agent_seed = int(np.random.SeedSequence(entropy).generate_state(1, dtype=np.uint64)[0] >> 1)
    moves: list[dict] = []
    try:
        stream = iter_observation("maze", p_err=1.0 - float(p_correct), seed=agent_seed, env=env)
        for sap, _ in itertools.islice(stream, int(max_moves)):
            if sap.episode > 0:
                break
            moves.append(
                {
                    "action": int(sap.action),
                    "from": [int(v) for v in sap.state],
                    "to": [int(v) for v in sap.next_state],
                    "outcome": sap.outcome,
                }
            )
    finally:
        if own_env:
            env.close()
    return moves


def session_plan(
    *,
    maze: dict,
    intervals_s: Sequence[float],
    order: Sequence[int],
    trials_per_instance: int,
    p_correct: float,
    max_moves: int,
    practice_moves: int,
    seed: int,
) -> dict:
    """Every move a participant will see, drawn once for the session.

    Returns
    -------
    plan : dict
        ``{"practice": [move, ...], "instances": [{"interval_s", "trials": [[move, ...], ...]},
        ...]}`` with instances in the participant's (counterbalanced) order.
    """
    practice = (
        trial_moves(maze, p_correct=p_correct, max_moves=practice_moves, seed=[seed, 999])
        if practice_moves > 0
        else []
    )
    instances = []
    env = _maze_env(maze, max_moves)  # one for every trial: a plan per consent, on the hot path
    try:
        for position, interval_index in enumerate(order):
            trials = [
                trial_moves(
                    maze,
                    p_correct=p_correct,
                    max_moves=max_moves,
                    seed=[seed, position, trial],
                    env=env,
                )  # fmt: skip
                for trial in range(int(trials_per_instance))
            ]
            instances.append({"interval_s": float(intervals_s[interval_index]), "trials": trials})
    finally:
        env.close()
    return {"practice": practice, "instances": instances}


def counterbalanced_order(n_intervals: int, index: int) -> tuple[int, list[int]]:
    """The ``index``-th participant's order of the instances: all permutations in turn.

    Returns
    -------
    permutation : int
        Which of the ``n!`` permutations (``index mod n!``).
    order : list of int
        Indices into the study's intervals.
    """
    permutations = list(itertools.permutations(range(int(n_intervals))))
    which = int(index) % len(permutations)
    return which, list(permutations[which])
