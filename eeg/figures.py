"""The data of a decoder's figures, as JSON-able dicts: what a dashboard draws, computed here.

- :func:`roc_points` / :func:`mean_roc` -- ROC curves of out-of-fold decisions, one subject's
  and the vertical average over subjects (mean +/- SD of the TPR on a common FPR grid).
- :func:`confusion_at` -- the confusion matrix at the decoder's operating point (decision > 0,
  the threshold the decoder labels with).
- :func:`difference_wave` / :func:`combine_waves` -- the error-minus-correct waveform at the
  fronto-central channels, with a 95 % band and the numbers of epochs and subjects.
- :func:`mean_interval` -- a mean with its 95 % t-interval (across subjects, or folds).
- :func:`chance_auc` -- the AUC of a decoder that guesses, and how high guessing reaches.
- :func:`median_pace_s` -- the time between consecutive actions of a recording.
- :func:`decoder_figures` -- all of the above per game, from
  :func:`eeg.evaluation.within_game` run with ``keep_decisions=True``.

No Django here; the platform stores the result and draws it (``platform/core/svg.py``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from eeg.preprocessing import EpochSet
from games.sap import paper_order

__all__ = [
    "FRONTO_CENTRAL",
    "MIN_SUBJECTS_ACROSS",
    "auc_interval",
    "chance_auc",
    "combine_waves",
    "confusion_at",
    "decoder_figures",
    "difference_wave",
    "mean_interval",
    "mean_roc",
    "median_pace_s",
    "roc_points",
]

FRONTO_CENTRAL = ("Fz", "FCz", "Cz", "FC1", "FC2")
"""The symmetric fronto-central channels whose mean the error-minus-correct waveform shows
(those of them a recording has)."""

ROC_GRID = 51
"""False-positive rates (0 to 1) the averaged ROC curve is given at."""


def _round(values, digits: int = 5) -> list:
    return [None if v is None or not math.isfinite(v) else round(float(v), digits) for v in values]


def mean_interval(values: Iterable[float | None], *, level: float = 0.95) -> dict:
    """Mean of ``values`` (None / NaN left out) with its two-sided t-interval.

    Returns
    -------
    dict
        ``mean``, ``sd`` (ddof 1), ``n``, ``low``, ``high`` (None with fewer than two
        values: one number has no interval) and ``level``.
    """
    from scipy import stats

    kept = np.asarray([float(v) for v in values if v is not None and math.isfinite(float(v))])
    out = {"mean": None, "sd": None, "n": int(len(kept)), "low": None, "high": None}
    out["level"] = level
    if len(kept) == 0:
        return out
    out["mean"] = float(kept.mean())
    if len(kept) < 2:
        return out
    sd = float(kept.std(ddof=1))
    half = float(stats.t.ppf(0.5 + level / 2, len(kept) - 1)) * sd / math.sqrt(len(kept))
    out.update(sd=sd, low=out["mean"] - half, high=out["mean"] + half)
    return out


MIN_SUBJECTS_ACROSS = 5
"""From this many subjects on, intervals are across subjects (Student's t on the subjects'
values); with fewer, a t-interval on so few values says little (two subjects: t = 12.7), so
the AUC's interval is across all their folds and the waveform's band is by epochs."""


def auc_interval(cells: Sequence[dict], *, level: float = 0.95) -> dict:
    """The mean AUC of subjects' cross-validations with its ``level`` t-interval, clipped
    to [0, 1]: across subjects (:data:`MIN_SUBJECTS_ACROSS` or more), else across every
    fold of every subject (``fold_auc``); ``across`` names which, ``n`` how many values.

    ``cells``: :func:`eeg.evaluation.within_game`'s ``per_subject[subject][game]`` entries.
    """
    folds = [a for c in cells for a in (c.get("fold_auc") or [])]
    if len(cells) >= MIN_SUBJECTS_ACROSS or not folds:
        out = {**mean_interval((c["auc"] for c in cells), level=level), "across": "subjects"}
    else:
        out = mean_interval(folds, level=level)
        out["across"] = f"folds of {len(cells)} subject{'s' if len(cells) != 1 else ''}"
        # the mean AUC shown is the subjects' (each the mean of its folds), as in the tables
        out["mean"] = mean_interval(c["auc"] for c in cells)["mean"]
    if out["low"] is not None:
        out["low"], out["high"] = max(0.0, out["low"]), min(1.0, out["high"])
    return out


def chance_auc(n_errors: int, n_correct: int, *, level: float = 0.95) -> dict:
    """The AUC of a decoder that guesses (0.5) and the ``level`` quantile of the AUCs guessing
    reaches on ``n_errors`` error and ``n_correct`` correct epochs (the Mann-Whitney null:
    SD = sqrt((n1 + n2 + 1) / (12 n1 n2)), normal approximation): an AUC above ``upper`` is
    better than chance at that level, one-sided.
    """
    from scipy import stats

    if n_errors < 1 or n_correct < 1:
        return {"chance": 0.5, "upper": None, "level": level}
    sd = math.sqrt((n_errors + n_correct + 1) / (12 * n_errors * n_correct))
    return {
        "chance": 0.5,
        "upper": min(1.0, 0.5 + float(stats.norm.ppf(level)) * sd),
        "level": level,
    }


def roc_points(labels: Sequence[int], decision: Sequence[float]) -> dict:
    """One ROC curve: ``fpr``, ``tpr`` (from (0, 0) to (1, 1)) and its ``auc``.

    ``labels``: 1 error, 0 correct; ``decision``: higher = more likely an error.
    """
    from sklearn.metrics import roc_auc_score, roc_curve

    y = np.asarray(labels, dtype=int)
    d = np.asarray(decision, dtype=float)
    if len(np.unique(y)) < 2:
        raise ValueError("a ROC curve needs both error and correct epochs")
    fpr, tpr, _ = roc_curve(y, d)
    return {"fpr": fpr.tolist(), "tpr": tpr.tolist(), "auc": float(roc_auc_score(y, d))}


def mean_roc(curves: Sequence[dict], *, points: int = ROC_GRID) -> dict:
    """Vertical average of ROC curves (:func:`roc_points`): at each FPR of a common grid the
    mean TPR over the curves and its SD (0 for a single curve), with ``n`` curves.
    """
    grid = np.linspace(0.0, 1.0, points)
    # The TPR at an FPR is the highest the curve reaches there (a step's top).
    rows = []
    for curve in curves:
        fpr, tpr = np.asarray(curve["fpr"]), np.asarray(curve["tpr"])
        rows.append([float(tpr[fpr <= f + 1e-12].max()) for f in grid])
    if not rows:
        return {"fpr": grid.tolist(), "tpr": [], "tpr_sd": [], "n": 0}
    array = np.asarray(rows)
    sd = array.std(axis=0, ddof=1) if len(rows) > 1 else np.zeros(points)
    return {
        "fpr": _round(grid, 4),
        "tpr": _round(array.mean(axis=0), 4),
        "tpr_sd": _round(sd, 4),
        "n": len(rows),
    }


def confusion_at(
    labels: Sequence[int], decision: Sequence[float], *, threshold: float = 0.0
) -> dict:
    """Counts of the decoded labels at ``threshold`` (decision > threshold = "error"):
    ``tp`` errors decoded as errors, ``fn`` errors missed, ``tn`` correct moves decoded
    correct, ``fp`` correct moves decoded as errors; with ``sensitivity`` = tp / (tp + fn)
    and ``specificity`` = tn / (tn + fp) (None without such epochs)."""
    y = np.asarray(labels, dtype=int)
    predicted = np.asarray(decision, dtype=float) > threshold
    tp = int((predicted & (y == 1)).sum())
    fn = int((~predicted & (y == 1)).sum())
    tn = int((~predicted & (y == 0)).sum())
    fp = int((predicted & (y == 0)).sum())
    return {
        "threshold": threshold,
        "tp": tp,
        "fn": fn,
        "tn": tn,
        "fp": fp,
        "sensitivity": tp / (tp + fn) if tp + fn else None,
        "specificity": tn / (tn + fp) if tn + fp else None,
    }


def add_confusions(confusions: Iterable[dict]) -> dict:
    """Several subjects' :func:`confusion_at` summed (one operating point each)."""
    confusions = list(confusions)
    total = {k: sum(c[k] for c in confusions) for k in ("tp", "fn", "tn", "fp")}
    thresholds = {c["threshold"] for c in confusions}
    return {
        "threshold": thresholds.pop() if len(thresholds) == 1 else None,
        **total,
        "sensitivity": total["tp"] / (total["tp"] + total["fn"])
        if total["tp"] + total["fn"]
        else None,
        "specificity": total["tn"] / (total["tn"] + total["fp"])
        if total["tn"] + total["fp"]
        else None,
    }


