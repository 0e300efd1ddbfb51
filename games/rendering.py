"""Pixel and text rendering shared by the three grid games.

Frames are built at cell resolution from small precomputed sprites (boolean masks of
``cell_px x cell_px`` pixels) so that ``render()`` costs one copy of a cached background
plus a few slice assignments. Nothing here needs pygame: frames are plain ``uint8`` arrays
of shape ``(rows * cell_px, cols * cell_px, 3)``, usable as image observations through
:class:`gymnasium.wrappers.AddRenderObservation`.
"""

from __future__ import annotations

import numpy as np

DEFAULT_CELL_PX = 16
"""Side of one grid cell in pixels (a 10x10 grid gives a 160x160 frame)."""

# One palette for all games so that a decoder trained on one game's frames sees the same
# colour meaning in another (agent blue, target green, walls dark).
COLOURS: dict[str, tuple[int, int, int]] = {
    "background": (20, 20, 28),
    "wall": (60, 60, 72),
    "free": (236, 236, 228),
    "grid": (200, 200, 192),
    "agent": (40, 110, 230),
    "blink": (250, 170, 30),
    "target": (30, 170, 80),
    "egg": (250, 244, 210),
    "cart": (170, 110, 60),
    "track": (90, 90, 104),
}


def _disc(cell_px: int, radius: float) -> np.ndarray:
    centre = (cell_px - 1) / 2.0
    yy, xx = np.mgrid[0:cell_px, 0:cell_px]
    return (yy - centre) ** 2 + (xx - centre) ** 2 <= (radius * cell_px) ** 2


def _plus(cell_px: int) -> np.ndarray:
    mask = np.zeros((cell_px, cell_px), dtype=bool)
    half_width = max(1, cell_px // 8)
    lo, hi = cell_px // 2 - half_width, cell_px // 2 + half_width
    margin = max(1, cell_px // 8)
    mask[lo:hi, margin : cell_px - margin] = True
    mask[margin : cell_px - margin, lo:hi] = True
    return mask


def _egg(cell_px: int) -> np.ndarray:
    # An upright ellipse reads as an egg even at 8 px.
    centre = (cell_px - 1) / 2.0
    yy, xx = np.mgrid[0:cell_px, 0:cell_px]
    return ((yy - centre) / (0.42 * cell_px)) ** 2 + ((xx - centre) / (0.30 * cell_px)) ** 2 <= 1.0


def _cart(cell_px: int) -> np.ndarray:
    # A "U": bottom bar and two side walls, so an egg drawn in the same cell stays visible.
    mask = np.zeros((cell_px, cell_px), dtype=bool)
    thick = max(1, cell_px // 5)
    bottom = cell_px - max(1, cell_px // 8)
    mask[bottom - thick : bottom, 1 : cell_px - 1] = True
    mask[cell_px // 4 : bottom, 1 : 1 + thick] = True
    mask[cell_px // 4 : bottom, cell_px - 1 - thick : cell_px - 1] = True
    return mask


class Sprites:
    """Boolean masks of one cell, shape ``(cell_px, cell_px)``, for every drawn object.

    Parameters
    ----------
    cell_px : int
        Side of one cell in pixels, at least 4.
    """

    def __init__(self, cell_px: int = DEFAULT_CELL_PX) -> None:
        if int(cell_px) < 4:
            raise ValueError(f"cell_px must be at least 4, got {cell_px}")
        self.cell_px = int(cell_px)
        self.disc = _disc(self.cell_px, 0.38)
        self.plus = _plus(self.cell_px)
        self.egg = _egg(self.cell_px)
        self.cart = _cart(self.cell_px)


def cell_frame(cell_colours: np.ndarray, cell_px: int, grid_lines: bool = True) -> np.ndarray:
    """Upscale a per-cell colour image to pixels.

    Parameters
    ----------
    cell_colours : ndarray of uint8, shape (rows, cols, 3)
        The colour of each cell.
    cell_px : int
        Side of one cell in pixels.
    grid_lines : bool
        Draw a one-pixel line (colour ``"grid"``) on the right and bottom edge of each
        non-wall cell, so that single cells can be counted by eye.

    Returns
    -------
    frame : ndarray of uint8, shape (rows * cell_px, cols * cell_px, 3)
    """
    frame = np.repeat(np.repeat(cell_colours, cell_px, axis=0), cell_px, axis=1)
    if grid_lines:
        rows, cols = cell_colours.shape[:2]
        free = np.all(cell_colours == COLOURS["free"], axis=-1)
        line = np.asarray(COLOURS["grid"], dtype=np.uint8)
        for row in range(rows):
            for col in range(cols):
                if free[row, col]:
                    y, x = row * cell_px, col * cell_px
                    frame[y + cell_px - 1, x : x + cell_px] = line
                    frame[y : y + cell_px, x + cell_px - 1] = line
    return np.ascontiguousarray(frame, dtype=np.uint8)


def paint(frame: np.ndarray, row: int, col: int, mask: np.ndarray, colour: str) -> None:
    """Paint ``mask`` in ``COLOURS[colour]`` into cell ``(row, col)`` of ``frame`` in place.

    Parameters
    ----------
    frame : ndarray of uint8, shape (H, W, 3)
    row, col : int
        Cell coordinates.
    mask : ndarray of bool, shape (cell_px, cell_px)
    colour : str
        A key of :data:`COLOURS`.
    """
    cell_px = mask.shape[0]
    y, x = row * cell_px, col * cell_px
    frame[y : y + cell_px, x : x + cell_px][mask] = COLOURS[colour]


def ansi_lines(lines: list[str]) -> str:
    """Join text rows into the string returned by ``render()`` in ``"ansi"`` mode."""
    return "\n".join(lines) + "\n"
