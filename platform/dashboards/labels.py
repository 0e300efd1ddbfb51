"""The one label table of the dashboards: what a person reads instead of a raw key.

Settings keys (a job's settings, those of every kind, decoder settings to come: band,
window, baseline, channels, classifier) and table columns are both looked up here; a key
that is not in the table is shown with its underscores as spaces, never dropped.
"""

from __future__ import annotations

LABELS = {
    # settings of the decoding kinds
    "recordings": "sessions",
    "n_splits": "cross-validation folds",
    "seed": "seed",
    "band": "band-pass (Hz)",
    "l_freq": "high-pass (Hz)",
    "h_freq": "low-pass (Hz)",
    "filter_order": "filter order",
    "window": "epoch window (s)",
    "tmin": "epoch start (s)",
    "tmax": "epoch end (s)",
    "baseline": "baseline (s)",
    "channels": "channels",
    "picks": "channels",
    "classifier": "classifier",
    "nfilter": "xDAWN filters per class",
    "nelec": "virtual electrodes kept",
    "ts_metric": "tangent-space metric",
    "alpha": "elastic-net strength (fixed)",
    "alpha_grid": "elastic-net strengths tried (inner CV)",
    "C": "inverse regularisation C (fixed)",
    "C_grid": "inverse regularisation C tried (inner CV)",
    "resample": "resampled to (Hz)",
    "reject_uv": "rejection threshold (µV)",
    "game": "game",
    # settings of the RL kinds (rl.settings.Settings)
    "experiments": "experiment",
    "method": "method",
    "protocol": "protocol",
    "feedback": "feedback",
    "kind": "kind",
    "n_trajectories": "trajectories labelled",
    "n_seeds": "seeds",
    "seeds": "seeds",
    "max_episodes": "episode cap",
    "success_window": "success window (episodes)",
    "subjects": "subjects",
    # table columns
    "subject": "subject",
    "train": "trained on",
    "test": "tested on",
    "auc": "AUC",
    "auc_mean": "AUC",
    "auc_std": "AUC SD",
    "sensitivity": "sensitivity",
    "sensitivity_mean": "sensitivity",
    "specificity": "specificity",
    "specificity_mean": "specificity",
    "complete_episode_median": "complete episode (median)",
    "complete_episode_mean": "complete episode (mean)",
    "completion_rate": "runs completed",
    "queries_mean": "queries (mean)",
    "errp_accuracy_mean": "accuracy on ErrP SAPs",
    "non_errp_accuracy_mean": "accuracy on non-ErrP SAPs",
    "tpr_incorrect": "TPR on wrong moves",
    "tpr_correct": "TPR on correct moves",
}


def label(key: str) -> str:
    """The label of ``key``: from :data:`LABELS`, else the key with spaces for underscores.

    A dotted or indexed path (``experiments[2].feedback.kind``) is labelled part by part:
    ``experiment 3 · feedback · kind``.
    """
    parts = []
    for part in str(key).split("."):
        name, _, index = part.partition("[")
        text = LABELS.get(name, name.replace("_", " "))
        if index:
            text += f" {int(index.rstrip(']')) + 1}"
        parts.append(text)
    return " · ".join(parts)


def flat_settings(value, prefix: str = "") -> dict:
    """Settings as ``{path: value}``: dicts by dotted keys, lists of dicts by index."""
    if isinstance(value, dict):
        out = {}
        for key in sorted(value):
            out.update(flat_settings(value[key], f"{prefix}.{key}" if prefix else str(key)))
        return out
    if isinstance(value, list) and any(isinstance(v, dict) for v in value):
        out = {}
        for index, item in enumerate(value):
            out.update(flat_settings(item, f"{prefix}[{index}]"))
        return out
    return {prefix: value}


NONE_TEXT = {"channels": "every EEG channel", "baseline": "no baseline"}
"""What an unset (null) setting means, where "none" would mislead."""
RANGES = ("band", "window", "baseline")
"""Settings that are a [low, high] pair, shown as "low – high"."""


def setting_text(value, key: str = "") -> str:
    """A setting as a person reads it: lists joined, ranges as "low – high", ``None`` as
    what it means for ``key`` (:data:`NONE_TEXT`) or "none"."""
    name = str(key).rsplit(".", 1)[-1]
    if value is None:
        return NONE_TEXT.get(name, "none")
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, list):
        if name in RANGES and len(value) == 2 and not any(isinstance(v, list) for v in value):
            return (
                f"{value[0]:g} – {value[1]:g}"
                if all(isinstance(v, (int, float)) for v in value)
                else " – ".join(str(v) for v in value)
            )
        return ", ".join(setting_text(v) for v in value) if value else "none"
    return str(value)


def settings_rows(settings: dict) -> list[dict]:
    """Settings as labelled rows (nested ones by their path), the sessions first."""
    flat = flat_settings(settings or {})
    order = sorted(flat, key=lambda k: (k != "recordings", k))
    return [{"key": k, "label": label(k), "value": setting_text(flat[k], k)} for k in order]