def difference_wave(epochs: EpochSet, *, channels: Sequence[str] = FRONTO_CENTRAL) -> dict | None:
    """Error-minus-correct average of one subject's epochs at the mean of ``channels`` (those
    present), in µV, with the standard error of the difference by epochs (Welch).

    Returns None when the epochs lack error or correct epochs or every one of ``channels``.
    """
    picks = [epochs.ch_names.index(c) for c in channels if c in epochs.ch_names]
    y = np.asarray(epochs.y)
    if not picks or not (y == 1).any() or not (y == 0).any():
        return None
    signal = epochs.X[:, picks].mean(axis=1) * 1e6  # (n_epochs, n_times), µV
    error, correct = signal[y == 1], signal[y == 0]

    def var_of_mean(a: np.ndarray) -> np.ndarray:
        return a.var(axis=0, ddof=1) / len(a) if len(a) > 1 else np.zeros(a.shape[1])

    return {
        "times": _round(epochs.times, 4),
        "channels": [epochs.ch_names[i] for i in picks],
        "difference_uv": (error.mean(0) - correct.mean(0)).tolist(),
        "se_uv": np.sqrt(var_of_mean(error) + var_of_mean(correct)).tolist(),
        "n_error": int(len(error)),
        "n_correct": int(len(correct)),
    }


