"""A lab's own data: ErrP Lab's decoder beside an independent pyRiemann pipeline.

    .venv/bin/python benchmarks/bench_decoder_own_data.py            # 9 shapes, a few minutes
    .venv/bin/python benchmarks/bench_decoder_own_data.py --quick    # 3 small shapes

Real-shaped recordings of another lab, simulated (no public ErrP recording is at hand
offline): 4 channels (a Muse headband), 16 and 64 channels, at 256, 500 and 1000 Hz, with
300 to 1000 events, of which 20 % are "error" events. Each recording is continuous EEG --
spatially mixed background sources with a 1/f-like spectrum, an alpha rhythm, sensor noise,
about 20 µV -- with a visual evoked response after every event and, after error events only,
an error-related negativity (~250 ms) and positivity (~350 ms) with a fronto-central
topography, trial-to-trial amplitude variability and latency jitter. Events are plain
annotations ("error" / "correct"), decoded the way ``errp decode cv FILE --error-events
error --correct-events correct --band 1 10`` does: :func:`eeg.preprocessing.epochs_from_events`
with a 1-10 Hz band, the paper's 0-0.8 s window and -0.2-0 s baseline.

On the same epochs and the same 5 stratified folds:

- ``errp_paper``: :class:`eeg.decoding.ErrPDecoder` as shipped (Algorithm 1: xDAWN
  covariances, electrode selection 8, log-Euclidean tangent space, L1, elastic net with its
  strength chosen by an inner 3-fold CV, threshold);
- ``errp_lr``: the same features, ``classifier="lr"`` (logistic regression, C by inner CV);
- ``errp_paper_riemann_ts``: the paper's decoder with the tangent space at pyRiemann's
  default metric (``--ts-metric riemann``) instead of the paper's log-Euclidean one;
- ``pyriemann_ref`` (the reference, independent of ErrP Lab's code):
  ``XdawnCovariances(nfilter=4, estimator="lwf") -> TangentSpace(metric="riemann") ->
  LogisticRegression()``, pyRiemann's and scikit-learn's defaults otherwise.

Per shape: the mean and std of the fold AUCs, the difference to the reference, and the time
to fit and decode all folds (one BLAS thread). Written to
``benchmarks/results/decoder_own_data.json``. Issue 22 asks for "within 0.02 AUC (mean) of the
pyRiemann pipeline" on real public EEG; these are simulated recordings, and say nothing about
real ones beyond the shapes.
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

import numpy as np  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "decoder_own_data.json"
logger = logging.getLogger("bench_decoder_own_data")

SHAPES = [  # (channels, Hz, events)
    (4, 256, 1000),
    (4, 500, 1000),
    (4, 1000, 1000),
    (16, 256, 1000),
    (16, 500, 1000),
    (16, 1000, 500),
    (64, 256, 1000),
    (64, 500, 500),
    (64, 1000, 300),
]
QUICK = [(4, 256, 300), (16, 500, 300), (64, 256, 300)]
P_ERROR = 0.2
BAND = (1.0, 10.0)


def simulate_recording(n_channels: int, sfreq: float, n_events: int, seed: int):
    """A continuous recording with "error"/"correct" annotations (see the module docstring).

    Returns
    -------
    raw : mne.io.RawArray
        Volts, shape (n_channels, n_samples), events about 1.2 s apart.
    """
    import mne
    from scipy.signal import lfilter

    rng = np.random.default_rng(seed)
    isi = 1.2
    n = int((n_events * isi + 4.0) * sfreq)
    # electrode positions on a unit half-sphere, sources at random positions
    pos = rng.normal(size=(n_channels, 3))
    pos[:, 2] = np.abs(pos[:, 2])
    pos /= np.linalg.norm(pos, axis=1, keepdims=True)
    n_src = max(4, n_channels // 2)
    src_pos = rng.normal(size=(n_src, 3))
    src_pos /= np.linalg.norm(src_pos, axis=1, keepdims=True)
    mixing = np.exp(-(((pos[:, None, :] - src_pos[None]) ** 2).sum(-1)) / 0.5)
    # 1/f-like background: a sum of AR(1) processes of different time constants
    src = np.zeros((n_src, n))
    for a, g in ((0.999, 0.3), (0.99, 1.0), (0.9, 1.0)):
        src += g * lfilter(
            [1.0], [1.0, -(a ** (250.0 / sfreq))], rng.standard_normal((n_src, n)), axis=1
        )
    t = np.arange(n) / sfreq
    alpha = np.sin(2 * np.pi * (10.0 + 0.3 * rng.standard_normal()) * t + rng.uniform(0, 6.3))
    src[: max(1, n_src // 4)] += 3.0 * alpha * (1 + 0.5 * np.sin(2 * np.pi * 0.1 * t))
    data = mixing @ src
    data *= 20e-6 / data.std()
    data += rng.standard_normal((n_channels, n)) * 5e-6
    # events and evoked responses
    onsets = 2.0 + np.arange(n_events) * isi + rng.uniform(-0.15, 0.15, n_events)
    is_error = rng.random(n_events) < P_ERROR
    fc = np.array([0.0, 0.35, 0.94])  # fronto-central (FCz-like) direction
    topo_err = np.exp(-((pos - fc) ** 2).sum(1) / 0.6)
    occ = np.array([0.0, -0.8, 0.6])
    topo_vis = np.exp(-((pos - occ) ** 2).sum(1) / 0.6)
    tt = np.arange(int(0.9 * sfreq)) / sfreq
    for onset, err in zip(onsets, is_error, strict=True):
        i = int(round(onset * sfreq))
        vis = 3e-6 * rng.lognormal(0, 0.3) * np.exp(-(((tt - 0.15) / 0.04) ** 2))
        data[:, i : i + len(tt)] += topo_vis[:, None] * vis[None]
        if err:
            j = rng.normal(0, 0.03)
            amp = 6e-6 * rng.lognormal(0, 0.4)
            wave = -0.8 * np.exp(-(((tt - 0.25 - j) / 0.04) ** 2)) + np.exp(
                -(((tt - 0.36 - j) / 0.07) ** 2)
            )
            data[:, i : i + len(tt)] += topo_err[:, None] * (amp * wave)[None]
    info = mne.create_info([f"E{k:02d}" for k in range(n_channels)], float(sfreq), "eeg")
    raw = mne.io.RawArray(data, info, verbose="error")
    desc = ["error" if e else "correct" for e in is_error]
    raw.set_annotations(mne.Annotations(onsets, np.zeros(n_events), desc))
    return raw


def pipelines():
    from pyriemann.estimation import XdawnCovariances
    from pyriemann.tangentspace import TangentSpace
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline

    from eeg.decoding import ErrPDecoder

    return {
        "errp_paper": lambda: ErrPDecoder(),
        "errp_lr": lambda: ErrPDecoder(classifier="lr"),
        "errp_paper_riemann_ts": lambda: ErrPDecoder(ts_metric="riemann"),
        "pyriemann_ref": lambda: make_pipeline(
            XdawnCovariances(nfilter=4, estimator="lwf"),
            TangentSpace(metric="riemann"),
            LogisticRegression(max_iter=1000),
        ),
    }


def run_shape(n_channels: int, sfreq: int, n_events: int, seed: int) -> dict:
    from sklearn.metrics import roc_auc_score
    from sklearn.model_selection import StratifiedKFold

    from eeg.events import EventMapping
    from eeg.preprocessing import PreprocessingSettings, epochs_from_events

    raw = simulate_recording(n_channels, sfreq, n_events, seed)
    t0 = time.perf_counter()
    settings = PreprocessingSettings(l_freq=BAND[0], h_freq=BAND[1])
    ep = epochs_from_events(raw, EventMapping(("error",), ("correct",)), settings, task="sim")
    t_pre = time.perf_counter() - t0
    folds = list(StratifiedKFold(5, shuffle=True, random_state=seed).split(ep.X, ep.y))
    out = {
        "n_channels": n_channels,
        "sfreq": sfreq,
        "n_events": n_events,
        "n_epochs": len(ep),
        "n_errors": int(ep.y.sum()),
        "epoch_shape": list(ep.X.shape[1:]),
        "preprocessing_s": round(t_pre, 3),
        "pipelines": {},
    }
    for name, make in pipelines().items():
        aucs = []
        t0 = time.perf_counter()
        for train, test in folds:
            model = make().fit(ep.X[train], ep.y[train])
            aucs.append(float(roc_auc_score(ep.y[test], model.decision_function(ep.X[test]))))
        out["pipelines"][name] = {
            "auc": float(np.mean(aucs)),
            "auc_std": float(np.std(aucs)),
            "fold_auc": aucs,
            "time_s": round(time.perf_counter() - t0, 3),
        }
    ref = out["pipelines"]["pyriemann_ref"]["auc"]
    for r in out["pipelines"].values():
        r["auc_minus_ref"] = r["auc"] - ref
    return out


def main() -> int:
    from threadpoolctl import threadpool_limits

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="three small shapes")
    parser.add_argument("--seed", type=int, default=22, help="seed of the first shape")
    parser.add_argument("--out", type=Path, default=RESULTS, help="JSON file to write")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    logging.getLogger("eeg").setLevel(logging.ERROR)
    shapes = QUICK if args.quick else SHAPES
    rows = []
    header = f"{'ch':>3} {'Hz':>5} {'n':>5} {'err':>4} | " + " | ".join(
        f"{name[:22]:>22}" for name in pipelines()
    )
    logger.info("AUC (mean of 5 folds) and time to fit + decode the 5 folds\n%s", header)
    with threadpool_limits(limits=1, user_api="blas"):
        for k, (ch, hz, n) in enumerate(shapes):
            r = run_shape(ch, hz, n, args.seed + k)
            rows.append(r)
            cells = " | ".join(
                f"{p['auc']:.3f} {p['auc_minus_ref']:+.3f} {p['time_s']:6.1f}s"
                for p in r["pipelines"].values()
            )
            logger.info("%3d %5d %5d %4d | %s", ch, hz, r["n_epochs"], r["n_errors"], cells)
    summary = {}
    for name in pipelines():
        aucs = np.array([r["pipelines"][name]["auc"] for r in rows])
        deltas = np.array([r["pipelines"][name]["auc_minus_ref"] for r in rows])
        summary[name] = {
            "mean_auc": float(aucs.mean()),
            "mean_auc_minus_ref": float(deltas.mean()),
            "worst_auc_minus_ref": float(deltas.min()),
            "within_0.02_of_ref_on_mean": bool(deltas.mean() >= -0.02),
            "total_time_s": round(sum(r["pipelines"][name]["time_s"] for r in rows), 2),
        }
    for name, s in summary.items():
        logger.info(
            "%-14s mean AUC %.3f (%+.3f vs pyriemann_ref, worst %+.3f), %.1f s in all",
            name, s["mean_auc"], s["mean_auc_minus_ref"], s["worst_auc_minus_ref"],
            s["total_time_s"],
        )  # fmt: skip
    import mne
    import pyriemann
    import sklearn

    result = {
        "benchmark": "decoder_own_data",
        "what": "ErrP Lab's decoder (paper, lr) beside pyRiemann XdawnCovariances(4, lwf) + "
        "TangentSpace(riemann) + LogisticRegression on simulated recordings with "
        "'error'/'correct' annotations; band 1-10 Hz, window 0-0.8 s, baseline -0.2-0 s; "
        "the same 5 stratified folds for every pipeline; one BLAS thread",
        "simulated": True,
        "caveat": "simulated recordings, not real public EEG: issue 22's 'within 0.02 AUC of "
        "pyRiemann on real public EEG' is not measured here",
        "command": "nice -n 10 .venv/bin/python benchmarks/bench_decoder_own_data.py"
        + (" --quick" if args.quick else ""),
        "seed": args.seed,
        "shapes": rows,
        "summary": summary,
        "machine": {
            "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(),
            "mne": mne.__version__,
            "pyriemann": pyriemann.__version__,
            "scikit-learn": sklearn.__version__,
        },
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    logger.info("wrote %s", args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
