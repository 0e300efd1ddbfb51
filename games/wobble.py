"""Wobble: the paper's 1-D cursor-target game on a line of 20 cells."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from games.oracle import GridGameEnv
from games.rendering import COLOURS, DEFAULT_CELL_PX, Sprites, ansi_lines, cell_frame, paint

N_CELLS = 20
CURSOR_START = N_CELLS // 2
"""The cursor starts in the centre (cell 10, the right of the two middle cells)."""
MAX_TARGET_DISTANCE = 3
"""A new target appears 1 to 3 cells from the cursor ("no more than three blocks away")."""

LEFT, RIGHT = 0, 1
ACTION_NAMES: tuple[str, ...] = ("left", "right")
CURSOR_MOVES: tuple[int, ...] = (-1, 1)

N_TARGETS = 10
"""Targets per episode: ten rounds, like Catch's ten eggs."""
MAX_EPISODE_STEPS = 200
"""Registered step limit: an optimal agent needs about 20 steps for ten targets (at most 30),
one that errs one action in five about 32 (at most 65 in 616 seeded episodes); 200 leaves room
for a learning agent and matches the Maze's limit."""
TARGET_REWARD = 1.0
AGENT_STATE_INDEX: tuple[int, ...] = (0,)
"""Which components of the symbolic state are the agent's position (the cursor)."""

_DISPLAY_ROWS = 3
"""The frame shows the line as the middle row of three, like the original "middle plane"."""


