"""The state-action pair (SAP): one action of an agent, as shown to an observer.

Every part of ErrP Lab speaks in SAPs: the games produce them, the simulated observer and
a person on a rig react to them, EEG markers carry them, the decoder labels them and the
RL feedback sources consume them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Literal

Outcome = Literal["correct", "commission", "omission", "unknown"]
OUTCOMES: tuple[str, ...] = ("correct", "commission", "omission", "unknown")
GAMES: tuple[str, ...] = ("wobble", "catch", "maze")
"""The games, in the order that fixes their marker codes (do not reorder)."""
PAPER_GAME_ORDER: tuple[str, ...] = ("maze", "catch", "wobble")
"""The games in the order the paper's tables and figures list them."""


def paper_order(game: str) -> tuple[int, str]:
    """Sort key putting games in :data:`PAPER_GAME_ORDER` (unknown names last, by name)."""
    known = PAPER_GAME_ORDER.index(game) if game in PAPER_GAME_ORDER else len(PAPER_GAME_ORDER)
    return (known, game)


@dataclass(frozen=True)
class SAP:
    """One action of the agent shown to the observer.

    Attributes
    ----------
    game : str
        ``"wobble"``, ``"catch"`` or ``"maze"``.
    episode : int
        Episode index within the session, from 0.
    step : int
        Step index within the episode, from 0.
    state : tuple of int
        The game's compact symbolic state before the action (see each env's docstring).
    action : int
        The action index in the env's ``Discrete`` action space.
    next_state : tuple of int
        The symbolic state after the action.
    outcome : str
        Ground truth from the game's oracle: ``"correct"``, ``"commission"`` (moved to a
        wrong cell), ``"omission"`` (stayed in place: wall bump or wrong NOOP) or
        ``"unknown"``.
    onset : float or None
        Seconds from the start of the session at which the action is shown, when known.
    """

    game: str
    episode: int
    step: int
    state: tuple[int, ...]
    action: int
    next_state: tuple[int, ...]
    outcome: str = "unknown"
    onset: float | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.game not in GAMES:
            raise ValueError(f"SAP.game must be one of {GAMES}, got {self.game!r}")
        if self.outcome not in OUTCOMES:
            raise ValueError(f"SAP.outcome must be one of {OUTCOMES}, got {self.outcome!r}")
        object.__setattr__(self, "state", tuple(int(v) for v in self.state))
        object.__setattr__(self, "next_state", tuple(int(v) for v in self.next_state))

    @property
    def is_error(self) -> bool:
        """True when the oracle says the action was wrong (commission or omission)."""
        return self.outcome in ("commission", "omission")

    def to_dict(self) -> dict:
        """JSON-ready dict (tuples become lists)."""
        data = asdict(self)
        data["state"] = list(self.state)
        data["next_state"] = list(self.next_state)
        return data

    @classmethod
    def from_dict(cls, data: dict) -> SAP:
        """Inverse of :meth:`to_dict`."""
        return cls(
            game=data["game"],
            episode=int(data["episode"]),
            step=int(data["step"]),
            state=tuple(data["state"]),
            action=int(data["action"]),
            next_state=tuple(data["next_state"]),
            outcome=data.get("outcome", "unknown"),
            onset=data.get("onset"),
        )
