"""Scalp maps: the head projection and the interpolation between channels (eeg.topomap)."""

import numpy as np
import pytest

from eeg.montages import standard_positions
from eeg.topomap import EAR_LINE, interpolate, project


def test_the_projection_puts_the_vertex_in_the_centre_and_the_nose_up():
    pos = standard_positions()
    names = ["Cz", "Fz", "Pz", "C3", "C4", "T7", "T8", "O1", "Fpz", "Oz"]
    xy = dict(zip(names, project([pos[n] for n in names]), strict=True))
    assert np.hypot(*xy["Cz"]) < 0.05
    assert xy["Fz"][1] > 0.2 and abs(xy["Fz"][0]) < 0.05  # front, midline
    assert xy["Pz"][1] < -0.2
    assert xy["C3"][0] < -0.2 and xy["C4"][0] > 0.2  # left ear on the left
    assert abs(np.hypot(*xy["T7"]) - EAR_LINE) < 0.15  # the ear line
    assert all(np.hypot(*v) <= 1.0 for v in xy.values())


def test_the_spline_passes_through_a_linear_field_and_is_nan_outside_the_head():
    rng = np.random.default_rng(0)
    angle, radius = rng.uniform(0, 2 * np.pi, 20), np.sqrt(rng.uniform(0, 0.8, 20))
    xy = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    values = 2 * xy[:, 0] + 3 * xy[:, 1]
    centres, grid = interpolate(xy, values, size=40)
    gx, gy = np.meshgrid(centres, centres[::-1])
    near = gx**2 + gy**2 < 0.25  # well inside the channels
    assert np.allclose(grid[near], 2 * gx[near] + 3 * gy[near], atol=1e-6)
    assert grid[0, 0] != grid[0, 0]  # a corner: outside the head, NaN
    inside = ~np.isnan(grid)
    assert grid[inside].min() >= values.min() and grid[inside].max() <= values.max()


def test_the_row_zero_is_the_nose_side():
    xy = [[0, 0.8], [0.7, -0.4], [-0.7, -0.4], [0, 0]]
    centres, grid = interpolate(xy, [5.0, 0.0, 0.0, 0.0], size=20)
    column = grid[:, 10]
    assert np.nanargmax(column) < 10  # the high value is at the top (front)


def test_too_few_or_collinear_or_doubled_channels():
    with pytest.raises(ValueError, match="three channels"):
        interpolate([[0, 0], [0.5, 0]], [1, 2])
    with pytest.raises(ValueError, match="three channels"):  # two at one spot count once
        interpolate([[0, 0], [0, 0], [0.5, 0]], [1, 1, 2])
    with pytest.raises(ValueError, match="one position per value"):
        interpolate([[0, 0], [0.5, 0], [0, 0.5]], [1, 2])
    _, grid = interpolate([[0, 0], [0.5, 0], [-0.5, 0]], [1.0, 2.0, 3.0], size=8)  # a line
    assert np.nanmin(grid) == 1.0 and np.nanmax(grid) == 3.0  # nearest channel's value
    _, grid = interpolate([[0, 0], [0.5, 0], [0, 0.5], [0.2, 0.2]], [1, 2, np.nan, 3], size=8)
    assert np.isfinite(grid[4, 4])  # the NaN channel is left out
