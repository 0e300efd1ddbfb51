"""Diagnostics of the learned auxiliary reward on the maze (a script, not a test).

``.venv/bin/python scripts/diagnose_shaping.py [--observer oracle|flip0.8|S02] [--k 20] [--seed 0]``

For one seed and observer it labels the K MCTS trajectories, fits Algorithm 2 (robust and
no-baseline) and the simple baseline, and compares the auxiliary reward of every free cell
and action with the oracle (is the action on a shortest path?):

- label accuracy of the observer on the trajectories (TPR on errors, TNR on correct pairs);
- mean r_aux of correct / wrong actions, and the AUC of r_aux as a score of correctness,
  over all (cell, action) pairs and over the pairs seen on the trajectories only;
- the share of cells where the argmax of r_aux is a correct action;
- the policy that is optimal for ``r_e + b r_aux`` (value iteration on the known maze with
  the agent's gamma, for a few constant b): does it reach the target from the start, and in
  how many steps?

It prints a table; nothing here is used by the experiments.
"""

from __future__ import annotations

import argparse
import logging

import numpy as np

from rl.feedback import make_feedback
from rl.labels import labelled_trajectories  # noqa: E402
from rl.methods import seed_streams
from rl.settings import FeedbackSettings, Settings
from rl.shaping import (
    SimpleModel,
    fit_robust,
    random_transitions,
)


def _auc(score: np.ndarray, positive: np.ndarray) -> float:
    pos, neg = score[positive], score[~positive]
    if len(pos) == 0 or len(neg) == 0:
        return float("nan")
    diff = pos[:, None] - neg[None, :]
    return float(((diff > 0).sum() + 0.5 * (diff == 0).sum()) / diff.size)


def maze_table(settings: Settings):
    """Every free cell's (state, action, next_state, terminated, correct) of the maze."""
    from rl.envs import make_symbolic_env

    env = make_symbolic_env(settings)
    u = env.unwrapped
    env.reset(seed=0)
    rows = []
    for r in range(u.n_rows):
        for c in range(u.n_cols):
            if u.layout[r][c] != "1" or (r, c) == u.target:
                continue
            for a in range(4):
                u.set_state((r, c))
                correct = u.classify(a) == "correct"
                _, _, term, _, _ = env.step(a)
                rows.append(((r, c), a, u.symbolic_state(), float(term), correct))
    env.close()
    s = np.asarray([x[0] for x in rows])
    a = np.asarray([x[1] for x in rows])
    ns = np.asarray([x[2] for x in rows])
    t = np.asarray([x[3] for x in rows], dtype=np.float32)
    ok = np.asarray([x[4] for x in rows])
    return s, a, ns, t, ok, u


