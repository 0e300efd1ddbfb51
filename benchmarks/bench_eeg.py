"""Benchmark of the EEG core: simulator speed, decoder fit and single-epoch latency, and the
paper's decoding evaluation on the simulated cohorts.

Run ``python benchmarks/bench_eeg.py`` (full, a few minutes) or ``--quick`` (seconds);
writes ``benchmarks/results/eeg.json`` and prints a side-by-side table.

Sections:

- ``simulate``: a 15-minute Cyton+Daisy (16 ch, 125 Hz) session (goal: well under 1 s).
- ``decoders``: on the same 1000 epochs x 16 channels of simulated Maze sessions, for ours
  (:class:`eeg.decoding.ErrPDecoder`), the authors' published pipeline and MOABB's
  xDAWN+TS+LR: fit time on all 1000 epochs, 10-fold AUC, and the latency of decoding one
  SAP from its raw window, band-pass filtering included (p50 / p99; goal p99 <= 5 ms).
- ``paper`` (full run only): 10-fold within-game AUC, zero-shot 3x3 matrix, Catch->Maze per
  subject (5-subject cohort, 500 actions per session), subjectivity analyses (12-subject
  cohort, Maze), beside the paper's numbers.

BLAS is limited to one thread (many tiny matrices: threads only add overhead).
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from eeg.published import PAPER_CV_AUC, PAPER_SUBJECTIVITY, PAPER_ZERO_SHOT  # noqa: E402
from games.sap import PAPER_GAME_ORDER  # noqa: E402

PAPER = {
    "cv_auc": PAPER_CV_AUC,
    "zero_shot": PAPER_ZERO_SHOT,
    "subjectivity": {
        "errp_mean": PAPER_SUBJECTIVITY["per_user_mean"]["errp"],
        "errp_std": PAPER_SUBJECTIVITY["per_user_std"]["errp"],
        "non_errp_mean": PAPER_SUBJECTIVITY["per_user_mean"]["non_errp"],
        "non_errp_std": PAPER_SUBJECTIVITY["per_user_std"]["non_errp"],
        "sap_errp": PAPER_SUBJECTIVITY["per_sap"]["errp"],
        "sap_non_errp": PAPER_SUBJECTIVITY["per_sap"]["non_errp"],
        "levene_p": PAPER_SUBJECTIVITY["per_sap"]["levene_p"],
        "omission_acc": PAPER_SUBJECTIVITY["accuracy"]["omission"],
        "commission_acc": PAPER_SUBJECTIVITY["accuracy"]["commission"],
        "top5_commission": PAPER_SUBJECTIVITY["top_commission"]["top5"],
        "top10_commission": PAPER_SUBJECTIVITY["top_commission"]["top10"],
    },
}


def _timeit(fn, repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def bench_simulate(quick: bool) -> dict:
    from eeg.simulate import cohort, simulate_recording, simulate_session
    from games.observed_agent import observation_session

    subject = cohort()[0]
    n_actions = int((15 * 60 - 10) / 1.5)  # 15 minutes including the 10 s pause
    saps = observation_session("maze", n_actions=n_actions, seed=1)
    simulate_recording(subject, saps[:10], seed=0)  # warm-up (imports, montage)
    rec = _timeit(lambda: simulate_recording(subject, saps, seed=2), 3 if quick else 7)
    ses = _timeit(lambda: simulate_session(subject, "maze", n_actions, seed=2), 2 if quick else 5)
    raw = simulate_recording(subject, saps, seed=2)
    return {
        "duration_s": raw.n_times / raw.info["sfreq"],
        "n_channels": len(raw.ch_names),
        "sfreq": raw.info["sfreq"],
        "n_saps": n_actions,
        "simulate_recording_s": {"median": float(np.median(rec)), "min": float(np.min(rec))},
        "simulate_session_s": {"median": float(np.median(ses)), "min": float(np.min(ses))},
        "goal_s": 1.0,
    }


def _epochs(subject, n_sessions: int, n_actions: int, game: str = "maze"):
    from eeg.preprocessing import epochs_from_raw
    from eeg.simulate import simulate_session

    eps = [
        epochs_from_raw(simulate_session(subject, game, n_actions, seed=500 + k))
        for k in range(n_sessions)
    ]
    return np.concatenate([e.X for e in eps]), np.concatenate([e.y for e in eps])


def bench_decoders(quick: bool) -> dict:
    from sklearn.base import clone

    from eeg.decoding import ErrPDecoder, authors_pipeline, moabb_pipeline
    from eeg.evaluation import compare_pipelines
    from eeg.preprocessing import PreprocessingSettings, epoch_window
    from eeg.simulate import cohort
    from games.observed_agent import observation_session

    subject = cohort()[0]
    X, y = _epochs(subject, 2, 500)
    X, y = X[:1000], y[:1000]
    pipes = {
        "errp_lab": ErrPDecoder(),
        "authors": authors_pipeline(),
        "moabb_xdawn_ts_lr": moabb_pipeline(),
    }
    quality = compare_pipelines(X, y, n_splits=5 if quick else 10, pipelines=pipes)
    settings = PreprocessingSettings()
    saps = observation_session("maze", n_actions=60, seed=9)
    rng = np.random.default_rng(0)
    windows = [subject.raw_window_for(s, rng, settings=settings)[:2] for s in saps]
    n_lat = 200 if quick else 1000
    out = {
        "n_epochs": int(len(y)),
        "n_errors": int(y.sum()),
        "epoch_shape": list(X.shape[1:]),
        "pipelines": {},
    }
    for name, pipe in pipes.items():
        fits = _timeit(lambda p=pipe: clone(p).fit(X, y), 1 if quick else 3)
        model = clone(pipe).fit(X, y)
        lat = []
        for i in range(n_lat):
            w, onset = windows[i % len(windows)]
            t0 = time.perf_counter()
            epoch = epoch_window(w, 125.0, onset, settings)
            model.decision_function(epoch[None])
            lat.append(time.perf_counter() - t0)
        lat_ms = np.array(lat[10:]) * 1e3
        filt = _timeit(lambda w=windows[0]: epoch_window(w[0], 125.0, w[1], settings), 200)
        out["pipelines"][name] = {
            "auc": quality[name]["auc"],
            "auc_std_folds": quality[name]["auc_std"],
            "cv_fit_time_s": quality[name]["fit_time_s"],
            "fit_1000_s": float(np.median(fits)),
            "latency_ms": {
                "p50": float(np.percentile(lat_ms, 50)),
                "p99": float(np.percentile(lat_ms, 99)),
                "max": float(lat_ms.max()),
            },  # fmt: skip
            "filter_window_ms_p50": float(np.median(filt) * 1e3),
        }
    out["window_samples"] = int(windows[0][0].shape[1])
    out["latency_goal_p99_ms"] = 5.0
    return out


def bench_paper(quick: bool) -> dict:
    from eeg.evaluation import grand_average, subjectivity, within_game, zero_shot
    from eeg.preprocessing import epochs_from_raw
    from eeg.simulate import cohort, cohort12, simulate_session
    from games.sap import GAMES

    n_actions = 200 if quick else 500
    subjects = cohort()[: 2 if quick else 5]
    sessions = {}
    for s in subjects:
        for gi, game in enumerate(PAPER_GAME_ORDER):
            seed = int(
                np.random.SeedSequence([s.params.seed, GAMES.index(game), 99]).generate_state(1)[0]
            )
            sessions.setdefault(s.subject_id, {})[game] = epochs_from_raw(
                simulate_session(s, game, n_actions, seed=seed)
            )
            del gi
    t0 = time.perf_counter()
    within = within_game(sessions, n_splits=10)
    zs = zero_shot(sessions, within=within)
    ga = grand_average(sessions)
    c12 = cohort12()[: 3 if quick else 12]
    maze12 = {}
    for s in c12:
        seed = int(np.random.SeedSequence([s.params.seed, 2, 98]).generate_state(1)[0])
        maze12[s.subject_id] = epochs_from_raw(simulate_session(s, "maze", n_actions, seed=seed))
    subj = subjectivity(maze12, n_splits=10)
    ga_peaks = {g: {"negative_peak_Fz": v["negative_peak"].get("Fz"), "positive_peak_Cz": v["positive_peak"].get("Cz")}
                for g, v in ga["per_game"].items()}  # fmt: skip
    return {
        "n_actions": n_actions,
        "subjects": [s.subject_id for s in subjects],
        "within_game": within,
        "zero_shot": {
            "matrix": zs["matrix"],
            "per_subject": zs["per_subject"],
            "catch_to_maze": zs["catch_to_maze"],
        },
        "grand_average_peaks": ga_peaks,
        "subjectivity": subj,
        "runtime_s": time.perf_counter() - t0,
    }


def _table(res: dict) -> str:
    lines = []
    s = res["simulate"]
    lines.append("== simulator")
    lines.append(f"  15-min session ({s['n_channels']} ch, {s['sfreq']:g} Hz, {s['n_saps']} SAPs): "
                 f"{s['simulate_recording_s']['median'] * 1e3:.0f} ms median (goal < {s['goal_s'] * 1e3:.0f} ms); "
                 f"with the observed agent {s['simulate_session_s']['median'] * 1e3:.0f} ms")  # fmt: skip
    d = res["decoders"]
    lines.append(f"== decoders on {d['n_epochs']} epochs x {d['epoch_shape'][0]} ch x {d['epoch_shape'][1]} samples "
                 f"({d['n_errors']} errors); latency = raw window ({d['window_samples']} samples) -> filter -> decision")  # fmt: skip
    lines.append(
        f"  {'pipeline':<20} {'AUC (CV)':>9} {'fit 1000':>9} {'lat p50':>8} {'lat p99':>8}"
    )
    for name, p in d["pipelines"].items():
        lines.append(f"  {name:<20} {p['auc']:9.3f} {p['fit_1000_s']:8.2f}s {p['latency_ms']['p50']:7.2f}ms "
                     f"{p['latency_ms']['p99']:7.2f}ms")  # fmt: skip
    lines.append(f"  goal: p99 <= {d['latency_goal_p99_ms']:g} ms")
    if "paper" in res:
        p = res["paper"]
        lines.append(
            f"== paper evaluation (simulated, {len(p['subjects'])} subjects, {p['n_actions']} actions/session)"
        )
        lines.append(f"  {'10-fold AUC':<14} {'simulated':>15} {'paper':>15}")
        for g in PAPER_GAME_ORDER:
            a = p["within_game"]["summary"][g]["auc"]
            m, sd = PAPER["cv_auc"][g]
            lines.append(f"  {g:<14} {a['mean']:7.3f} ± {a['std']:.3f} {m:7.2f} ± {sd:.2f}")
        for g in PAPER_GAME_ORDER:
            ss = p["within_game"]["summary"][g]
            lines.append(
                f"  {g:<14} sensitivity {ss['sensitivity']['mean']:.3f}, specificity {ss['specificity']['mean']:.3f}"
            )
        lines.append(f"  {'zero-shot':<14} {'simulated':>15} {'paper':>15}")
        for (a, b), (m, sd) in PAPER["zero_shot"].items():
            z = p["zero_shot"]["matrix"][a][b]
            lines.append(
                f"  {a + '->' + b:<14} {z['mean']:7.3f} ± {z['std']:.3f} {m:7.3f} ± {sd:.3f}"
            )
        for a, b in (("catch", "wobble"), ("wobble", "catch")):
            z = p["zero_shot"]["matrix"][a][b]
            lines.append(f"  {a + '->' + b:<14} {z['mean']:7.3f} ± {z['std']:.3f} {'-':>15}")
        e1 = p["subjectivity"]["experiment1"]["average"]
        e2 = p["subjectivity"]["experiment2"]
        e4 = p["subjectivity"]["experiment4"]
        ps = PAPER["subjectivity"]
        lines.append("  subjectivity (Maze, 12 subjects)        simulated   paper")
        lines.append(
            f"  per-subject ErrP SAPs mean / std        {e1['errp_mean']:.2f} / {e1['errp_std']:.2f}   {ps['errp_mean']:.2f} / {ps['errp_std']:.2f}"
        )
        lines.append(
            f"  per-subject non-ErrP SAPs mean / std    {e1['non_errp_mean']:.2f} / {e1['non_errp_std']:.2f}   {ps['non_errp_mean']:.2f} / {ps['non_errp_std']:.2f}"
        )
        lines.append(
            f"  per-SAP ErrP mean / std                 {e2['errp']['mean']:.2f} / {e2['errp']['std']:.2f}   {ps['sap_errp'][0]:.2f} / {ps['sap_errp'][1]:.2f}"
        )
        lines.append(
            f"  per-SAP non-ErrP mean / std             {e2['non_errp']['mean']:.2f} / {e2['non_errp']['std']:.2f}   {ps['sap_non_errp'][0]:.2f} / {ps['sap_non_errp'][1]:.2f}"
        )
        lines.append(
            f"  Levene p                                {e2['levene']['p_value']:.3g}      {ps['levene_p']}"
        )
        lines.append(
            f"  omission / commission accuracy          {e4['mean_accuracy']['omission']:.2f} / {e4['mean_accuracy']['commission']:.2f}   {ps['omission_acc']:.2f} / {ps['commission_acc']:.2f}"
        )
        lines.append(
            f"  commissions in top 5 / top 10 SAPs      {e4['top5_commission']} / {e4['top10_commission']}        {ps['top5_commission']} / {ps['top10_commission']}"
        )
        lines.append(
            f"  unique ErrP SAPs: {e4['n_saps']['commission']} commission, {e4['n_saps']['omission']} omission (paper: 37 / 34)"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from threadpoolctl import threadpool_limits

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs, no paper evaluation")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "eeg.json")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    warnings.filterwarnings("ignore", message="pkg_resources is deprecated")
    import mne
    import pyriemann
    import sklearn

    res: dict = {
        "benchmark": "eeg",
        "quick": args.quick,
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpus": __import__("os").cpu_count(),
        },
        "versions": {
            "numpy": np.__version__,
            "mne": mne.__version__,
            "pyriemann": pyriemann.__version__,
            "scikit-learn": sklearn.__version__,
        },  # fmt: skip
        "blas_threads": 1,
    }
    t0 = time.perf_counter()
    with threadpool_limits(limits=1, user_api="blas"):
        res["simulate"] = bench_simulate(args.quick)
        res["decoders"] = bench_decoders(args.quick)
        if not args.quick:
            res["paper"] = bench_paper(args.quick)
    res["runtime_s"] = time.perf_counter() - t0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=1, allow_nan=False), encoding="utf-8")
    print(_table(res))
    print(f"wrote {args.out} in {res['runtime_s']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
