"""The paper's decoding evaluation, as pure functions returning JSON-able dicts.

- :func:`cross_validate` -- 10-fold CV of one session (AUC, sensitivity, specificity and the
  out-of-fold decisions).
- :func:`within_game` -- 10-fold CV per subject and game, mean +/- std over subjects (the
  "Decoding ErrPs" figure).
- :func:`zero_shot` -- train on one game, test on another: the 3x3 matrix (diagonal: 10-fold
  CV) and Catch->Maze per subject beside its 10-fold CV.
- :func:`grand_average` -- error-minus-correct waveforms per game at fronto-central channels.
- :func:`subjectivity` -- the four analyses of "dependence and subjectivity of errors" (per
  subject accuracy on ErrP / non-ErrP SAPs, per-SAP accuracy over users with Levene's test,
  per-state mean/std maps, commission vs omission).
- :func:`compare_pipelines` -- ours, the authors' published pipeline and MOABB's, side by side.

The whole evaluation of each of the platform's decoding jobs, one call each (the job loads
the sessions, calls one of these and stores what it returns):

- :func:`evaluate_decoders` -- :func:`within_game` with the figures' data
  (:func:`eeg.figures.decoder_figures`), the final models (one per subject and game, their
  single-epoch decoding timed) and per game the manual-vs-ErrP comparison row
  (:func:`eeg.labelling.errp_figure`);
- :func:`evaluate_zero_shot` -- :func:`within_game` with the figures' data,
  :func:`zero_shot` and :func:`grand_average`;
- :func:`evaluate_subjectivity` -- :func:`subjectivity`, the out-of-fold decoded labels per
  subject and per state of the game, and their comparison row.

Inputs are :class:`eeg.preprocessing.EpochSet` objects (one per recording), organised as
``sessions[subject_id][game]``. Labels are the oracle outcomes of the SAPs (what a lab knows
about the game the decoder is trained on); predictions always come from decoding the EEG.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from eeg.figures import decoder_figures
from eeg.labelling import (
    decode_time_ms,
    decoded_rates,
    errp_figure,
    session_source,
    tally_states,
)
from eeg.preprocessing import EpochSet
from eeg.stats import error_minus_correct, mean_of, mean_std, std_of
from games.sap import paper_order

__all__ = [
    "compare_pipelines",
    "cross_validate",
    "evaluate_decoders",
    "evaluate_subjectivity",
    "evaluate_zero_shot",
    "grand_average",
    "grid_shape_of",
    "subjectivity",
    "within_game",
    "zero_shot",
]

logger = logging.getLogger(__name__)

Sessions = Mapping[str, Mapping[str, EpochSet]]
StepCallback = Callable[[int, int, str], None]
"""``on_step(done, total, label)``: called after each fold / subject-game of a long
evaluation, for a caller's progress report (it may raise to stop the evaluation there)."""


def _known(ep: EpochSet) -> EpochSet:
    return ep.subset(ep.y >= 0) if (ep.y < 0).any() else ep


def _rates(y: np.ndarray, pred: np.ndarray) -> tuple[float, float]:
    pos, neg = y == 1, y == 0
    sens = float((pred[pos] == 1).mean()) if pos.any() else float("nan")
    spec = float((pred[neg] == 0).mean()) if neg.any() else float("nan")
    return sens, spec


def _make_decoder(decoder):
    from sklearn.base import clone

    from eeg.decoding import ErrPDecoder

    return ErrPDecoder() if decoder is None else clone(decoder)


