"""Scalp maps: electrode positions projected onto a 2-D head and values interpolated between
them (numpy and scipy only; MNE is used by callers for the positions, not here).

The projection is azimuthal equidistant about the vertex: a channel's distance from the
centre is its angle from the vertex (Cz), the ear line (90 degrees) at :data:`EAR_LINE`, so
channels below it (O1/O2, T7/T8, Fpz at about 95-100 degrees) stay inside the unit circle of
the head outline. Between channels the values are interpolated by a thin-plate spline (the
2-D analogue of EEGLAB's and MNE's spherical / Clough-Tocher interpolations: it passes
through each channel's value); beyond the outermost channels it is held within the range of
the channels' values, so the edge of the head never shows a colour no channel has.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

EAR_LINE = 0.85
"""Radius on the drawing of the points 90 degrees from the vertex."""


def project(xyz: Sequence[Sequence[float]]) -> np.ndarray:
    """``(n, 2)`` drawing coordinates (x to the right ear, y to the nose) of ``(n, 3)``
    head positions (x right, y front, z up, origin inside the head)."""
    p = np.atleast_2d(np.asarray(xyz, dtype=float))
    radius = np.linalg.norm(p, axis=1)
    radius[radius == 0] = 1.0
    theta = np.arccos(np.clip(p[:, 2] / radius, -1.0, 1.0))  # angle from the vertex
    phi = np.arctan2(p[:, 1], p[:, 0])
    r = theta / (np.pi / 2) * EAR_LINE
    return np.column_stack([r * np.cos(phi), r * np.sin(phi)])


def interpolate(
    xy: Sequence[Sequence[float]], values: Sequence[float], *, size: int = 48, radius: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Values on a ``size`` x ``size`` grid over ``[-radius, radius]²``: NaN outside the head
    circle (and the cells its edge crosses), elsewhere the thin-plate spline through the channels' values, held within their
    range. Returns ``(grid_centres, grid)``: the centres' coordinates (``size``,) and the
    grid (``size``, ``size``), row 0 at the top (the nose's side).

    Raises
    ------
    ValueError
        Fewer than three channels, or positions and values of different lengths.
    """
    from scipy.interpolate import RBFInterpolator

    points = np.atleast_2d(np.asarray(xy, dtype=float))
    v = np.asarray(values, dtype=float)
    if points.shape[0] != v.size:
        raise ValueError("one position per value")
    keep = np.isfinite(v) & np.isfinite(points).all(axis=1)
    points, v = points[keep], v[keep]
    # Two channels at one spot (an alias in the montage) would make the spline singular.
    points, first = np.unique(np.round(points, 6), axis=0, return_index=True)
    v = v[first]
    if v.size < 3:
        raise ValueError("a scalp map needs at least three channels with known positions")
    step = 2 * radius / size
    centres = -radius + step * (np.arange(size) + 0.5)
    gx, gy = np.meshgrid(centres, centres[::-1])  # row 0 at the top: y = +radius
    # Cells the head's edge crosses too (a drawing clips them to the circle).
    inside = gx**2 + gy**2 <= (radius + step) ** 2
    grid = np.full(gx.shape, np.nan)
    try:
        spline = RBFInterpolator(points, v, kernel="thin_plate_spline", degree=1)
        grid[inside] = spline(np.column_stack([gx[inside], gy[inside]]))
    except np.linalg.LinAlgError:  # collinear channels: nearest channel's value instead
        from scipy.interpolate import griddata

        grid[inside] = griddata(points, v, (gx[inside], gy[inside]), method="nearest")
    grid[inside] = np.clip(grid[inside], v.min(), v.max())
    return centres, grid