def shaped_optimal(s, a, ns, t, r_aux, b, gamma, start, target, n_iter=2000):
    """Value iteration with reward 1{reach target} + b r_aux; greedy rollout from start."""
    cells = sorted({tuple(x) for x in s})
    index = {c: i for i, c in enumerate(cells)}
    n = len(cells)
    q = np.zeros((n, 4))
    rew = np.zeros((n, 4))
    nxt = np.zeros((n, 4), dtype=int)
    term = np.zeros((n, 4))
    for k in range(len(a)):
        i = index[tuple(s[k])]
        rew[i, a[k]] = float(t[k]) + b * r_aux[k]
        term[i, a[k]] = t[k]
        nxt[i, a[k]] = index.get(tuple(ns[k]), 0)
    for _ in range(n_iter):
        v = q.max(axis=1)
        q = rew + gamma * (1 - term) * v[nxt]
    cell, steps = index[tuple(start)], 0
    while steps < 200:
        act = int(q[cell].argmax())
        steps += 1
        if term[cell, act]:
            return steps, q
        cell = nxt[cell, act]
    return None, q


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--observer", default="S02", help="oracle | flip<p> | S01..S05")
    parser.add_argument("--k", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--alpha", type=float, default=None)
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)

    if args.observer == "oracle":
        fb = FeedbackSettings(kind="flip_oracle", accuracy=1.0)
    elif args.observer.startswith("flip"):
        fb = FeedbackSettings(kind="flip_oracle", accuracy=float(args.observer[4:]))
    else:
        fb = FeedbackSettings(kind="simulated_subject", subject=args.observer)
    settings = Settings(method="robust", n_trajectories=args.k, feedback=fb, seeds=(args.seed,))
    if args.alpha is not None:
        settings = settings.replace(shaping=settings.shaping.__class__(alpha=args.alpha))
    streams = seed_streams(args.seed)
    feedback = make_feedback(fb, np.random.default_rng(streams["feedback"]))
    data = labelled_trajectories(settings, args.seed, feedback, streams["labels"])
    saps, labels = data.flat()
    truth = np.asarray([int(x.is_error) for x in saps])
    print(f"observer {fb.label}: {data.n_saps} labelled pairs, {len(data.trajectories)} traj")
    print(
        f"  label accuracy {np.mean(truth == labels):.3f}; errors among pairs "
        f"{truth.mean():.3f}; TPR(err) {np.mean(labels[truth == 1] == 1):.3f} "
        f"TNR(correct) {np.mean(labels[truth == 0] == 0):.3f}"
    )
    s, a, ns, t, ok, u = maze_table(settings)
    seen = {(x.state, x.action) for x in saps}
    seen_mask = np.asarray([(tuple(s[i]), int(a[i])) in seen for i in range(len(a))])
    print(f"  (cell, action) pairs: {len(a)}, seen on the trajectories: {seen_mask.sum()}")
    from rl.envs import state_nvec

    nvec = state_nvec(settings)
    model_seed = int(streams["reward_model"].generate_state(1)[0])
    d_r = random_transitions(
        settings,
        settings.shaping.n_random_transitions,
        np.random.default_rng(streams["random_transitions"]),
    )
    models = {}
    bump = np.all(s == ns, axis=1)
    for name, base in (("robust", True), ("no_baseline", False)):
        m = fit_robust(data, d_r, nvec, 4, settings.shaping, settings.bdqn.gamma, model_seed, base)
        models[name] = m.aux_reward
        q_b = m.q_b(s).numpy()
        v_b = q_b.max(axis=1)
        r = m.aux_reward(s, a, ns, t)
        print(f"  {name} fit: {m.info}")
        # Is V_B shaped like a value (higher near the target)? r_a's potential is -V_B.
        dist = np.asarray([u.distances[tuple(x)] for x in s], dtype=float)
        corr = np.corrcoef(v_b, -dist)[0, 1]
        near_zero = np.mean(np.abs(r[~t.astype(bool)]) < 0.05)
        print(
            f"    corr(V_B, -distance to target) {corr:.2f}; |r_aux| < 0.05 on "
            f"{100 * near_zero:.0f} % of non-terminal pairs; terminal r_aux "
            f"{r[t.astype(bool)].mean():.2f}; mean |r_aux| {np.abs(r).mean():.3f}"
        )
        print(
            f"    V_B = max_a Q_B: start {m.q_b(np.asarray([u.start])).numpy().max():.2f}, "
            f"mean {v_b.mean():.2f}, min {v_b.min():.2f}, max {v_b.max():.2f}; "
            f"r_aux of wall bumps mean {r[bump].mean():.3f} (wrong moves off walls "
            f"{r[~bump & ~ok].mean():.3f}, correct {r[ok].mean():.3f})"
        )
    simple = SimpleModel(nvec, 4, settings.shaping, model_seed).fit(
        data, np.random.default_rng(streams["simple"])
    )
    models["simple"] = simple.aux_reward
    header = (
        f"{'model':12s} {'mean ok':>8s} {'mean err':>8s} {'AUC all':>8s} {'AUC seen':>8s} "
        f"{'argmax ok':>9s} {'r>0 share':>9s} | steps to target under r_e + b r_aux, b="
    )
    bs = (0.0, 0.1, 0.3, 1.0, 3.0)
    print(header + " ".join(f"{b:g}" for b in bs))
    for name, fn in models.items():
        r = fn(s, a, ns, t)
        cells = sorted({tuple(x) for x in s})
        best_ok = []
        for c in cells:
            rows = np.flatnonzero((s[:, 0] == c[0]) & (s[:, 1] == c[1]))
            if ok[rows].any():
                best_ok.append(ok[rows[np.argmax(r[rows])]])
        steps = []
        for b in bs:
            n, _ = shaped_optimal(s, a, ns, t, r, b, settings.bdqn.gamma, u.start, u.target)
            steps.append("-" if n is None else str(n))
        print(
            f"{name:12s} {r[ok].mean():8.3f} {r[~ok].mean():8.3f} {_auc(r, ok):8.3f} "
            f"{_auc(r[seen_mask], ok[seen_mask]):8.3f} {np.mean(best_ok):9.3f} "
            f"{np.mean(r > 0):9.3f} | " + " ".join(steps)
        )


if __name__ == "__main__":
    main()
