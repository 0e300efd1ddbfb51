"""Electrode montages of the seed rig (OpenBCI Cyton, Cyton + Daisy).

- ``"cyton_daisy"``: 16 channels at 125 Hz, in the authors' order
  ``Pz F4 C4 P4 O2 F8 Fp2 Cz Fz F3 C3 P3 O1 F7 Fp1 Fpz``.
- ``"cyton"``: 8 channels at 250 Hz. The paper does not give an 8-channel layout; we take
  the 8 of the authors' 16 that cover the ErrP's fronto-central focus, the midline and the
  frontal pole (for blinks): ``Fp1 F3 Fz F4 C3 Cz C4 Pz``.

Positions come from MNE's standard 10-20 template (``colin27_1020``, the non-deprecated name of
``standard_1020``), in metres, head coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = ["MONTAGES", "Montage", "get_montage", "standard_positions"]

TEMPLATE = "colin27_1020"
"""The MNE built-in montage whose positions we use."""


@dataclass(frozen=True)
class Montage:
    """A named channel layout with its amplifier sampling rate.

    Attributes
    ----------
    name : str
        ``"cyton"`` or ``"cyton_daisy"``.
    ch_names : tuple of str
        10-20 channel names in amplifier order.
    sfreq : float
        Sampling rate of the board in this configuration (Hz).
    board : str
        The BrainFlow board id name (``"CYTON_BOARD"`` / ``"CYTON_DAISY_BOARD"``).
    """

    name: str
    ch_names: tuple[str, ...]
    sfreq: float
    board: str

    @property
    def n_channels(self) -> int:
        return len(self.ch_names)

    def positions(self) -> np.ndarray:
        """Electrode positions, shape (n_channels, 3), metres."""
        pos = standard_positions()
        return np.array([pos[name] for name in self.ch_names])

    def to_mne(self):
        """The :class:`mne.channels.DigMontage` restricted to these channels."""
        import mne

        pos = standard_positions()
        return mne.channels.make_dig_montage(
            ch_pos={name: pos[name] for name in self.ch_names}, coord_frame="head"
        )


MONTAGES: dict[str, Montage] = {
    "cyton_daisy": Montage(
        "cyton_daisy",
        (
            "Pz",
            "F4",
            "C4",
            "P4",
            "O2",
            "F8",
            "Fp2",
            "Cz",
            "Fz",
            "F3",
            "C3",
            "P3",
            "O1",
            "F7",
            "Fp1",
            "Fpz",
        ),  # fmt: skip
        125.0,
        "CYTON_DAISY_BOARD",
    ),
    "cyton": Montage(
        "cyton", ("Fp1", "F3", "Fz", "F4", "C3", "Cz", "C4", "Pz"), 250.0, "CYTON_BOARD"
    ),
}


def get_montage(name: str | Montage) -> Montage:
    """Look a montage up by name (``"cyton"`` | ``"cyton_daisy"``)."""
    if isinstance(name, Montage):
        return name
    try:
        return MONTAGES[name]
    except KeyError:
        raise ValueError(f"unknown montage {name!r}; choose one of {sorted(MONTAGES)}") from None


@lru_cache(maxsize=1)
def standard_positions() -> dict[str, np.ndarray]:
    """All positions of MNE's standard 10-20 template, ``name -> (3,)`` metres."""
    import mne

    montage = mne.channels.make_standard_montage(TEMPLATE)
    return {k: np.asarray(v, dtype=float) for k, v in montage.get_positions()["ch_pos"].items()}
