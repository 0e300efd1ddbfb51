"""The authors' decoder exactly (eeg.authors_decoder) beside ErrP Lab's and MOABB's.

    .venv/bin/python benchmarks/bench_authors_decoder.py            # 5 subjects, ~5 minutes
    .venv/bin/python benchmarks/bench_authors_decoder.py --quick    # 2 subjects

For every simulated subject: an open-loop Catch and a Maze session (500 actions each, fixed
seeds); AUC of the zero-shot transfer Catch -> Maze (the paper's RL setting) and of 5-fold
CV on the Maze session, for

- ``errp_lab``: :class:`eeg.decoding.ErrPDecoder` on :func:`eeg.preprocessing.epochs_from_raw`
  (its elastic-net strength chosen by inner CV among 1e-4, 1e-3, 1e-2, the default; nested
  inside the 5-fold CV);
- ``errp_lab_fixed_1e-4``: the same with the strength fixed at 1e-4 (the default before);
- ``authors_exact``: :class:`eeg.authors_decoder.AuthorsDecoder` on
  :func:`eeg.authors_decoder.authors_epochs` (their filters, window, rejection,
  under-sampling, SGD + isotonic calibration);
- ``authors_approx``: the earlier port :func:`eeg.decoding.authors_pipeline` (their feature
  chain with ErrP Lab's preprocessing and an ElasticNet);
- ``moabb``: :func:`eeg.decoding.moabb_pipeline`.

The reference in the same run is the paper's figures (zero-shot Catch -> Maze, Maze CV;
``eeg.published``). Writes ``benchmarks/results/authors_decoder.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

import numpy as np  # noqa: E402

from eeg.published import PAPER_CV_AUC, PAPER_ZERO_SHOT  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "authors_decoder.json"
PAPER = {
    "zero_shot_catch_maze": PAPER_ZERO_SHOT[("catch", "maze")],
    "cv_maze": PAPER_CV_AUC["maze"],
}
"""The paper's figures this benchmark compares with, from their one home (eeg.published)."""


def _cv_auc(make, X, y, seed=0) -> float:
    from sklearn.metrics import roc_auc_score
    from sklearn.model_selection import StratifiedKFold

    aucs = []
    for train, test in StratifiedKFold(5, shuffle=True, random_state=seed).split(X, y):
        model = make().fit(X[train], y[train])
        aucs.append(roc_auc_score(y[test], model.decision_function(X[test])))
    return float(np.mean(aucs))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two subjects")
    args = parser.parse_args()
    from sklearn.metrics import roc_auc_score

    from eeg.authors_decoder import AuthorsDecoder, authors_epochs
    from eeg.decoding import ErrPDecoder, authors_pipeline, moabb_pipeline
    from eeg.preprocessing import epochs_from_raw
    from eeg.simulate import cohort, simulate_session

    subjects = cohort()[: 2 if args.quick else 5]
    makers = {
        "errp_lab": (ErrPDecoder, epochs_from_raw),
        "errp_lab_fixed_1e-4": (lambda: ErrPDecoder(alpha=1e-4, alpha_grid=()), epochs_from_raw),
        "authors_exact": (AuthorsDecoder, authors_epochs),
        "authors_approx": (authors_pipeline, epochs_from_raw),
        "moabb": (moabb_pipeline, epochs_from_raw),
    }
    per_subject: dict = {}
    started = time.perf_counter()
    for subject in subjects:
        catch = simulate_session(subject, "catch", 500, seed=7001)
        maze = simulate_session(subject, "maze", 500, seed=7002)
        row = {}
        for name, (make, epochs) in makers.items():
            train, test = epochs(catch), epochs(maze)
            t0 = time.perf_counter()
            model = make().fit(train.X, train.y)
            fit_s = time.perf_counter() - t0
            row[name] = {
                "alpha_chosen": getattr(model, "alpha_", None),
                "zero_shot_catch_maze": float(
                    roc_auc_score(test.y, model.decision_function(test.X))
                ),
                "cv_maze": _cv_auc(make, test.X, test.y),
                "fit_s": fit_s,
                "epochs_train": len(train),
                "epochs_dropped_train": len(train.dropped),
            }
        per_subject[subject.subject_id] = row
        print(subject.subject_id, {k: round(v["zero_shot_catch_maze"], 3) for k, v in row.items()})
    summary = {}
    for name in makers:
        for metric in ("zero_shot_catch_maze", "cv_maze"):
            values = np.array([per_subject[s][name][metric] for s in per_subject])
            summary.setdefault(name, {})[metric] = {
                "mean": float(values.mean()),
                "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0,
            }
        summary[name]["fit_s"] = float(
            np.mean([per_subject[s][name]["fit_s"] for s in per_subject])
        )
    print(f"{'pipeline':<22} {'zero-shot C->M':>16} {'CV maze':>14} {'fit (s)':>8}")
    for name, m in summary.items():
        z, c = m["zero_shot_catch_maze"], m["cv_maze"]
        print(
            f"{name:<22} {z['mean']:.3f} +- {z['std']:.3f}   {c['mean']:.3f} +- {c['std']:.3f}"
            f" {m['fit_s']:8.2f}"
        )
    print(
        f"{'paper':<22} {PAPER['zero_shot_catch_maze'][0]:.2f} +- {PAPER['zero_shot_catch_maze'][1]:.2f}     {PAPER['cv_maze'][0]:.2f} +- {PAPER['cv_maze'][1]:.2f}"
    )
    out = {
        "subjects": list(per_subject),
        "summary": summary,
        "per_subject": per_subject,
        "paper": PAPER,
        "wall_s": time.perf_counter() - started,
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2))
    print(f"wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