def cross_validate(
    X: np.ndarray,
    y: np.ndarray,
    *,
    n_splits: int = 10,
    seed: int = 0,
    decoder=None,
    on_step: StepCallback | None = None,
) -> dict:
    """Stratified k-fold cross-validation of the decoder on one set of epochs.

    Parameters
    ----------
    X : ndarray, shape (n_epochs, n_channels, n_times)
    y : ndarray, shape (n_epochs,)
        1 = error, 0 = correct.
    n_splits : int
        Folds (paper: 10).
    seed : int
        Shuffling of the folds.
    decoder : estimator or None
        Cloned per fold; default :class:`eeg.decoding.ErrPDecoder` with default settings.
    on_step : callable or None
        ``on_step(folds_done, n_splits, "fold k/n")`` after each fold.

    Returns
    -------
    result : dict
        ``auc`` (mean of the per-fold AUCs), ``auc_pooled`` (AUC of all out-of-fold
        decisions), ``sensitivity`` / ``specificity`` (means over folds, at each fold's
        threshold), ``fold_auc``, ``decision`` and ``predicted`` (out-of-fold, per epoch),
        ``n_epochs``, ``n_errors``.
    """
    from sklearn.metrics import roc_auc_score
    from sklearn.model_selection import StratifiedKFold

    y = np.asarray(y, dtype=int)
    cv = StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    decision = np.zeros(len(y))
    predicted = np.zeros(len(y), dtype=int)
    fold_auc, sens, spec = [], [], []
    for train, test in cv.split(X, y):
        model = _make_decoder(decoder).fit(X[train], y[train])
        d = np.asarray(model.decision_function(X[test]), dtype=float)
        decision[test] = d
        predicted[test] = (d > 0).astype(int)
        fold_auc.append(float(roc_auc_score(y[test], d)))
        s, p = _rates(y[test], predicted[test])
        sens.append(s)
        spec.append(p)
        if on_step is not None:
            on_step(len(fold_auc), n_splits, f"fold {len(fold_auc)}/{n_splits}")
    return {
        "auc": float(np.mean(fold_auc)),
        "auc_pooled": float(roc_auc_score(y, decision)),
        "sensitivity": float(np.nanmean(sens)),
        "specificity": float(np.nanmean(spec)),
        "fold_auc": fold_auc,
        "decision": decision.tolist(),
        "predicted": predicted.tolist(),
        "n_epochs": int(len(y)),
        "n_errors": int(y.sum()),
    }


def _progress(iterable, desc: str, total: int | None = None, enabled: bool = False):
    if not enabled:
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, desc=desc, total=total, leave=False)


def _nested(
    on_step: StepCallback | None, index: int, n_splits: int, items: int, label: str
) -> StepCallback | None:
    """The folds of item ``index`` (of ``items``, ``n_splits`` folds each) counted among
    all items' folds."""
    if on_step is None:
        return None
    total = items * n_splits

    def step(done: int, _n: int, fold: str) -> None:
        on_step(index * n_splits + done, total, f"{label} {fold}")

    return step


def within_game(
    sessions: Sessions,
    *,
    n_splits: int = 10,
    seed: int = 0,
    decoder=None,
    progress: bool = False,
    on_step: StepCallback | None = None,
    keep_decisions: bool = False,
) -> dict:
    """10-fold CV per subject and game; mean +/- std over subjects per game.

    ``on_step(folds_done, total_folds, "<subject> <game> fold k/n")`` after each fold of
    every subject and game. ``keep_decisions``: also keep each subject-game's out-of-fold
    ``decision`` and its ``labels`` (what :mod:`eeg.figures` draws ROC curves and confusion
    matrices from).

    Returns
    -------
    result : dict
        ``per_subject[subject][game]`` = ``{auc, sensitivity, specificity, n_epochs,
        n_errors, fold_auc}`` and ``summary[game]`` = ``{auc, sensitivity, specificity}`` each
        ``{mean, std, n}`` (std over subjects, ddof 1).
    """
    per_subject: dict = {}
    items = [(s, g) for s in sessions for g in sessions[s]]
    for index, (subject, game) in enumerate(_progress(items, "10-fold CV", len(items), progress)):
        ep = _known(sessions[subject][game])
        r = cross_validate(
            ep.X, ep.y, n_splits=n_splits, seed=seed, decoder=decoder,
            on_step=_nested(on_step, index, n_splits, len(items), f"{subject} {game}"),
        )  # fmt: skip
        kept = ("auc", "auc_pooled", "sensitivity", "specificity", "n_epochs", "n_errors")
        per_subject.setdefault(subject, {})[game] = {k: r[k] for k in kept + ("fold_auc",)}
        if keep_decisions:
            per_subject[subject][game].update(decision=r["decision"], labels=ep.y.tolist())
    games = sorted({g for s in per_subject.values() for g in s}, key=paper_order)
    summary = {
        g: {
            m: mean_std(per_subject[s][g][m] for s in per_subject if g in per_subject[s])
            for m in ("auc", "sensitivity", "specificity")
        }
        for g in games
    }
    return {"n_splits": n_splits, "per_subject": per_subject, "summary": summary}


