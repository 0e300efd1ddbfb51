"""The paper's published figures: the one module they are written in (decoding,
subjectivity and the RL claims).

Everything that prints the paper beside our numbers (the calibration, the reproduction
report, the dashboards, the benchmarks) reads them from here (the RL package through
:mod:`rl.published`, which re-exports :data:`PAPER_RL`). Values as the paper prints them
(mean, standard deviation over its 5 subjects; 12 subjects for the subjectivity figures).
"""

from __future__ import annotations

PAPER_CV_AUC: dict[str, tuple[float, float]] = {
    "maze": (0.89, 0.05),
    "catch": (0.83, 0.08),
    "wobble": (0.77, 0.09),
}
"""10-fold CV AUC within each game: (mean, std) over subjects."""

PAPER_ZERO_SHOT: dict[tuple[str, str], tuple[float, float]] = {
    ("catch", "maze"): (0.8078, 0.022),
    ("wobble", "maze"): (0.693, 0.034),
    ("maze", "catch"): (0.790, 0.018),
    ("maze", "wobble"): (0.680, 0.018),
}
"""Zero-shot AUC, keyed ``(trained on, tested on)``: (mean, std) over subjects."""

PAPER_SUBJECTIVITY: dict[str, dict] = {
    "per_user_std": {"errp": 0.28, "non_errp": 0.14},
    "per_user_mean": {"errp": 0.73, "non_errp": 0.70},
    "per_sap": {"errp": (0.75, 0.13), "non_errp": (0.75, 0.07), "levene_p": 0.023},
    "accuracy": {"commission": 0.77, "omission": 0.72},
    "top_commission": {"top5": 5, "top10": 9},
    "saps": {"commission": 37, "omission": 34},
}
"""The Maze subjectivity figures (section "Analysis of the dependence and subjectivity of
errors"), printed beside ours, never in their place."""


def zero_shot_arrow_keys() -> dict[str, tuple[float, float]]:
    """:data:`PAPER_ZERO_SHOT` keyed ``"catch->maze"`` (the reproduction's JSON keys)."""
    return {f"{a}->{b}": value for (a, b), value in PAPER_ZERO_SHOT.items()}


PAPER_RL: dict[str, object] = {
    "speed_up": 2.25,
    "query_reduction": 0.7556,
    "queries_full_access": (1879.4, 2072.1, 2293.7, 1975.4, 2130.1),
    "queries_proposed": (505.7, 394.7, 587.1, 681.4, 361.3),
}
"""The paper's RL claims: robust shaping completes 2.25x faster than no feedback with 75.56 %
fewer queries than full access; its queries table per subject (full access vs the proposed
method)."""
