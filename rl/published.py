"""The authors' own 60 published RL runs, and the paper's figures as the RL reports use them.

The paper's figures themselves (its RL claims among them, :data:`PAPER_RL`) are written in
one module, :mod:`eeg.published`; this one re-exports them beside the authors' runs, whose
lengths it is the one home of.

**The authors' runs** come from their public repository (``meagmohit/errp_decode``,
``motivation_results/plot/*.npz``). Each file holds ``res``, the win-rate series of one run
of their script (``motivation_results/rl_errp.py``) on their 8x8 testbed
(:mod:`games.authors_maze`), which stops at the "complete" episode; the series length is
therefore that run's complete episode. ``noErrP_<i>`` are runs without feedback, ``pXYZ_<i>``
runs with full access from a flip oracle of accuracy ``p = 0.XYZ`` (an ErrP sets the step's
reward to -0.75). The lengths were read from those files once (14 Dec 2026) and are
transcribed below; every summary is computed from them.
"""

from __future__ import annotations

import numpy as np

from eeg.published import PAPER_CV_AUC, PAPER_RL, zero_shot_arrow_keys

AUTHORS_RUNS: dict[str, tuple[int, ...]] = {
    "no_feedback": (135, 178, 139, 240, 162),
    "0.50": (931, 623, 332, 313, 540),
    "0.55": (455, 373, 260, 217, 284),
    "0.60": (374, 140, 136, 284, 119),
    "0.65": (153, 195, 126, 170, 109),
    "0.70": (109, 107, 103, 137, 139, 126, 124, 135, 115, 117),
    "0.75": (124, 154, 154, 99, 116, 228, 159, 169, 100, 113),
    "0.80": (78, 91, 122, 113, 107),
    "0.85": (89, 59, 93, 87, 164),
    "0.90": (99, 94, 62, 81, 87),
}
"""Complete episode of each published run, by condition: ``"no_feedback"`` or the flip-oracle
accuracy ``p`` of full access as ``"0.XX"``. Every published run completed."""


def authors_summary(condition: str) -> dict[str, float | int]:
    """Their runs of one condition: n, mean, population std (``ddof=0``, as their plot script's
    ``np.std``), median, min, max."""
    runs = np.asarray(AUTHORS_RUNS[condition], dtype=float)
    return {
        "n": int(runs.size),
        "mean": float(runs.mean()),
        "std": float(runs.std()),
        "median": float(np.median(runs)),
        "min": float(runs.min()),
        "max": float(runs.max()),
    }


__all__ = ["AUTHORS_RUNS", "PAPER_DECODING", "PAPER_RL", "authors_summary"]

PAPER_DECODING: dict[str, dict] = {"cv_auc": PAPER_CV_AUC, "zeroshot_auc": zero_shot_arrow_keys()}
"""The paper's decoding figures as the reproduction's ``results.json`` carries them (from
:mod:`eeg.published`)."""