def zero_shot(
    sessions: Sessions,
    *,
    n_splits: int = 10,
    seed: int = 0,
    decoder=None,
    within: dict | None = None,
    progress: bool = False,
    on_step: StepCallback | None = None,
) -> dict:
    """Zero-shot transfer: train on all epochs of one game, test on another game.

    Parameters
    ----------
    sessions : mapping
        ``sessions[subject][game] -> EpochSet``; a subject's games must share channels.
    within : dict or None
        A :func:`within_game` result to reuse for the diagonal (computed if None).
    on_step : callable or None
        ``on_step(done, total, "<subject> trained on <game>")`` after each model trained on
        one subject's game (and passed to :func:`within_game` when ``within`` is None).

    Returns
    -------
    result : dict
        ``matrix[train][test]`` = ``{mean, std, n}`` of AUC over subjects (diagonal: the
        10-fold CV), ``per_subject[subject][train][test]`` = AUC, ``games`` (order), and
        ``catch_to_maze`` = per subject ``{zero_shot, cv}`` where both games exist.
    """
    from sklearn.metrics import roc_auc_score

    within = within or within_game(
        sessions, n_splits=n_splits, seed=seed, decoder=decoder, progress=progress,
        on_step=on_step,
    )  # fmt: skip
    per_subject: dict = {}
    items = [(s, a) for s in sessions for a in sessions[s]]
    for index, (subject, train_game) in enumerate(
        _progress(items, "zero-shot", len(items), progress), 1
    ):
        games = sessions[subject]
        tr = _known(games[train_game])
        model = None
        for test_game in games:
            if test_game == train_game:
                auc = within["per_subject"][subject][train_game]["auc"]
            else:
                if model is None:
                    model = _make_decoder(decoder).fit(tr.X, tr.y)
                te = _known(games[test_game])
                auc = float(roc_auc_score(te.y, model.decision_function(te.X)))
            per_subject.setdefault(subject, {}).setdefault(train_game, {})[test_game] = auc
        if on_step is not None:
            on_step(index, len(items), f"{subject} trained on {train_game}")
    games = sorted({g for s in sessions.values() for g in s}, key=paper_order)
    matrix = {
        a: {
            b: mean_std(
                per_subject[s][a][b]
                for s in per_subject
                if a in per_subject[s] and b in per_subject[s][a]
            )
            for b in games
        }
        for a in games
    }
    c2m = {
        s: {"zero_shot": per_subject[s]["catch"]["maze"], "cv": per_subject[s]["maze"]["maze"]}
        for s in per_subject
        if "catch" in per_subject[s] and "maze" in per_subject[s]["catch"]
    }
    return {"games": games, "matrix": matrix, "per_subject": per_subject, "catch_to_maze": c2m}


def grand_average(sessions: Sessions, *, channels: tuple[str, ...] = ("Fz", "Cz", "FCz")) -> dict:
    """Grand-average error-minus-correct waveforms per game at fronto-central channels.

    For each subject and game the difference of the mean error epoch and the mean correct
    epoch; the grand average is their mean over subjects.

    Returns
    -------
    result : dict
        ``times`` (s), ``channels`` (those present), ``per_game[game]`` =
        ``{grand_average_uv: {ch: [...]}, per_subject_uv: {subject: {ch: [...]}},
        negative_peak: {ch: {latency, amplitude_uv}}, positive_peak: {...}}``.
    """
    out: dict = {"per_game": {}}
    times = None
    present: list[str] | None = None
    by_game: dict[str, dict[str, np.ndarray]] = {}
    for subject, games in sessions.items():
        for game, ep in games.items():
            ep = _known(ep)
            chans = [c for c in channels if c in ep.ch_names]
            if present is None:
                present, times = chans, ep.times
            idx = [ep.ch_names.index(c) for c in present]
            if not ((ep.y == 1).any() and (ep.y == 0).any()):
                continue
            diff = error_minus_correct(ep.X[:, idx], ep.y == 1, ep.y == 0)
            by_game.setdefault(game, {})[subject] = diff * 1e6
    for game in sorted(by_game, key=paper_order):
        subj = by_game[game]
        ga = np.mean(list(subj.values()), axis=0)
        neg = {c: _peak(times, ga[i], np.argmin, (0.15, 0.35)) for i, c in enumerate(present)}
        pos = {c: _peak(times, ga[i], np.argmax, (0.25, 0.55)) for i, c in enumerate(present)}
        out["per_game"][game] = {
            "grand_average_uv": {c: ga[i].tolist() for i, c in enumerate(present)},
            "per_subject_uv": {
                s: {c: d[i].tolist() for i, c in enumerate(present)} for s, d in subj.items()
            },
            "negative_peak": neg,
            "positive_peak": pos,
        }
    out["times"] = times.tolist() if times is not None else []
    out["channels"] = present or []
    return out


