"""Speed of the authors' protocol (rl.authors_bdqn): their 30-epoch fit after every episode.

    .venv/bin/python benchmarks/bench_authors_rl.py            # ~3 minutes
    .venv/bin/python benchmarks/bench_authors_rl.py --quick    # ~1 minute

What it measures, each beside a reference measured in the same run:

- one minibatch step of the fit (forward, backward, Adam) for R = 1 and R = 20 members, in
  us per member-step; the reference is a plain autograd step of the same network
  (``nn.Sequential`` Dense(64)-PReLU-Dense(64)-PReLU-Dense(8)-PReLU-Linear(4), torch.optim.Adam)
  on one member, the naive port;
- whole runs: run-episodes per second of ``train_runs`` for 1 and for 10 no-feedback runs of
  N episodes (early episodes, the replay still filling, are cheaper than later ones).

Prints a table and writes ``benchmarks/results/authors_rl.json``; one torch thread.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

import numpy as np  # noqa: E402
import torch  # noqa: E402

from rl.authors_bdqn import PReLUNetwork  # noqa: E402
from rl.experiment import train_runs  # noqa: E402
from rl.settings import AuthorsAgentSettings, Settings  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "authors_rl.json"
N_FREE = 35


def reference_step_us(n: int) -> float:
    """The naive port: autograd + torch.optim.Adam on the 64-input canvas, one member."""
    gen = torch.Generator().manual_seed(0)
    net = torch.nn.Sequential(
        torch.nn.Linear(64, 64),
        torch.nn.PReLU(64, init=0.0),
        torch.nn.Linear(64, 64),
        torch.nn.PReLU(64, init=0.0),
        torch.nn.Linear(64, 8),
        torch.nn.PReLU(8, init=0.0),
        torch.nn.Linear(8, 4, bias=False),
    )
    net[-1].weight.requires_grad_(False)
    opt = torch.optim.Adam([p for p in net.parameters() if p.requires_grad], lr=1e-3, eps=1e-7)
    x = torch.rand(32, 64, generator=gen)
    y = torch.rand(32, 4, generator=gen)

    def step() -> None:
        loss = torch.nn.functional.mse_loss(net(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()

    for _ in range(50):
        step()
    started = time.perf_counter()
    for _ in range(n):
        step()
    return (time.perf_counter() - started) / n * 1e6


def batched_step_us(members: int, n: int) -> float:
    """``PReLUNetwork.fit_step`` per member-step, ``members`` members batched."""
    rngs = [np.random.default_rng(i) for i in range(members)]
    net = PReLUNetwork(64, N_FREE, 4, AuthorsAgentSettings(), rngs)
    cells = np.random.default_rng(0).integers(N_FREE, size=(members, 32))
    y = np.random.default_rng(1).standard_normal((members, 32, 4)).astype(np.float32)
    weight = np.full((members, 32), 1 / 128)
    active = np.ones(members, bool)
    for _ in range(50):
        net.fit_step(cells, y, weight, active)
    started = time.perf_counter()
    for _ in range(n):
        net.fit_step(cells, y, weight, active)
    return (time.perf_counter() - started) / n / members * 1e6


def runs_per_second(n_runs: int, episodes: int) -> dict:
    settings = Settings(protocol="authors", max_episodes=episodes, seeds=(0,))
    started = time.perf_counter()
    results = train_runs([(settings, seed) for seed in range(n_runs)])
    wall = time.perf_counter() - started
    n_episodes = sum(r.n_episodes for r in results)
    return {
        "runs": n_runs,
        "episodes_each": episodes,
        "wall_s": wall,
        "run_episodes_per_s": n_episodes / wall,
        "env_steps": sum(r.env_steps for r in results),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps and episodes")
    args = parser.parse_args()
    torch.set_num_threads(1)
    steps = 200 if args.quick else 1000
    episodes = 8 if args.quick else 20
    reference = reference_step_us(steps)
    one = batched_step_us(1, steps)
    twenty = batched_step_us(20, steps // 4)
    whole_1 = runs_per_second(1, episodes)
    whole_10 = runs_per_second(10, episodes)
    out = {
        "machine": platform.machine(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "reference_autograd_step_us": reference,
        "fit_step_us_per_member": {"R=1": one, "R=20": twenty},
        "speed_up_vs_reference": {"R=1": reference / one, "R=20": reference / twenty},
        "whole_runs": {"1 run": whole_1, "10 runs": whole_10},
        "fit_steps_per_episode": 30 * 32,
    }
    print(f"reference (autograd + Adam, 1 member): {reference:8.1f} us/step")
    print(f"fit_step, R = 1                      : {one:8.1f} us/member-step")
    print(f"fit_step, R = 20                     : {twenty:8.1f} us/member-step")
    for name, w in out["whole_runs"].items():
        print(
            f"{name:>7}: {w['run_episodes_per_s']:.2f} run-episodes/s "
            f"({w['episodes_each']} episodes each, {w['wall_s']:.1f} s)"
        )
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2))
    print(f"wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
