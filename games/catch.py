"""Catch: the paper's simplified Eggomania, one falling egg at a time on a 10x10 grid."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from games.oracle import GridGameEnv
from games.rendering import COLOURS, DEFAULT_CELL_PX, Sprites, ansi_lines, cell_frame, paint

N_ROWS = 10
N_COLS = 10
CART_ROW = N_ROWS - 1
"""The cart moves along the bottom row; an egg that falls into this row has landed."""
CART_START = N_COLS // 2
"""The cart starts in the centre (column 5, the right of the two middle columns)."""

NOOP, LEFT, RIGHT = 0, 1, 2
ACTION_NAMES: tuple[str, ...] = ("noop", "left", "right")
CART_MOVES: tuple[int, ...] = (0, -1, 1)
"""Column change of each action, in action order."""

N_EGGS = 10
"""Eggs per episode, as in the original."""
STEPS_PER_EGG = CART_ROW
"""An egg appears in row 0 and lands 9 steps later, so an episode lasts 90 steps."""
CATCH_REWARD = 1.0
MISS_REWARD = -1.0
AGENT_STATE_INDEX: tuple[int, ...] = (2,)
"""Which components of the symbolic state are the agent's position (the cart's column)."""


class CatchEnv(GridGameEnv):
    """Move the cart under a falling egg; ten eggs an episode.

    ## Description
    One egg at a time appears in a random column of the top row and falls one row per step.
    The cart sits on the bottom row and moves one column per step. Within a step the cart
    moves first, then the egg falls; when the egg reaches the bottom row it has landed:
    caught if the cart is in its column, missed otherwise, and the next egg appears at once in
    the top row. The egg always appears 9 steps above the cart row and the cart is never more
    than 9 columns away, so every egg can be caught.

    ## Action Space
    ``Discrete(3)``:

    - 0: NOOP
    - 1: Left (column - 1; at column 0 the cart stays, a bump)
    - 2: Right (column + 1; at column 9 the cart stays, a bump)

    ## Observation Space
    ``MultiDiscrete([10, 10, 10])``: ``(egg_row, egg_col, cart_col)``. ``egg_row`` is 0..8
    while the egg falls and 9 only in the final observation of an episode (the last egg,
    landed). With ``render_mode="rgb_array"`` and
    :class:`gymnasium.wrappers.AddRenderObservation` the observation becomes a ``uint8``
    frame of shape ``(10 * cell_px, 10 * cell_px, 3)``.

    ## Starting State
    Cart at column 5, egg in row 0 of a uniformly random column (from ``np_random``).

    ## Rewards
    +1 when an egg is caught, -1 when one is missed (``miss_reward``; pass 0.0 for a
    win-only reward), 0 while it falls.

    ## Episode End
    - Termination: the tenth egg (``n_eggs``) has landed, i.e. after exactly 90 steps.
    - Truncation: none is registered, since the episode length is fixed.

    ## Information
    ``"bumped"``, ``"round_over"`` (an egg landed) and ``"won"`` (it was caught).

    ## Oracle
    The correct action moves the cart towards the egg's column, NOOP when the cart is under
    it. Correctness is judged by effect: under the egg at an edge, pushing into the edge
    looks exactly like NOOP and is correct too. A wrong NOOP or an edge bump is an omission,
    a wrong move a commission.

    ## Arguments
    ```python
    gym.make("errp/Catch-v0", render_mode=None, n_eggs=10, miss_reward=-1.0, cell_px=16)
    ```

    ## Version History
    - v0: 10x10 grid, ten eggs, +1 catch / -1 miss.
    """

    game: ClassVar[str] = "catch"
    action_names: ClassVar[tuple[str, ...]] = ACTION_NAMES
    observation_names: ClassVar[tuple[str, ...]] = ("egg_row", "egg_col", "cart_col")
    state_names: ClassVar[tuple[str, ...]] = ("egg_row", "egg_col", "cart_col", "eggs_landed")

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        n_eggs: int = N_EGGS,
        miss_reward: float = MISS_REWARD,
        cell_px: int = DEFAULT_CELL_PX,
    ) -> None:
        self._init_render_mode(render_mode)
        if int(n_eggs) < 1:
            raise ValueError(f"n_eggs must be at least 1, got {n_eggs}")
        self.n_eggs = int(n_eggs)
        self.miss_reward = float(miss_reward)
        self.cell_px = int(cell_px)

        self.action_space = spaces.Discrete(len(ACTION_NAMES))
        self.observation_space = spaces.MultiDiscrete([N_ROWS, N_COLS, N_COLS])

        self._cart_next = [
            tuple(min(max(col + move, 0), N_COLS - 1) for move in CART_MOVES)
            for col in range(N_COLS)
        ]
        # _correct[egg_col][cart_col]: every action whose cart position equals the one of the
        # move towards the egg (NOOP under it), so an edge push under the egg counts as NOOP.
        self._correct = []
        for egg_col in range(N_COLS):
            row = []
            for cart in range(N_COLS):
                wanted = cart + (egg_col > cart) - (egg_col < cart)
                row.append(
                    frozenset(a for a, nxt in enumerate(self._cart_next[cart]) if nxt == wanted)
                )
            self._correct.append(row)
        self._observations = self._observation_table((N_ROWS, N_COLS, N_COLS))

        self._egg_row = 0
        self._egg_col = 0
        self._cart = CART_START
        self._eggs_landed = 0
        self._bumped = False

        self._sprites = Sprites(self.cell_px)
        self._background = self._draw_background()

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Cart in the centre, a first egg in a random column of the top row.

        Returns
        -------
        observation : ndarray of int64, shape (3,)
            ``(egg_row, egg_col, cart_col)``.
        info : dict
            ``{"bumped": False, "round_over": False, "won": False}``.
        """
        super().reset(seed=seed)
        self._egg_row = 0
        self._egg_col = int(self.np_random.integers(N_COLS))
        self._cart = CART_START
        self._eggs_landed = 0
        self._bumped = False
        return self._observation(), {"bumped": False, "round_over": False, "won": False}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move the cart, let the egg fall one row, score it if it landed.

        Returns
        -------
        observation : ndarray of int64, shape (3,)
        reward : float
            +1 catch, ``miss_reward`` miss, 0 otherwise.
        terminated : bool
            True when the last egg of the episode has landed.
        truncated : bool
            Always False.
        info : dict
            ``"bumped"``, ``"round_over"``, ``"won"``.
        """
        action = int(action)
        if not 0 <= action < 3:
            self._check_action(action)
        cart = self._cart_next[self._cart][action]
        bumped = action != NOOP and cart == self._cart
        self._cart = cart
        self._bumped = bumped
        self._egg_row += 1
        if self._egg_row < CART_ROW:
            return (
                self._observations[(self._egg_row * N_COLS + self._egg_col) * N_COLS + cart].copy(),
                0.0,
                False,
                False,
                {"bumped": bumped, "round_over": False, "won": False},
            )
        caught = self._egg_col == cart
        self._eggs_landed += 1
        terminated = self._eggs_landed >= self.n_eggs
        if not terminated:
            self._egg_row = 0
            self._egg_col = int(self.np_random.integers(N_COLS))
        return (
            self._observation(),
            CATCH_REWARD if caught else self.miss_reward,
            terminated,
            False,
            {"bumped": bumped, "round_over": True, "won": caught},
        )

    def _observation(self) -> np.ndarray:
        return self._observations[
            (self._egg_row * N_COLS + self._egg_col) * N_COLS + self._cart
        ].copy()

    # ------------------------------------------------------------------ oracle hooks
    def _correct_actions(self) -> frozenset[int]:
        return self._correct[self._egg_col][self._cart]

    def _stays_in_place(self, action: int) -> bool:
        return self._cart_next[self._cart][action] == self._cart

    # ------------------------------------------------------------------ state access
    def _get_state(self) -> tuple[int, ...]:
        return (self._egg_row, self._egg_col, self._cart, self._eggs_landed)

    def _symbolic_state(self) -> tuple[int, ...]:
        return (self._egg_row, self._egg_col, self._cart)

    def _set_state(self, values: tuple[int, ...]) -> None:
        egg_row, egg_col, cart = values[:3]
        eggs_landed = values[3] if len(values) > 3 else self._eggs_landed
        if not (0 <= egg_row < N_ROWS and 0 <= egg_col < N_COLS and 0 <= cart < N_COLS):
            raise ValueError(f"catch state {values} is outside the 10x10 grid")
        if not 0 <= eggs_landed <= self.n_eggs:
            raise ValueError(f"eggs_landed must be in 0..{self.n_eggs}, got {eggs_landed}")
        self._egg_row, self._egg_col, self._cart = egg_row, egg_col, cart
        self._eggs_landed = eggs_landed
        self._bumped = False

    # ------------------------------------------------------------------ rendering
    def _draw_background(self) -> np.ndarray:
        colours = np.empty((N_ROWS, N_COLS, 3), dtype=np.uint8)
        colours[:] = COLOURS["background"]
        colours[CART_ROW] = COLOURS["track"]
        return cell_frame(colours, self.cell_px, grid_lines=False)

    def _render_rgb(self) -> np.ndarray:
        frame = self._background.copy()
        paint(frame, CART_ROW, self._cart, self._sprites.cart, "blink" if self._bumped else "cart")
        paint(frame, self._egg_row, self._egg_col, self._sprites.egg, "egg")
        return frame

    def _render_ansi(self) -> str:
        """``o`` egg, ``U`` cart (``*`` right after an edge bump), ``@`` egg in the cart."""
        grid = [["."] * N_COLS for _ in range(N_ROWS)]
        grid[CART_ROW][self._cart] = "*" if self._bumped else "U"
        if self._egg_row == CART_ROW and self._egg_col == self._cart:
            grid[CART_ROW][self._cart] = "@"
        else:
            grid[self._egg_row][self._egg_col] = "o"
        return ansi_lines(["".join(line) for line in grid])