def _peak(times: np.ndarray, wave: np.ndarray, fn, window: tuple[float, float]) -> dict:
    m = (times >= window[0]) & (times <= window[1])
    if not m.any():
        return {"latency": None, "amplitude_uv": None}
    i = np.flatnonzero(m)[fn(wave[m])]
    return {"latency": float(times[i]), "amplitude_uv": float(wave[i])}


def _state_action(sap) -> tuple:
    """The (state, action) pair a SAP shows: what the subjectivity analyses group by."""
    return (tuple(sap.state), int(sap.action))


def subjectivity(
    sessions: Mapping[str, EpochSet],
    *,
    n_splits: int = 10,
    seed: int = 0,
    decoder=None,
    grid_shape: tuple[int, int] | None = (10, 10),
    progress: bool = False,
    on_step: StepCallback | None = None,
    out_of_fold: dict | None = None,
) -> dict:
    """The paper's four subjectivity analyses on one game (Maze in the paper).

    Every trial's prediction is its out-of-fold prediction of a 10-fold CV within the
    subject; a trial is *accurate* when the prediction equals the oracle label. A SAP is a
    unique (state, action); *ErrP SAPs* are the wrong actions, *non-ErrP SAPs* the correct
    ones.

    Parameters
    ----------
    sessions : mapping
        ``subject -> EpochSet`` (one game).
    grid_shape : (int, int) or None
        Shape of the per-state maps (states are (row, col) for Maze); None skips the maps.
    on_step : callable or None
        ``on_step(folds_done, total_folds, "<subject> fold k/n")`` after each fold of the
        per-subject CV.
    out_of_fold : dict or None
        When given, filled with each subject's CV: ``subject -> {"predicted": ndarray of
        int, shape (n_known,), "auc": float}`` (epochs of known outcome, in order), so a
        caller needing the decoded labels does not run the same CV again.

    Returns
    -------
    result : dict
        ``experiment1`` (per subject mean/std over SAPs of the per-SAP accuracy, for ErrP and
        non-ErrP SAPs; the averages; the paired test of the std difference; the std over
        subjects of the per-subject means), ``experiment2`` (per-SAP accuracy pooled over
        users: mean/std for both kinds, Levene's test), ``experiment3`` (per-state
        mean/std maps over users), ``experiment4`` (commission vs omission: counts, mean
        accuracy, how many of the top-5/top-10 SAPs are commissions).
    """
    from scipy import stats

    trials = []  # (subject, sap_key, state, outcome, accurate)
    subjects = list(sessions)
    for index, subject in enumerate(
        _progress(subjects, "subjectivity CV", len(subjects), progress)
    ):
        ep = _known(sessions[subject])
        r = cross_validate(
            ep.X, ep.y, n_splits=n_splits, seed=seed, decoder=decoder,
            on_step=_nested(on_step, index, n_splits, len(subjects), subject),
        )  # fmt: skip
        acc = np.asarray(r["predicted"]) == ep.y
        if out_of_fold is not None:
            out_of_fold[subject] = {"predicted": np.asarray(r["predicted"]), "auc": r["auc"]}
        for sap, a in zip(ep.saps, acc, strict=True):
            trials.append((subject, _state_action(sap), tuple(sap.state), sap.outcome, bool(a)))

    def is_err(outcome: str) -> bool:
        return outcome in ("commission", "omission")

    # Experiment 1: per subject, per-SAP accuracy, then mean/std over SAPs
    exp1: dict = {"per_subject": {}}
    for subject in sessions:
        rows = [t for t in trials if t[0] == subject]
        res = {}
        for kind, pick in (("errp", True), ("non_errp", False)):
            per_sap: dict = {}
            for _, key, _, outcome, a in rows:
                if is_err(outcome) == pick:
                    per_sap.setdefault(key, []).append(a)
            accs = [float(np.mean(v)) for v in per_sap.values()]
            res[kind] = {
                "mean": mean_of(accs),
                "std": std_of(accs, ddof=0),
                "n_saps": len(accs),
                "n_trials": int(sum(len(v) for v in per_sap.values())),
            }
        exp1["per_subject"][subject] = res
    ps = exp1["per_subject"]
    e_std = [
        ps[s]["errp"]["std"]
        for s in ps
        if ps[s]["errp"]["std"] is not None and ps[s]["non_errp"]["std"] is not None
    ]
    n_std = [
        ps[s]["non_errp"]["std"]
        for s in ps
        if ps[s]["errp"]["std"] is not None and ps[s]["non_errp"]["std"] is not None
    ]
    exp1["average"] = {
        "errp_mean": mean_of(ps[s]["errp"]["mean"] for s in ps),
        "errp_std": mean_of(ps[s]["errp"]["std"] for s in ps),
        "non_errp_mean": mean_of(ps[s]["non_errp"]["mean"] for s in ps),
        "non_errp_std": mean_of(ps[s]["non_errp"]["std"] for s in ps),
    }
    exp1["std_difference_test"] = (
        _test(
            stats.ttest_rel(e_std, n_std),
            "paired t-test of per-subject std (ErrP vs non-ErrP SAPs)",
        )
        if len(e_std) > 1
        else None
    )
    exp1["std_over_subjects"] = {
        "errp": std_of([ps[s]["errp"]["mean"] for s in ps]),
        "non_errp": std_of([ps[s]["non_errp"]["mean"] for s in ps]),
    }

    # Experiment 2: per SAP, accuracy pooled over all users' trials
    per_sap: dict = {}
    for _, key, _, outcome, a in trials:
        entry = per_sap.setdefault(key, {"outcome": outcome, "acc": []})
        entry["acc"].append(a)
    sap_acc = {k: float(np.mean(v["acc"])) for k, v in per_sap.items()}
    err_keys = [k for k, v in per_sap.items() if is_err(v["outcome"])]
    ok_keys = [k for k, v in per_sap.items() if v["outcome"] == "correct"]
    e_acc = [sap_acc[k] for k in err_keys]
    c_acc = [sap_acc[k] for k in ok_keys]
    exp2 = {
        "errp": {"mean": mean_of(e_acc), "std": std_of(e_acc, ddof=0), "n_saps": len(e_acc)},
        "non_errp": {"mean": mean_of(c_acc), "std": std_of(c_acc, ddof=0), "n_saps": len(c_acc)},
        "levene": _test(
            stats.levene(e_acc, c_acc), "Levene's test, ErrP vs non-ErrP per-SAP accuracy"
        )
        if len(e_acc) > 1 and len(c_acc) > 1
        else None,
    }

    # Experiment 3: per initial state, mean/std over users of the users' accuracy there
    exp3 = None
    if grid_shape is not None:
        exp3 = {}
        for kind, pick in (("errp", True), ("non_errp", False)):
            per_state_user: dict = {}
            for subject, _, state, outcome, a in trials:
                if is_err(outcome) == pick and len(state) == 2:
                    per_state_user.setdefault(state, {}).setdefault(subject, []).append(a)
            mean = np.full(grid_shape, np.nan)
            std = np.full(grid_shape, np.nan)
            for (r, c), users in per_state_user.items():
                if 0 <= r < grid_shape[0] and 0 <= c < grid_shape[1]:
                    v = [float(np.mean(x)) for x in users.values()]
                    mean[r, c] = np.mean(v)
                    std[r, c] = np.std(v)
            exp3[kind] = {"mean": _grid(mean), "std": _grid(std), "mean_of_std": _nanmean(std)}

    # Experiment 4: commission vs omission among ErrP SAPs
    com = [k for k in err_keys if per_sap[k]["outcome"] == "commission"]
    om = [k for k in err_keys if per_sap[k]["outcome"] == "omission"]
    ranked = sorted(err_keys, key=lambda k: sap_acc[k], reverse=True)
    exp4 = {
        "n_saps": {"commission": len(com), "omission": len(om)},
        "mean_accuracy": {
            "commission": mean_of(sap_acc[k] for k in com),
            "omission": mean_of(sap_acc[k] for k in om),
        },
        "top5_commission": sum(per_sap[k]["outcome"] == "commission" for k in ranked[:5]),
        "top10_commission": sum(per_sap[k]["outcome"] == "commission" for k in ranked[:10]),
        "mannwhitney": _test(
            stats.mannwhitneyu([sap_acc[k] for k in com], [sap_acc[k] for k in om]),
            "Mann-Whitney U, commission vs omission per-SAP accuracy",
        )
        if len(com) > 1 and len(om) > 1
        else None,
    }
    return {
        "n_subjects": len(sessions),
        "n_trials": len(trials),
        "experiment1": exp1,
        "experiment2": exp2,
        "experiment3": exp3,
        "experiment4": exp4,
    }


