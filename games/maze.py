"""Maze: the 2-D navigation game of the paper, on the authors' original 10x10 layout."""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from games.oracle import GridGameEnv
from games.rendering import COLOURS, DEFAULT_CELL_PX, Sprites, ansi_lines, cell_frame, paint

LAYOUT: tuple[str, ...] = (
    "0000000000",
    "0101111100",
    "0111001000",
    "0000111000",
    "0111100010",
    "0100011110",
    "0101110010",
    "0111011010",
    "0011100010",
    "0000000000",
)
"""The original experiments' maze, row-major: ``"1"`` free, ``"0"`` wall."""
FREE, WALL = "1", "0"
START: tuple[int, int] = (1, 1)
"""Start cell ``(row, col)``."""
TARGET: tuple[int, int] = (8, 8)
"""Target cell ``(row, col)``, drawn as a plus sign."""

UP, RIGHT, LEFT, DOWN = 0, 1, 2, 3
ACTION_NAMES: tuple[str, ...] = ("up", "right", "left", "down")
"""Action names in the authors' order."""
MOVES: tuple[tuple[int, int], ...] = ((-1, 0), (0, 1), (0, -1), (1, 0))
"""``(d_row, d_col)`` of each action, in action order."""

MAX_EPISODE_STEPS = 200
"""Registered step limit (truncation = lose), 6.7x the 30-step shortest path. A uniformly random
walk still wins only about 1 time in 2000 within it, so the reward stays as sparse as the
paper's win/lose result, while an agent that errs one action in five wins in about 41 steps
(at most 69 in 486 seeded episodes).
100 steps would be sparser still, but then the paper's MCTS (all values 0 until a first win)
needed more than 20000 trajectories to find a first win for half of the seeds tried, against
about 100 with 200 steps; one limit serves both, so "lose" means the same everywhere."""

WIN_REWARD = 1.0
AGENT_STATE_INDEX: tuple[int, ...] = (0, 1)
"""Which components of the symbolic state are the agent's position (its row and column)."""
SHAPED_STEP_REWARD = -0.01
"""Shaped variant only: reward of a step that neither wins nor bumps."""
SHAPED_BUMP_REWARD = -0.1
"""Shaped variant only: reward of a step that bumps into a wall."""


def bfs_distances(layout: Sequence[str], target: tuple[int, int]) -> np.ndarray:
    """Shortest-path distance (in moves) from every cell to ``target``.

    Parameters
    ----------
    layout : sequence of str, shape (rows,) of length-cols strings
        ``"1"`` free, ``"0"`` wall.
    target : tuple of int
        ``(row, col)`` of the target, a free cell.

    Returns
    -------
    distances : ndarray of int64, shape (rows, cols)
        ``-1`` for walls and for free cells from which the target cannot be reached.
    """
    rows, cols = len(layout), len(layout[0])
    distances = np.full((rows, cols), -1, dtype=np.int64)
    distances[target] = 0
    frontier = deque([target])
    while frontier:
        row, col = frontier.popleft()
        for d_row, d_col in MOVES:
            r, c = row + d_row, col + d_col
            if 0 <= r < rows and 0 <= c < cols and layout[r][c] == FREE and distances[r, c] < 0:
                distances[r, c] = distances[row, col] + 1
                frontier.append((r, c))
    return distances