def combine_waves(
    waves: Sequence[dict], *, level: float = 0.95, min_subjects: int = MIN_SUBJECTS_ACROSS
) -> dict | None:
    """The mean of subjects' :func:`difference_wave` with a ``level`` band: across subjects
    (t-interval of the mean) from ``min_subjects`` on, else by epochs (normal; the standard
    error of the mean of the subjects' differences, sqrt(sum se_i^2) / n). ``band_uv`` is the
    band's half-width at each time; ``band`` says which.
    """
    from scipy import stats

    waves = [w for w in waves if w is not None]
    if not waves:
        return None
    length = min(len(w["difference_uv"]) for w in waves)
    array = np.asarray([w["difference_uv"][:length] for w in waves])
    mean = array.mean(axis=0)
    if len(waves) >= max(2, min_subjects):
        t = float(stats.t.ppf(0.5 + level / 2, len(waves) - 1))
        half = t * array.std(axis=0, ddof=1) / math.sqrt(len(waves))
        band = f"{level:.0%} interval of the mean across {len(waves)} subjects"
    else:
        se = np.sqrt(np.sum([np.asarray(w["se_uv"][:length]) ** 2 for w in waves], axis=0))
        half = float(stats.norm.ppf(0.5 + level / 2)) * se / len(waves)
        who = "one subject" if len(waves) == 1 else f"{len(waves)} subjects"
        band = f"{level:.0%} interval by epochs ({who})"
    return {
        "times": waves[0]["times"][:length],
        "channels": sorted({c for w in waves for c in w["channels"]}, key=FRONTO_CENTRAL.index),
        "mean_uv": _round(mean, 4),
        "band_uv": _round(half, 4),
        "band": band,
        "n_subjects": len(waves),
        "n_error": sum(w["n_error"] for w in waves),
        "n_correct": sum(w["n_correct"] for w in waves),
    }


def median_pace_s(onsets: Sequence[float]) -> float | None:
    """The pace of a recording: the median time (s) between consecutive actions' onsets,
    rounded to 0.01 s (pauses between episodes do not move a median; None with fewer than
    two known onsets)."""
    values = np.asarray([v for v in onsets if v is not None and math.isfinite(v)], dtype=float)
    steps = np.diff(values)
    steps = steps[steps > 0]
    return round(float(np.median(steps)), 2) if len(steps) else None


def decoder_figures(
    sessions: Mapping[str, Mapping[str, EpochSet]],
    within: dict,
    *,
    channels: Sequence[str] = FRONTO_CENTRAL,
    level: float = 0.95,
) -> dict:
    """Per game, what a decoder job's page draws: the averaged ROC curve with chance, the
    confusion matrix at the operating point (decision > 0) summed over subjects, the
    error-minus-correct waveform with its band, and the mean AUC with its interval (across
    subjects, or across one subject's folds).

    Parameters
    ----------
    sessions : ``sessions[subject][game] -> EpochSet`` (the epochs ``within`` was run on).
    within : :func:`eeg.evaluation.within_game` with ``keep_decisions=True``.
    """
    per_subject = within["per_subject"]
    games = sorted({g for s in per_subject.values() for g in s}, key=paper_order)
    out: dict = {}
    for game in games:
        cells = [(s, per_subject[s][game]) for s in sorted(per_subject) if game in per_subject[s]]
        curves, confusions = [], []
        for _subject, cell in cells:
            if "decision" not in cell:
                raise ValueError("within_game must be run with keep_decisions=True")
            labels, decision = cell["labels"], cell["decision"]
            if len(set(labels)) == 2:
                curves.append(roc_points(labels, decision))
            confusions.append(confusion_at(labels, decision))
        auc = auc_interval([c for _s, c in cells], level=level)
        n_errors = sum(c["n_errors"] for _s, c in cells)
        n_epochs = sum(c["n_epochs"] for _s, c in cells)
        waves = [
            difference_wave(_known(sessions[s][game]), channels=channels)
            for s, _c in cells
            if s in sessions and game in sessions[s]
        ]
        out[game] = {
            "subjects": [s for s, _c in cells],
            "auc": auc,
            # Guessing, on one subject's epochs (the smallest set a mean AUC is of).
            "chance": chance_auc(
                min(c["n_errors"] for _s, c in cells),
                min(c["n_epochs"] - c["n_errors"] for _s, c in cells),
                level=level,
            ),
            "roc": mean_roc(curves),
            "confusion": add_confusions(confusions),
            "waveform": combine_waves(waves, level=level),
            "n_epochs": n_epochs,
            "n_errors": n_errors,
            "pace_s": median_pace_s(
                np.concatenate([sessions[s][game].onsets for s, _c in cells if s in sessions])
            )
            if cells
            else None,
        }
    return out


def _known(ep: EpochSet) -> EpochSet:
    return ep.subset(ep.y >= 0) if (ep.y < 0).any() else ep