def _nanmean(a: np.ndarray) -> float | None:
    return float(np.nanmean(a)) if np.isfinite(a).any() else None


def _grid(a: np.ndarray) -> list:
    return [[None if not np.isfinite(x) else float(x) for x in row] for row in a]


def _test(res, name: str) -> dict:
    return {"test": name, "statistic": float(res.statistic), "p_value": float(res.pvalue)}


def compare_pipelines(
    X: np.ndarray,
    y: np.ndarray,
    *,
    n_splits: int = 10,
    seed: int = 0,
    pipelines: dict | None = None,
) -> dict:
    """AUC (k-fold CV) and fit time of ours, the authors' pipeline and MOABB's on one set.

    Returns
    -------
    result : dict
        ``{name: {auc, auc_std (over folds), fit_time_s (mean per fold)}}``.
    """
    from sklearn.base import clone
    from sklearn.metrics import roc_auc_score
    from sklearn.model_selection import StratifiedKFold

    from eeg.decoding import ErrPDecoder, authors_pipeline, moabb_pipeline

    pipelines = pipelines or {
        "errp_lab": ErrPDecoder(),
        "authors": authors_pipeline(),
        "moabb_xdawn_ts_lr": moabb_pipeline(),
    }
    cv = StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    out = {}
    for name, pipe in pipelines.items():
        aucs, times = [], []
        for train, test in cv.split(X, y):
            model = clone(pipe)
            t0 = time.perf_counter()
            model.fit(X[train], y[train])
            times.append(time.perf_counter() - t0)
            aucs.append(float(roc_auc_score(y[test], model.decision_function(X[test]))))
        out[name] = {
            "auc": float(np.mean(aucs)),
            "auc_std": float(np.std(aucs)),
            "fit_time_s": float(np.mean(times)),
        }
    return out