class MazeEnv(GridGameEnv):
    """Reach the fixed target of a 10x10 maze; the only reward is the result.

    ## Description
    The agent walks through the maze of the paper's experiments (layout, start and target in
    :data:`LAYOUT`, :data:`START`, :data:`TARGET`) one cell per step. A move into a wall
    leaves the agent in place; the display shows this as a quick blink of the agent
    (``info["bumped"]`` is True, and the next ``rgb_array`` frame draws the agent in the
    blink colour).

    ## Action Space
    ``Discrete(4)``, in the authors' order:

    - 0: Up (row - 1)
    - 1: Right (col + 1)
    - 2: Left (col - 1)
    - 3: Down (row + 1)

    ## Observation Space
    ``MultiDiscrete([10, 10])``: the agent's ``(row, col)``, row 0 at the top. With
    ``render_mode="rgb_array"`` and :class:`gymnasium.wrappers.AddRenderObservation`, the
    observation becomes the ``uint8`` frame of shape ``(10 * cell_px, 10 * cell_px, 3)``.

    ## Starting State
    The agent at ``(1, 1)``. The maze has no randomness.

    ## Rewards
    Sparse, as in the paper: +1 on reaching the target, 0 otherwise. With ``shaped=True``
    (off by default) a step that does not win costs -0.01 and a wall bump -0.1; the paper gives
    no values for the authors' shaped option, so these are a reconstruction.

    ## Episode End
    - Termination: the agent reaches the target (a win).
    - Truncation (``TimeLimit`` from the registration): 200 steps (a loss); the shortest path
      is 30 steps long (see :data:`MAX_EPISODE_STEPS` for the choice).

    ## Information
    ``info`` holds ``"bumped"``, ``"round_over"`` and ``"won"`` (a Maze round is the whole
    episode, so both are True exactly when the target is reached).

    ## Oracle
    :meth:`correct_actions` are the actions that lie on a shortest path to the target (by
    BFS from the current cell); a wall bump is an omission, any other wrong move a commission.

    ## Arguments
    ```python
    gym.make("errp/Maze-v0", render_mode=None, shaped=False, cell_px=16)
    ```
    ``layout``, ``start`` and ``target`` may replace the original maze (``"1"`` free, ``"0"``
    wall; cells outside the grid count as walls).

    ## Version History
    - v0: the paper's maze, actions Up/Right/Left/Down, sparse win/lose reward.
    """

    game: ClassVar[str] = "maze"
    action_names: ClassVar[tuple[str, ...]] = ACTION_NAMES
    observation_names: ClassVar[tuple[str, ...]] = ("row", "col")
    state_names: ClassVar[tuple[str, ...]] = ("row", "col")

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        layout: Sequence[str] = LAYOUT,
        start: tuple[int, int] = START,
        target: tuple[int, int] = TARGET,
        shaped: bool = False,
        cell_px: int = DEFAULT_CELL_PX,
    ) -> None:
        self._init_render_mode(render_mode)
        self.layout = tuple(str(row) for row in layout)
        self.start = (int(start[0]), int(start[1]))
        self.target = (int(target[0]), int(target[1]))
        self.shaped = bool(shaped)
        self.cell_px = int(cell_px)
        self._validate_layout()

        rows, cols = self.n_rows, self.n_cols = len(self.layout), len(self.layout[0])
        self.action_space = spaces.Discrete(len(ACTION_NAMES))
        self.observation_space = spaces.MultiDiscrete([rows, cols])

        self.distances = bfs_distances(self.layout, self.target)
        # Flat tables indexed by cell = row * cols + col keep step() to a few list lookups.
        self._next_cell: list[tuple[int, ...]] = []
        self._correct: list[frozenset[int]] = []
        for cell in range(rows * cols):
            row, col = divmod(cell, cols)
            targets = []
            for d_row, d_col in MOVES:
                r, c = row + d_row, col + d_col
                inside = 0 <= r < rows and 0 <= c < cols
                targets.append(r * cols + c if inside and self.layout[r][c] == FREE else cell)
            self._next_cell.append(tuple(targets))
            here = self.distances[row, col]
            self._correct.append(
                frozenset(
                    action
                    for action, nxt in enumerate(targets)
                    if here > 0 and self.distances.flat[nxt] == here - 1
                )
            )
        self._observations = self._observation_table((rows, cols))
        self._start_cell = self.start[0] * cols + self.start[1]
        self._target_cell = self.target[0] * cols + self.target[1]
        self._cell = self._start_cell
        self._bumped = False

        self._sprites = Sprites(self.cell_px)
        self._background = self._draw_background()

    def _validate_layout(self) -> None:
        if not self.layout or len({len(row) for row in self.layout}) != 1:
            raise ValueError("layout must be a non-empty list of equal-length strings")
        if set("".join(self.layout)) - {FREE, WALL}:
            raise ValueError(f"layout may contain only {FREE!r} (free) and {WALL!r} (wall)")
        for name, (row, col) in (("start", self.start), ("target", self.target)):
            inside = 0 <= row < len(self.layout) and 0 <= col < len(self.layout[0])
            if not inside or self.layout[row][col] != FREE:
                raise ValueError(f"{name} {(row, col)} must be a free cell of the layout")
        if bfs_distances(self.layout, self.target)[self.start] < 0:
            raise ValueError(f"target {self.target} is not reachable from start {self.start}")

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Put the agent on the start cell; the maze itself has no randomness.

        Returns
        -------
        observation : ndarray of int64, shape (2,)
            ``(row, col)`` of the agent.
        info : dict
            ``{"bumped": False, "round_over": False, "won": False}``.
        """
        super().reset(seed=seed)
        self._cell = self._start_cell
        self._bumped = False
        return self._observations[self._cell].copy(), {
            "bumped": False,
            "round_over": False,
            "won": False,
        }

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move one cell (or bump into a wall and stay).

        Returns
        -------
        observation : ndarray of int64, shape (2,)
        reward : float
        terminated : bool
            True when the target is reached.
        truncated : bool
            Always False here; the registered ``TimeLimit`` truncates.
        info : dict
            ``"bumped"``, ``"round_over"``, ``"won"``.
        """
        action = int(action)
        if not 0 <= action < 4:
            self._check_action(action)
        cell = self._cell
        nxt = self._next_cell[cell][action]
        bumped = nxt == cell
        won = nxt == self._target_cell
        self._cell = nxt
        self._bumped = bumped
        if won:
            reward = WIN_REWARD
        elif self.shaped:
            reward = SHAPED_BUMP_REWARD if bumped else SHAPED_STEP_REWARD
        else:
            reward = 0.0
        return (
            self._observations[nxt].copy(),
            reward,
            won,
            False,
            {"bumped": bumped, "round_over": won, "won": won},
        )

    # ------------------------------------------------------------------ oracle hooks
    def _correct_actions(self) -> frozenset[int]:
        return self._correct[self._cell]

    def _stays_in_place(self, action: int) -> bool:
        return self._next_cell[self._cell][action] == self._cell

    def shortest_path_length(self) -> int:
        """Moves from the current cell to the target on a shortest path (-1 if unreachable)."""
        return int(self.distances.flat[self._cell])

    # ------------------------------------------------------------------ state access
    def _get_state(self) -> tuple[int, ...]:
        return divmod(self._cell, self.n_cols)

    def _symbolic_state(self) -> tuple[int, ...]:
        return divmod(self._cell, self.n_cols)

    def _set_state(self, values: tuple[int, ...]) -> None:
        row, col = values
        if not (0 <= row < self.n_rows and 0 <= col < self.n_cols) or self.layout[row][col] != FREE:
            raise ValueError(f"maze state {(row, col)} is not a free cell")
        self._cell = row * self.n_cols + col
        self._bumped = False

    # ------------------------------------------------------------------ rendering
    def _draw_background(self) -> np.ndarray:
        colours = np.empty((self.n_rows, self.n_cols, 3), dtype=np.uint8)
        for row, line in enumerate(self.layout):
            for col, char in enumerate(line):
                colours[row, col] = COLOURS["free"] if char == FREE else COLOURS["wall"]
        frame = cell_frame(colours, self.cell_px)
        paint(frame, *self.target, self._sprites.plus, "target")
        return frame

    def _render_rgb(self) -> np.ndarray:
        frame = self._background.copy()
        row, col = divmod(self._cell, self.n_cols)
        paint(frame, row, col, self._sprites.disc, "blink" if self._bumped else "agent")
        return frame

    def _render_ansi(self) -> str:
        """``#`` wall, ``.`` free, ``+`` target, ``A`` agent (``*`` right after a bump)."""
        grid = [["#" if char == WALL else "." for char in line] for line in self.layout]
        grid[self.target[0]][self.target[1]] = "+"
        row, col = divmod(self._cell, self.n_cols)
        grid[row][col] = "*" if self._bumped else "A"
        return ansi_lines(["".join(line) for line in grid])
