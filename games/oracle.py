"""The oracle interface every ErrP Lab game implements, and its shared base class.

The oracle is the ground truth that the simulated observer, the manual-labelling study and
every evaluation judge the agent by. It answers two questions about the *current* state,
without changing it:

- :meth:`GridGameEnv.correct_actions`: which actions are correct here;
- :meth:`GridGameEnv.classify`: is this action ``"correct"``, a ``"commission"`` error (it
  moves the agent to a wrong cell) or an ``"omission"`` error (the agent stays where it is:
  a wall or edge bump, or a NOOP when a move was needed).

Correctness is judged by the *visible effect* of an action: two actions that lead to the same
next state are both correct or both wrong. The only place where this matters is Catch with the
cart under the egg at the left or right edge, where pushing into the edge looks exactly like
NOOP; an observer cannot see a difference, so it cannot be an error.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

CORRECT = "correct"
COMMISSION = "commission"
OMISSION = "omission"


class GridGameEnv(gym.Env[np.ndarray, np.int64]):
    """Base class of the three games: oracle, planner state access and render dispatch.

    Subclasses set :attr:`game`, :attr:`action_names`, the spaces, and implement
    ``step``/``reset`` plus the private hooks ``_correct_actions``, ``_stays_in_place``,
    ``_get_state``, ``_set_state``, ``_symbolic_state``, ``_render_rgb`` and ``_render_ansi``.

    Every ``step`` returns an ``info`` dict with at least these keys:

    - ``"bumped"`` (bool): the action tried to move but the agent stayed in place;
    - ``"round_over"`` (bool): a round ended with this step (Maze: the target was reached;
      Wobble: a target was reached; Catch: an egg landed);
    - ``"won"`` (bool): that round was won (target reached, egg caught).

    Rounds are what MCTS trajectories and success rates are made of; an episode may hold
    several rounds (Wobble, Catch) or exactly one (Maze).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "ansi"], "render_fps": 4}
    game: ClassVar[str] = ""
    action_names: ClassVar[tuple[str, ...]] = ()
    observation_names: ClassVar[tuple[str, ...]] = ()
    state_names: ClassVar[tuple[str, ...]] = ()

    render_mode: str | None
    _bumped: bool = False

    def _init_render_mode(self, render_mode: str | None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode

    # ------------------------------------------------------------------ oracle
    def correct_actions(self) -> frozenset[int]:
        """The set of correct actions in the current state.

        Returns
        -------
        actions : frozenset of int
            Indices into the ``Discrete`` action space. Empty only where no action can be
            correct (Maze: the agent already stands on the target).
        """
        return self._correct_actions()

    def classify(self, action: int) -> str:
        """Judge ``action`` in the current state, without changing the state.

        Parameters
        ----------
        action : int
            An index into the action space.

        Returns
        -------
        outcome : str
            ``"correct"``, ``"commission"`` (moves to a wrong cell) or ``"omission"`` (stays
            in place: wall or edge bump, or a wrong NOOP).
        """
        action = self._check_action(action)
        if action in self._correct_actions():
            return CORRECT
        return OMISSION if self._stays_in_place(action) else COMMISSION

    @property
    def bumped(self) -> bool:
        """True when the last step tried to move but stayed in place (the display blinks)."""
        return self._bumped

    # ------------------------------------------------------------------ planner access
    def get_state(self) -> tuple[int, ...]:
        """The full game state as a tuple of ints (see ``state_names``).

        Its first ``len(observation_names)`` entries are the symbolic observation; the rest
        are the counters that decide the episode end. The random generator is not part of
        the state: restoring a state does not restore the future eggs or targets.
        """
        return self._get_state()

    def set_state(self, state: Sequence[int]) -> None:
        """Put the game into ``state``.

        Parameters
        ----------
        state : sequence of int
            Either a full state from :meth:`get_state` or only its symbolic prefix (an
            observation, e.g. ``SAP.state``); in the latter case the counters keep their
            current values.
        """
        values = tuple(int(v) for v in state)
        if len(values) not in (len(self.observation_names), len(self.state_names)):
            raise ValueError(
                f"{self.game} state must have {len(self.observation_names)} "
                f"{self.observation_names} or {len(self.state_names)} {self.state_names} "
                f"entries, got {values}"
            )
        self._set_state(values)

    def symbolic_state(self) -> tuple[int, ...]:
        """The current observation as a tuple of ints (what a SAP records as ``state``)."""
        return self._symbolic_state()

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | str | None:
        """Render the current state in ``self.render_mode``.

        Returns
        -------
        frame : ndarray of uint8, shape (H, W, 3), or str, or None
            A pixel frame for ``"rgb_array"``, a text grid for ``"ansi"``, ``None`` (with a
            Gymnasium warning) when the env was made without a render mode.
        """
        if self.render_mode == "rgb_array":
            return self._render_rgb()
        if self.render_mode == "ansi":
            return self._render_ansi()
        gym.logger.warn(
            f"render() called without a render_mode on {type(self).__name__}; "
            'make it with gym.make(..., render_mode="rgb_array" or "ansi").'
        )
        return None

    # ------------------------------------------------------------------ helpers
    def _check_action(self, action: Any) -> int:
        value = int(action)
        if not 0 <= value < len(self.action_names):
            raise ValueError(
                f"{self.game} action must be in 0..{len(self.action_names) - 1} "
                f"{self.action_names}, got {action!r}"
            )
        return value

    @staticmethod
    def _observation_table(shape: tuple[int, ...]) -> list[np.ndarray]:
        """One int64 observation array per flat state index, for ``.copy()`` in ``step``.

        Copying a cached array is about twice as fast as building one from a tuple, and the
        copy keeps ``step`` from handing out an array the env would later reuse.
        """
        grid = np.indices(shape).reshape(len(shape), -1).T.astype(np.int64)
        return [np.ascontiguousarray(row) for row in grid]

    # Hooks implemented by each game.
    def _correct_actions(self) -> frozenset[int]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _stays_in_place(self, action: int) -> bool:  # pragma: no cover - abstract
        raise NotImplementedError

    def _get_state(self) -> tuple[int, ...]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _set_state(self, values: tuple[int, ...]) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _symbolic_state(self) -> tuple[int, ...]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _render_rgb(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _render_ansi(self) -> str:  # pragma: no cover - abstract
        raise NotImplementedError