# --------------------------------------------------------------------------- the jobs' evaluations
def _within_game_figures(
    sessions: Sessions, *, n_splits: int, seed: int, decoder, on_step: StepCallback | None
) -> tuple[dict, dict]:
    """:func:`within_game` and its :func:`eeg.figures.decoder_figures`; the per-epoch
    decisions the figures are drawn from are then dropped from the CV's result again (the
    figures' data are kept, not one number per epoch)."""
    within = within_game(
        sessions, n_splits=n_splits, seed=seed, decoder=decoder, on_step=on_step,
        keep_decisions=True,
    )  # fmt: skip
    figures = decoder_figures(sessions, within)
    for games in within["per_subject"].values():
        for cell in games.values():
            cell.pop("decision", None)
            cell.pop("labels", None)
    return within, figures


def evaluate_decoders(
    sessions: Sessions,
    *,
    n_splits: int = 10,
    seed: int = 0,
    decoder=None,
    recordings: Sequence[Mapping] = (),
    evaluation: str = "decoder evaluation",
    settings: Mapping | None = None,
    on_step: StepCallback | None = None,
    on_model: StepCallback | None = None,
) -> dict:
    """The decoder job's evaluation: CV per subject and game, the figures' data, the final
    models and per game the manual-vs-ErrP comparison row.

    Parameters
    ----------
    sessions : mapping
        ``sessions[subject][game] -> EpochSet``; epochs of unknown outcome (y = -1) are left
        out everywhere.
    n_splits, seed : int
        Folds of the CV and their shuffle (:func:`within_game`).
    decoder : estimator or None
        Cloned for every fold and every final model; default
        :class:`eeg.decoding.ErrPDecoder`.
    recordings : sequence of mapping
        What the sessions were read from: per recording its ``game`` (a key of the
        sessions' games) and whether it is ``simulated`` (each row's
        :func:`eeg.labelling.session_source`).
    evaluation : str
        What the rows call this evaluation (``"decoder job"``): their label is
        ``"<game>, <pace>, <evaluation>, <n>-fold CV, <k> subjects (<source>)"``.
    settings : mapping or None
        Stored with each row (:func:`eeg.labelling.errp_figure`): what tells this
        evaluation apart from others (the caller leaves out what does not, such as which
        sessions).
    on_step : callable or None
        ``on_step(folds_done, total_folds, "<subject> <game> fold k/n")`` after each fold of
        the CV.
    on_model : callable or None
        ``on_model(done, n_models, "<subject> <game>")`` after each final model is fitted
        and timed.

    Returns
    -------
    result : dict
        ``within_game`` (:func:`within_game`, without per-epoch decisions), ``figures``
        (per game :func:`eeg.figures.decoder_figures`), ``models`` (per subject and game in
        the sessions' order ``{subject, game, model, n_epochs, ch_names, sfreq}``: the
        decoder fitted on every epoch of known outcome, an estimator, not JSON; the rest
        JSON-able) and ``errp_figures`` (per game in paper order one
        :func:`eeg.labelling.errp_figure`: the subjects' CV specificity and sensitivity as
        TPR on correct / wrong moves, latency = epoch end + median single-epoch decoding
        time of the game's final models).
    """
    within, figures = _within_game_figures(
        sessions, n_splits=n_splits, seed=seed, decoder=decoder, on_step=on_step
    )
    models = []
    decode_ms: dict[str, list[float]] = {}
    final = [(subject, game) for subject, games in sessions.items() for game in games]
    for index, (subject, game) in enumerate(final, 1):
        epochs = _known(sessions[subject][game])
        model = _make_decoder(decoder).fit(epochs.X, epochs.y)
        decode_ms.setdefault(game, []).append(decode_time_ms(model, epochs.X))
        models.append(
            {
                "subject": subject,
                "game": game,
                "model": model,
                "n_epochs": len(epochs.y),
                "ch_names": list(epochs.ch_names),
                "sfreq": float(epochs.sfreq),
            }
        )
        if on_model is not None:
            on_model(index, len(final), f"{subject} {game}")
    per_subject = within["per_subject"]
    rows = []
    for game in sorted(decode_ms, key=paper_order):
        subjects = [s for s in per_subject if game in per_subject[s]]
        rates = [
            (per_subject[s][game]["specificity"], per_subject[s][game]["sensitivity"])
            for s in subjects
        ]
        source = session_source(r for r in recordings if r["game"] == game)
        rows.append(
            errp_figure(
                game=game,
                label=f"{evaluation}, {n_splits}-fold CV, {len(subjects)} subjects ({source})",
                source=source,
                per_subject_rates=rates,
                epoch_end_s=float(sessions[subjects[0]][game].times[-1]),
                decode_ms=decode_ms[game],
                pace_s=figures.get(game, {}).get("pace_s"),
                settings=settings,
            )
        )
    return {"within_game": within, "figures": figures, "models": models, "errp_figures": rows}


