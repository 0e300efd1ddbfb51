"""The one home of ErrP Lab's mean-and-spread helpers: what every table's "mean (SD)" is.

The science packages (``eeg``, ``rl``) and everything above them read these; no other module
defines its own mean / SD helper (``tests/architecture/test_one_home_per_fact.py``).
"""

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


def mean_and_std(values: Iterable[float | None], *, ddof: int = 1) -> dict[str, float | None]:
    """:func:`mean_std` without the count: ``{"mean", "std"}`` (RL summaries: ``ddof=0``)."""
    summary = mean_std(values, ddof=ddof)
    return {"mean": summary["mean"], "std": summary["std"]}


def std_of(values: Iterable[float | None], *, ddof: int = 1) -> float | None:
    """The SD of the numbers in ``values`` (None and NaN left out); None when there are no
    more than ``ddof`` of them (a sample SD needs two numbers, a population SD one)."""
    summary = mean_std(values, ddof=ddof)
    return summary["std"] if summary["n"] > ddof else None


def error_minus_correct(X: np.ndarray, is_error, is_correct) -> np.ndarray:
    """The error-minus-correct average: the mean of the error epochs minus the mean of the
    correct epochs, over the first axis (the one home of that difference wave: the paper's
    grand averages, the session page's averages).

    Parameters
    ----------
    X : ndarray, shape (n_epochs, ...)
        Epochs (any trailing shape: channels x times, or times after a channel mean).
    is_error, is_correct : array of bool, shape (n_epochs,)
        Which epochs are errors and which correct (epochs in neither are left out); each
        must pick at least one epoch.

    Returns
    -------
    difference : ndarray, shape X.shape[1:]
    """
    X = np.asarray(X)
    return X[is_error].mean(axis=0) - X[is_correct].mean(axis=0)
