"""Diagnostic (a script, not a test): is the constant part of Algorithm 2's baseline what
slows robust shaping down?

``.venv/bin/python scripts/diagnose_offset.py [S02|oracle] [--seeds 0,1,2]``

Trains robust_20 (the reproduction's settings, cap 300, labels cached in
``/tmp/labels-cache``) with t shifted by ``-c``, ``c`` = the mean of V_B = max_a Q_B over
D_R's states. A constant shift of t is a constant potential: it changes no policy's
discounted shaped return (every policy's changes by -c), so any difference in the complete
episode is learning dynamics (Wiewiora 2003: potential shaping = initialising Q with the
potential -beta V_B). Nothing here is used by the experiments.
"""

from __future__ import annotations

import argparse
import time

import torch

import rl.experiment as ex  # noqa: E402
import rl.methods as methods  # noqa: E402
import rl.shaping as sh
from rl.labels import shared_labels  # noqa: E402
from rl.settings import FeedbackSettings, Settings


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("observer", nargs="?", default="S02", help="S01..S05 or oracle (p=1)")
    parser.add_argument("--seeds", default="0,1,2")
    args = parser.parse_args()
    seeds = tuple(int(x) for x in args.seeds.split(","))
    if args.observer == "oracle":
        fb = FeedbackSettings(kind="flip_oracle", accuracy=1.0)
    else:
        fb = FeedbackSettings(kind="simulated_subject", subject=args.observer)
    fit = sh.fit_robust

    def shifted(data, d_r, *a, **k):
        model = fit(data, d_r, *a, **k)
        if model.t is not None:
            c = float(model.q_b(d_r[0]).max(dim=1).values.mean())
            with torch.no_grad():
                model.t.net.layers[-1].bias -= c
            model.info["t_shift"] = -c
        return model

    settings = Settings(
        method="robust",
        n_trajectories=20,
        feedback=fb,
        max_episodes=300,
        seeds=seeds,
    )
    methods.fit_robust = shifted  # make_shaper looks fit_robust up in rl.methods
    started = time.perf_counter()
    with shared_labels("/tmp/labels-cache"):
        runs = ex.train_runs([(settings, s) for s in seeds])
    print(
        f"{fb.label} robust_20 with t - mean V_B: complete episodes "
        f"{[r.complete_episode for r in runs]} (None = not by 300), shifts "
        f"{[round(r.info.get('t_shift', 0.0), 2) for r in runs]}, mean r_aux per step "
        f"{[round(r.info['aux_reward_mean'], 3) for r in runs]}, "
        f"{time.perf_counter() - started:.0f} s"
    )


if __name__ == "__main__":
    main()