def evaluate_zero_shot(
    sessions: Sessions,
    *,
    n_splits: int = 10,
    seed: int = 0,
    decoder=None,
    on_step: StepCallback | None = None,
    on_model: StepCallback | None = None,
    on_averages: Callable[[], None] | None = None,
) -> dict:
    """The zero-shot job's evaluation: the zero-shot matrix with the within-game CV on its
    diagonal, the CV's figures' data and the grand-average waveforms.

    Parameters
    ----------
    sessions : mapping
        ``sessions[subject][game] -> EpochSet``; a subject's games share channels and rate.
    n_splits, seed, decoder :
        As :func:`within_game`'s.
    on_step : callable or None
        ``on_step(folds_done, total_folds, "<subject> <game> fold k/n")`` after each fold of
        the CV.
    on_model : callable or None
        ``on_model(done, total, "<subject> trained on <game>")`` after each zero-shot model
        (:func:`zero_shot`'s ``on_step``).
    on_averages : callable or None
        Called with no arguments before the grand averages, the last step.

    Returns
    -------
    result : dict
        ``within_game`` (without per-epoch decisions), ``zero_shot`` (:func:`zero_shot`),
        ``grand_average`` (:func:`grand_average`) and ``figures`` (per game
        :func:`eeg.figures.decoder_figures`).
    """
    within, figures = _within_game_figures(
        sessions, n_splits=n_splits, seed=seed, decoder=decoder, on_step=on_step
    )
    matrix = zero_shot(
        sessions, n_splits=n_splits, seed=seed, within=within, decoder=decoder, on_step=on_model
    )
    if on_averages is not None:
        on_averages()
    return {
        "within_game": within,
        "zero_shot": matrix,
        "grand_average": grand_average(sessions),
        "figures": figures,
    }