class WobbleEnv(GridGameEnv):
    """Move a cursor left or right onto a target; a new target appears each time.

    ## Description
    A horizontal line of 20 cells holds a cursor and a target. The cursor moves one cell per
    step. When it reaches the target the round is won and a new target appears 1 to 3 cells
    away from the cursor, which stays in place (the paper: "a new game is started with the
    cursor in place"). Targets are drawn uniformly among the cells at distance 1..3 that lie
    on the line, so never on the cursor.

    ## Action Space
    ``Discrete(2)``:

    - 0: Left (cell - 1; at cell 0 the cursor stays, a bump)
    - 1: Right (cell + 1; at cell 19 the cursor stays, a bump)

    ## Observation Space
    ``MultiDiscrete([20, 20])``: ``(cursor, target)``. In the final observation of a
    terminated episode the cursor stands on the (last) target. With
    ``render_mode="rgb_array"`` and :class:`gymnasium.wrappers.AddRenderObservation` the
    observation becomes a ``uint8`` frame of shape ``(3 * cell_px, 20 * cell_px, 3)``.

    ## Starting State
    Cursor at cell 10, target 1 to 3 cells away (from ``np_random``).

    ## Rewards
    +1 each time the target is reached, 0 otherwise.

    ## Episode End
    - Termination: the tenth target (``n_targets``) is reached.
    - Truncation (``TimeLimit`` from the registration): 200 steps.

    ## Information
    ``"bumped"``, ``"round_over"`` and ``"won"`` (both True when a target is reached).

    ## Oracle
    The correct action moves towards the target. A bump at an edge is an omission, a move
    away from the target a commission.

    ## Arguments
    ```python
    gym.make("errp/Wobble-v0", render_mode=None, n_targets=10, cell_px=16)
    ```

    ## Version History
    - v0: 20 cells, targets 1-3 cells away, ten targets an episode.
    """

    game: ClassVar[str] = "wobble"
    action_names: ClassVar[tuple[str, ...]] = ACTION_NAMES
    observation_names: ClassVar[tuple[str, ...]] = ("cursor", "target")
    state_names: ClassVar[tuple[str, ...]] = ("cursor", "target", "targets_reached")

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        n_targets: int = N_TARGETS,
        cell_px: int = DEFAULT_CELL_PX,
    ) -> None:
        self._init_render_mode(render_mode)
        if int(n_targets) < 1:
            raise ValueError(f"n_targets must be at least 1, got {n_targets}")
        self.n_targets = int(n_targets)
        self.cell_px = int(cell_px)

        self.action_space = spaces.Discrete(len(ACTION_NAMES))
        self.observation_space = spaces.MultiDiscrete([N_CELLS, N_CELLS])

        self._cursor_next = [
            tuple(min(max(cell + move, 0), N_CELLS - 1) for move in CURSOR_MOVES)
            for cell in range(N_CELLS)
        ]
        self._target_choices = [
            tuple(
                cell + offset
                for offset in range(-MAX_TARGET_DISTANCE, MAX_TARGET_DISTANCE + 1)
                if offset != 0 and 0 <= cell + offset < N_CELLS
            )
            for cell in range(N_CELLS)
        ]
        self._observations = self._observation_table((N_CELLS, N_CELLS))
        self._towards = (frozenset({LEFT}), frozenset({RIGHT}), frozenset())

        self._cursor = CURSOR_START
        self._target = CURSOR_START + 1
        self._targets_reached = 0
        self._bumped = False

        self._sprites = Sprites(self.cell_px)
        self._background = self._draw_background()

    def _new_target(self) -> int:
        choices = self._target_choices[self._cursor]
        return choices[int(self.np_random.integers(len(choices)))]

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Cursor in the centre, a target 1 to 3 cells away.

        Returns
        -------
        observation : ndarray of int64, shape (2,)
            ``(cursor, target)``.
        info : dict
            ``{"bumped": False, "round_over": False, "won": False}``.
        """
        super().reset(seed=seed)
        self._cursor = CURSOR_START
        self._target = self._new_target()
        self._targets_reached = 0
        self._bumped = False
        return self._observations[self._cursor * N_CELLS + self._target].copy(), {
            "bumped": False,
            "round_over": False,
            "won": False,
        }

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move the cursor; on the target, score and draw the next target.

        Returns
        -------
        observation : ndarray of int64, shape (2,)
        reward : float
            +1 when the target is reached, else 0.
        terminated : bool
            True when the last target of the episode is reached.
        truncated : bool
            Always False here; the registered ``TimeLimit`` truncates.
        info : dict
            ``"bumped"``, ``"round_over"``, ``"won"``.
        """
        action = int(action)
        if not 0 <= action < 2:
            self._check_action(action)
        cursor = self._cursor_next[self._cursor][action]
        bumped = cursor == self._cursor
        self._cursor = cursor
        self._bumped = bumped
        if cursor != self._target:
            return (
                self._observations[cursor * N_CELLS + self._target].copy(),
                0.0,
                False,
                False,
                {"bumped": bumped, "round_over": False, "won": False},
            )
        self._targets_reached += 1
        terminated = self._targets_reached >= self.n_targets
        if not terminated:
            self._target = self._new_target()
        return (
            self._observations[cursor * N_CELLS + self._target].copy(),
            TARGET_REWARD,
            terminated,
            False,
            {"bumped": bumped, "round_over": True, "won": True},
        )

    # ------------------------------------------------------------------ oracle hooks
    def _correct_actions(self) -> frozenset[int]:
        # Index 0: target on the left, 1: on the right, 2: on the cursor (terminal state).
        if self._target < self._cursor:
            return self._towards[0]
        return self._towards[1] if self._target > self._cursor else self._towards[2]

    def _stays_in_place(self, action: int) -> bool:
        return self._cursor_next[self._cursor][action] == self._cursor

    # ------------------------------------------------------------------ state access
    def _get_state(self) -> tuple[int, ...]:
        return (self._cursor, self._target, self._targets_reached)

    def _symbolic_state(self) -> tuple[int, ...]:
        return (self._cursor, self._target)

    def _set_state(self, values: tuple[int, ...]) -> None:
        cursor, target = values[:2]
        reached = values[2] if len(values) > 2 else self._targets_reached
        if not (0 <= cursor < N_CELLS and 0 <= target < N_CELLS):
            raise ValueError(f"wobble state {values} is outside the 20 cells")
        if not 0 <= reached <= self.n_targets:
            raise ValueError(f"targets_reached must be in 0..{self.n_targets}, got {reached}")
        self._cursor, self._target, self._targets_reached = cursor, target, reached
        self._bumped = False

    # ------------------------------------------------------------------ rendering
    def _draw_background(self) -> np.ndarray:
        colours = np.empty((_DISPLAY_ROWS, N_CELLS, 3), dtype=np.uint8)
        colours[:] = COLOURS["background"]
        colours[_DISPLAY_ROWS // 2] = COLOURS["free"]
        return cell_frame(colours, self.cell_px)

    def _render_rgb(self) -> np.ndarray:
        frame = self._background.copy()
        line = _DISPLAY_ROWS // 2
        paint(frame, line, self._target, self._sprites.plus, "target")
        paint(frame, line, self._cursor, self._sprites.disc, "blink" if self._bumped else "agent")
        return frame

    def _render_ansi(self) -> str:
        """One line: ``.`` cell, ``+`` target, ``C`` cursor (``*`` right after a bump)."""
        cells = ["."] * N_CELLS
        cells[self._target] = "+"
        cells[self._cursor] = "*" if self._bumped else "C"
        return ansi_lines(["".join(cells)])
