"""Calibration of the simulated observers' signal-to-noise against the paper's 10-fold AUCs.

The only calibrated quantity of the simulated observer is its signal-to-noise: one SNR
*level* per game, the factor on the nominal ErrP amplitude
(:attr:`eeg.simulate_params.Population.errp_uv`). A subject's SNR gain in a game is that
level times the subject's own ``snr_factor``, drawn a priori (lognormal, SD
:attr:`~eeg.simulate_params.Population.snr_factor_sd`). Everything else -- the spread of
AUCs over subjects, zero-shot transfer, the subjectivity statistics, RL gains -- comes out
of the model untuned, and the 12-subject cohort is not used here at all.

Procedure (``python -m eeg.calibration`` writes ``eeg/data/calibration.json``):

1. Target: the paper's 10-fold within-game AUC averaged over its 5 subjects (Maze 0.89,
   Catch 0.83, Wobble 0.77).
2. Measurement at a level ``L``: for each subject of the default 5-subject cohort
   (:func:`eeg.simulate.cohort`), gain ``L * snr_factor``; simulate ``n_sessions``
   observation sessions of ``n_actions`` actions (the paper's protocol: p_err 0.2, one
   action every 1.5 s, Cyton+Daisy montage) with seeds fixed by (subject seed, game,
   session), cut epochs with the default preprocessing, take the 10-fold CV AUC of the
   default :class:`eeg.decoding.ErrPDecoder`; average over sessions and subjects.
3. Search: measure at ``start_grid``; fit ``logit(AUC) = a + b log L`` by least squares on
   the three points nearest the target; measure at the solution; repeat ``refine_steps``
   times; the final level is where the last fit meets the target.

The file stores the levels, every measurement, the settings, the decoder and preprocessing
settings and :func:`eeg.simulate_params.model_digest` (runtime warns when the model
constants no longer match).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from eeg.published import PAPER_CV_AUC
from games.sap import PAPER_GAME_ORDER

__all__ = ["PAPER_CV_AUC", "CalibrationSettings", "calibrate_game", "main", "measure_level"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class CalibrationSettings:
    """Settings of the calibration procedure (stored with its results)."""

    n_actions: int = 500
    """Actions per simulated session (the protocol's under-15-minute session)."""
    n_sessions: int = 1
    """Sessions per subject per measurement."""
    n_splits: int = 10
    montage: str = "cyton_daisy"
    start_grid: tuple[float, ...] = (1.5, 2.5, 4.0)
    refine_steps: int = 2
    min_level: float = 0.3
    max_level: float = 8.0
    games: tuple[str, ...] = PAPER_GAME_ORDER


def measure_level(subjects: list, game: str, level: float, settings: CalibrationSettings) -> dict:
    """Step 2: mean 10-fold AUC of the cohort in ``game`` at SNR ``level``."""
    from eeg.evaluation import cross_validate
    from eeg.preprocessing import epochs_from_raw
    from eeg.simulate import simulate_session

    gi = settings.games.index(game)
    per_subject = {}
    for subject in subjects:
        s = subject.with_snr_gain({game: level * subject.params.snr_factor})
        aucs = []
        for k in range(settings.n_sessions):
            seed = int(
                np.random.SeedSequence([subject.params.seed, gi, k, 7301]).generate_state(1)[0]
            )
            raw = simulate_session(s, game, settings.n_actions, montage=settings.montage, seed=seed)
            ep = epochs_from_raw(raw)
            aucs.append(cross_validate(ep.X, ep.y, n_splits=settings.n_splits, seed=k)["auc"])
        per_subject[subject.subject_id] = float(np.mean(aucs))
    vals = list(per_subject.values())
    return {
        "level": float(level),
        "auc": float(np.mean(vals)),
        "auc_std": float(np.std(vals, ddof=1)) if len(vals) > 1 else 0.0,
        "per_subject": per_subject,
    }


def _logit(p: float) -> float:
    p = min(max(p, 1e-3), 1 - 1e-3)
    return math.log(p / (1 - p))


def _solve(points: list[dict], target: float, settings: CalibrationSettings) -> float:
    near = sorted(points, key=lambda p: abs(_logit(p["auc"]) - _logit(target)))[:3]
    x = np.log([p["level"] for p in near])
    a = np.array([_logit(p["auc"]) for p in near])
    slope, intercept = np.polyfit(x, a, 1)
    if slope <= 1e-6:
        return settings.max_level
    level = math.exp((_logit(target) - intercept) / slope)
    return float(np.clip(level, settings.min_level, settings.max_level))


def calibrate_game(subjects: list, game: str, settings: CalibrationSettings) -> dict:
    """Steps 1-3 for one game; returns the level and all measurements."""
    target = PAPER_CV_AUC[game][0]
    points = [measure_level(subjects, game, lv, settings) for lv in settings.start_grid]
    for _ in range(settings.refine_steps):
        level = _solve(points, target, settings)
        if any(abs(math.log(level / p["level"])) < 0.02 for p in points):
            break
        points.append(measure_level(subjects, game, level, settings))
        logger.info("%s: level %.3f -> AUC %.3f", game, level, points[-1]["auc"])
    level = _solve(points, target, settings)
    return {
        "level": level,
        "target_auc": target,
        "measurements": sorted(points, key=lambda p: p["level"]),
        "capped": bool(level in (settings.min_level, settings.max_level)),
    }


def main(argv: list[str] | None = None) -> int:
    """``python -m eeg.calibration [--out PATH] [--games maze,catch,wobble]``."""
    from eeg import simulate
    from eeg.decoding import DecoderSettings
    from eeg.preprocessing import PreprocessingSettings
    from eeg.simulate_params import MODEL_VERSION, model_digest

    ap = argparse.ArgumentParser(description="Calibrate the simulated observers' SNR levels.")
    ap.add_argument("--out", type=Path, default=simulate.CALIBRATION_FILE)
    ap.add_argument("--games", default=",".join(CalibrationSettings.games))
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    settings = CalibrationSettings(games=tuple(args.games.split(",")))
    subjects = simulate.cohort()
    t0 = time.perf_counter()
    results = {}
    for game in settings.games:
        results[game] = calibrate_game(subjects, game, settings)
        logger.info(
            "%s: level %.3f (%.0f s so far)", game, results[game]["level"], time.perf_counter() - t0
        )
    out = {
        "format": "errp-calibration/v1",
        "model_version": MODEL_VERSION,
        "model_digest": model_digest(),
        "snr_level": {g: r["level"] for g, r in results.items()},
        "procedure": {
            "description": __doc__,
            "settings": asdict(settings),
            "paper_cv_auc": PAPER_CV_AUC,
            "decoder": DecoderSettings().to_dict(),
            "preprocessing": PreprocessingSettings().to_dict(),
            "cohort": {
                "seed": simulate.COHORT5_SEED,
                "subjects": {
                    s.subject_id: {
                        "seed": s.params.seed,
                        "digest": s.params.digest(),
                        "snr_factor": s.params.snr_factor,
                    }
                    for s in subjects
                },
            },  # fmt: skip
            "runtime_s": time.perf_counter() - t0,
        },
        "results": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1), encoding="utf-8")
    logger.info("wrote %s", args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