def grid_shape_of(game: str) -> tuple[int, int] | None:
    """The (rows, columns) of ``game``'s per-state maps (:func:`subjectivity`'s experiment
    3): Maze's grid; None for a game whose states are not grid cells."""
    if game != "maze":
        return None
    from games.maze import LAYOUT

    return (len(LAYOUT), len(LAYOUT[0]))


def evaluate_subjectivity(
    sessions: Mapping[str, EpochSet],
    *,
    game: str,
    n_splits: int = 10,
    seed: int = 0,
    decoder=None,
    recordings: Sequence[Mapping] = (),
    evaluation: str = "subjectivity evaluation",
    on_step: StepCallback | None = None,
    on_model: StepCallback | None = None,
) -> dict:
    """The subjectivity job's evaluation: :func:`subjectivity` on one game, each subject's
    out-of-fold decoded labels (TPRs, counts per state of the game) and their comparison row.

    The decoded labels are the out-of-fold predictions of the analyses' own k-fold CV within
    each subject (one CV, not two).

    Parameters
    ----------
    sessions : mapping
        ``subject -> EpochSet`` of ``game`` (SAP epochs: each move's state and outcome).
    game : str
        Which game (the per-state maps' shape, :func:`grid_shape_of`; the row's game).
    n_splits, seed, decoder :
        As :func:`cross_validate`'s.
    recordings : sequence of mapping
        What the sessions were read from, each with its ``simulated`` flag (the row's
        :func:`eeg.labelling.session_source`).
    evaluation : str
        What the row calls this evaluation (``"subjectivity job"``).
    on_step : callable or None
        :func:`subjectivity`'s ``on_step`` (the one CV of the job).
    on_model : callable or None
        ``on_model(done, n_subjects, "<subject>")`` after each subject's decoder is fitted on
        all its epochs to time single-epoch decoding (a full fit each, with its inner CV).

    Returns
    -------
    result : dict
        ``n_splits``, ``grid_shape`` (list or None), ``analyses`` (:func:`subjectivity`),
        ``per_subject_decoded`` (per subject ``{tpr_correct, tpr_incorrect, n_correct,
        n_wrong, auc}``, :func:`eeg.labelling.decoded_rates` of its out-of-fold labels),
        ``trials`` (per state of the game, sorted, ``{state, actions, wrong, decoded_error,
        commission, omission}``: :func:`eeg.labelling.tally_states` over every subject)
        and ``errp_figures`` (one :func:`eeg.labelling.errp_figure`: latency = epoch end +
        median single-epoch decoding time of a decoder fitted on each subject's epochs).
    """
    grid = grid_shape_of(game)
    out_of_fold: dict = {}
    analyses = subjectivity(
        sessions, n_splits=n_splits, seed=seed, decoder=decoder, grid_shape=grid,
        on_step=on_step, out_of_fold=out_of_fold,
    )  # fmt: skip
    states: dict[tuple, dict] = {}
    decoded, rates, decode_ms = {}, [], []
    subjects = sorted(sessions.items())
    for subject, epochs in subjects:
        epochs = _known(epochs)
        X, y = epochs.X, np.asarray(epochs.y)
        cv = out_of_fold[subject]
        predicted = cv["predicted"]
        tpr_correct, tpr_incorrect = decoded_rates(y, predicted)
        decoded[subject] = {
            "tpr_correct": tpr_correct,
            "tpr_incorrect": tpr_incorrect,
            "n_correct": int((y == 0).sum()),
            "n_wrong": int((y == 1).sum()),
            "auc": cv["auc"],
        }
        rates.append((tpr_correct, tpr_incorrect))
        tally_states(epochs.saps, y, predicted, states)
        decode_ms.append(decode_time_ms(_make_decoder(decoder).fit(X, y), X))
        if on_model is not None:
            on_model(len(decode_ms), len(subjects), subject)
    source = session_source(recordings)
    row = errp_figure(
        game=game,
        label=f"{evaluation}, {n_splits}-fold CV, {len(sessions)} subjects ({source})",
        source=source,
        per_subject_rates=rates,
        epoch_end_s=float(next(iter(sessions.values())).times[-1]),
        decode_ms=decode_ms,
    )
    return {
        "n_splits": n_splits,
        "grid_shape": list(grid) if grid else None,
        "analyses": analyses,
        "per_subject_decoded": decoded,
        "trials": [{"state": list(state), **counts} for state, counts in sorted(states.items())],
        "errp_figures": [row],
    }
