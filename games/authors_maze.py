"""The authors' RL testbed: their 8x8 ``Qmaze``, as a Gymnasium env.

The paper's full-access curves come from the authors' public script
(``meagmohit/errp_decode``, ``motivation_results/rl_errp.py``), which does not play the 10x10
:mod:`games.maze` episode from a fixed start. This module is that testbed, rule for rule, so
that ErrP Lab's ``protocol = "authors"`` (:mod:`rl.authors_bdqn`) can be compared with their
published runs (:mod:`rl.published`). Their code is not copied: the rules below are
re-implemented from its description and checked against their class's behaviour along a long
random walk (``tests/games/test_authors_maze.py``).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from games.maze import LAYOUT as PAPER_LAYOUT
from games.maze import MazeEnv
from games.rendering import DEFAULT_CELL_PX

AUTHORS_LAYOUT: tuple[str, ...] = tuple(row[1:9] for row in PAPER_LAYOUT[1:8]) + ("00000001",)
"""The ``maze`` array of the authors' script (``"1"`` free): the interior of the paper's
10x10 maze, except the bottom row, where only the target column is free."""
AUTHORS_TARGET: tuple[int, int] = (7, 7)
"""Their target: the bottom-right cell (``Qmaze.target = (nrows - 1, ncols - 1)``)."""
AUTHORS_DEFAULT_START: tuple[int, int] = (0, 0)
"""``Qmaze``'s default ``rat`` cell, where the paper's MCTS trajectories start."""

WIN_REWARD = 1.0
"""Reward of the step that reaches the target."""
REVISIT_REWARD = -0.25
"""Reward of a step that ends on a cell visited before in this episode. The current cell is
marked visited *before* the move, so a bump into a wall (no move) also earns this."""
INVALID_REWARD = -0.75
"""Their reward of an invalid move; unreachable in their order of checks (a bump is a
revisit), kept as the value full access substitutes for a decoded ErrP."""
MOVE_REWARD = -0.04
"""Reward of a valid move onto a cell not visited yet in this episode."""
LOSE_FRACTION = 0.5
"""The episode is lost once its total reward drops below ``-LOSE_FRACTION * n_cells``
(``Qmaze.min_reward = -0.5 * maze.size``: -32 on 8x8)."""

FREE_MARK, WALL_MARK, AGENT_MARK = 1.0, 0.0, 0.5
"""Cell values of the observation canvas (``Qmaze.draw_env``)."""


class AuthorsMazeEnv(MazeEnv):
    """The authors' 8x8 maze with dense rewards and a random start cell.

    ## Description
    The agent walks the 8x8 maze of :data:`AUTHORS_LAYOUT` to the bottom-right target
    :data:`AUTHORS_TARGET`. Every episode starts on a cell drawn uniformly among the free
    cells other than the target (``random.choice(qmaze.free_cells)`` in their training loop),
    unless ``start`` fixes it.

    ## Action Space
    ``Discrete(4)``, their order and ours: 0 Up, 1 Right, 2 Left, 3 Down.

    ## Observation Space
    ``observation="canvas"`` (default): ``Box(0, 1, (64,), float32)``, the 64 cells row-major,
    free 1.0, wall 0.0, agent 0.5 (``Qmaze.observe``). ``observation="cell"``:
    ``MultiDiscrete([8, 8])``, the agent's ``(row, col)``, as :class:`games.maze.MazeEnv`
    (what the reward models and MCTS of :mod:`rl.shaping` read).

    ## Rewards
    In their order of checks (``Qmaze.get_reward``): +1 on reaching the target; -0.25 when
    the new cell was visited before in this episode (a wall bump included); -0.04 for any
    other move. (-0.75 for an invalid move comes after the revisit check and is never given.)

    ## Episode End
    - Termination, won: the target is reached.
    - Termination, lost: the episode's total reward is below -32 (checked first).
    No time limit is registered (their loop has none).

    ## Information
    ``"bumped"``, ``"round_over"`` (= terminated), ``"won"``, ``"lost"``, ``"revisit"``,
    ``"total_reward"``.

    ## Oracle
    As :class:`games.maze.MazeEnv`: the actions on a shortest path. On this layout every free
    cell has exactly one, and it is the entry of their ``opt_maze`` table.

    ## Version History
    - v0: their ``Qmaze`` of ``rl_errp.py``.
    """

    game: ClassVar[str] = "maze"

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        start: tuple[int, int] | None = None,
        observation: str = "canvas",
        cell_px: int = DEFAULT_CELL_PX,
    ) -> None:
        if observation not in ("canvas", "cell"):
            raise ValueError(f"observation must be 'canvas' or 'cell', got {observation!r}")
        super().__init__(
            render_mode,
            layout=AUTHORS_LAYOUT,
            start=AUTHORS_DEFAULT_START if start is None else start,
            target=AUTHORS_TARGET,
            cell_px=cell_px,
        )
        self.random_start = start is None
        self.observation_mode = observation
        cells = self.n_rows * self.n_cols
        self.min_reward = -LOSE_FRACTION * cells
        self.free_cells: tuple[int, ...] = tuple(
            c
            for c in range(cells)
            if self.layout[c // self.n_cols][c % self.n_cols] == "1" and c != self._target_cell
        )
        """Start cells, row-major (their ``free_cells`` without the target)."""
        base = np.array(
            [FREE_MARK if ch == "1" else WALL_MARK for row in self.layout for ch in row],
            dtype=np.float32,
        )
        self._canvases = np.repeat(base[None, :], cells, axis=0)
        self._canvases[np.arange(cells), np.arange(cells)] = AGENT_MARK
        if observation == "canvas":
            self.observation_space = spaces.Box(0.0, 1.0, (cells,), dtype=np.float32)
        self._visited: set[int] = set()
        self.total_reward = 0.0

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode on a random free cell (or ``start``, or ``options["start"]``).

        Returns
        -------
        observation : ndarray, shape (64,) float32 (canvas) or (2,) int64 (cell)
        info : dict
        """
        super().reset(seed=seed)
        if options and options.get("start") is not None:
            self._set_state(tuple(int(v) for v in options["start"]))
        elif self.random_start:
            self._cell = self.free_cells[int(self.np_random.integers(len(self.free_cells)))]
        self._visited = set()
        self.total_reward = 0.0
        return self._observe(), {"bumped": False, "round_over": False, "won": False}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One move by ``Qmaze.act``: mark the cell visited, move (or bump), reward, status.

        Returns
        -------
        observation : ndarray
        reward : float
        terminated : bool
            Won (target) or lost (total reward below -32).
        truncated : bool
            Always False.
        info : dict
        """
        action = int(action)
        if not 0 <= action < 4:
            self._check_action(action)
        cell = self._cell
        self._visited.add(cell)
        nxt = self._next_cell[cell][action]
        bumped = nxt == cell
        self._cell = nxt
        self._bumped = bumped
        revisit = nxt in self._visited
        if nxt == self._target_cell:
            reward = WIN_REWARD
        elif revisit:
            reward = REVISIT_REWARD
        elif bumped:  # pragma: no cover - a bump always lands on a visited cell
            reward = INVALID_REWARD
        else:
            reward = MOVE_REWARD
        self.total_reward += reward
        lost = self.total_reward < self.min_reward
        won = not lost and nxt == self._target_cell
        terminated = won or lost
        info = {
            "bumped": bumped,
            "round_over": terminated,
            "won": won,
            "lost": lost,
            "revisit": revisit,
            "total_reward": self.total_reward,
        }
        return self._observe(), reward, terminated, False, info

    # ------------------------------------------------------------------ observations
    @property
    def cell(self) -> int:
        """The agent's cell, ``row * 8 + col``."""
        return self._cell

    def next_cell(self, cell: int, action: int) -> int:
        """Where ``action`` leads from ``cell`` (the same cell for a bump)."""
        return self._next_cell[cell][action]

    def canvas(self, cell: int | None = None) -> np.ndarray:
        """The 64-cell observation of the agent on ``cell`` (default: where it is)."""
        return self._canvases[self._cell if cell is None else cell].copy()

    @property
    def canvases(self) -> np.ndarray:
        """Canvas of every cell, shape (64, 64): row ``c`` is the agent on cell ``c``."""
        return self._canvases

    def _observe(self) -> np.ndarray:
        if self.observation_mode == "canvas":
            return self._canvases[self._cell].copy()
        return self._observations[self._cell].copy()
