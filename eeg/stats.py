"""The one mean-and-spread helper of ErrP Lab: what every table's "mean (SD)" is."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np


def mean_std(values: Iterable[float | None], *, ddof: int = 1) -> dict[str, float | int | None]:
    """Mean and standard deviation of the numbers in ``values``.

    Parameters
    ----------
    values : iterable of float or None
        None and NaN are left out (a subject without a figure, a fold without both classes).
    ddof : int
        1 (default): the sample SD, as the paper's "mean (SD) over subjects"; 0: the
        population SD (RL summaries over seeds).

    Returns
    -------
    dict
        ``mean``, ``std`` (None when nothing is left; 0.0 for a single value) and ``n``.
    """
    kept = [float(v) for v in values if v is not None and not math.isnan(float(v))]
    if not kept:
        return {"mean": None, "std": None, "n": 0}
    array = np.asarray(kept)
    std = float(array.std(ddof=ddof)) if len(kept) > ddof else 0.0
    return {"mean": float(array.mean()), "std": std, "n": len(kept)}


def mean_of(values: Iterable[float | None]) -> float | None:
    """The mean of the numbers in ``values`` (None and NaN left out); None if there are none."""
    return mean_std(values)["mean"]
