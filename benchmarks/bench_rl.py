"""Speed of the RL package: BDQN training steps per second on the maze, batched and not, and
one maze run to completion on one core.

    .venv/bin/python benchmarks/bench_rl.py            # full (a few minutes)
    .venv/bin/python benchmarks/bench_rl.py --quick    # under a minute

Prints a table and writes ``benchmarks/results/rl.json``. Every measurement runs with one
torch thread. Throughput counts environment steps: with the default ``train_frequency`` of
4, one gradient step per member every 4 environment steps, a posterior update every 20.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

import torch  # noqa: E402

from rl.experiment import train, train_runs  # noqa: E402
from rl.settings import FeedbackSettings, Settings  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "rl.json"


def reference_step_us(n: int = 2000) -> dict:
    """The reference figure of this run: one forward + backward + SGD update of a plain
    ``nn.Sequential`` 20-64-64-4 MLP on a batch of 32 (autograd, one thread), in us. The
    issue measured ~600 us for such an Adam step on this machine when idle; numbers of the
    same run divided by this one compare across loads."""
    gen = torch.Generator().manual_seed(0)
    net = torch.nn.Sequential(
        torch.nn.Linear(20, 64),
        torch.nn.ReLU(),
        torch.nn.Linear(64, 64),
        torch.nn.ReLU(),
        torch.nn.Linear(64, 4),
    )
    x = torch.rand(32, 20, generator=gen)
    y = torch.rand(32, 4, generator=gen)

    def step() -> None:
        loss = torch.nn.functional.smooth_l1_loss(net(x), y)
        net.zero_grad()
        loss.backward()
        with torch.no_grad():
            for p in net.parameters():
                p.add_(p.grad, alpha=-1e-3)

    for _ in range(100):
        step()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n):
        step()
    return {
        "what": "forward+backward+SGD of a 20-64-64-4 MLP, batch 32, one thread",
        "wall_us": (time.perf_counter() - t0) / n * 1e6,
        "cpu_us": (time.process_time() - c0) / n * 1e6,
    }


def steps_per_second(n_members: int, episodes: int) -> dict:
    """Lockstep throughput: ``n_members`` maze runs (no feedback, stop_at_complete off),
    ``episodes`` episodes each (the early episodes of the maze last the full 200 steps)."""
    settings = Settings(max_episodes=episodes, stop_at_complete=False)
    specs = [(settings, seed) for seed in range(n_members)]
    t0 = time.perf_counter()
    runs = train_runs(specs)
    wall = time.perf_counter() - t0
    steps = sum(r.env_steps for r in runs)
    locksteps = max(r.env_steps for r in runs)
    return {
        "members": n_members,
        "env_steps": steps,
        "wall_s": wall,
        "env_steps_per_s_total": steps / wall,
        "env_steps_per_s_per_run": locksteps / wall,
        "gradient_steps_per_s_per_run": locksteps / settings.bdqn.train_frequency / wall,
    }


def run_to_completion(seed: int, max_episodes: int, method: str = "no_feedback") -> dict:
    settings = Settings(seeds=(seed,), max_episodes=max_episodes)
    if method == "full_access":
        settings = settings.replace(
            method="full_access", feedback=FeedbackSettings(kind="flip_oracle", accuracy=0.8)
        )
    t0, c0 = time.perf_counter(), time.process_time()
    result = train(settings)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    run = result.runs[0]
    return {
        "method": settings.label + ("" if method == "no_feedback" else " (flip oracle p=0.8)"),
        "seed": seed,
        "completed": run.completed,
        "complete_episode": run.complete_episode,
        "episodes": run.n_episodes,
        "env_steps": run.env_steps,
        "wall_s": wall,
        "cpu_s": cpu,
        "env_steps_per_s": run.env_steps / wall,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer episodes, no completion run")
    parser.add_argument("--out", default=str(RESULTS))
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    t0 = time.perf_counter()
    train(Settings(seeds=(0,), max_episodes=1))  # warm-up: imports, first kernels
    warm_up = time.perf_counter() - t0

    reference_before = reference_step_us()
    episodes = 3 if args.quick else 10
    rows = [steps_per_second(n, episodes) for n in (1, 10, 40)]
    completion = [run_to_completion(0, 500, "full_access")]
    if not args.quick:
        completion += [run_to_completion(seed, 500) for seed in range(4)]

    reference_after = reference_step_us()
    print(f"BDQN on the maze, one torch thread ({platform.processor() or platform.machine()})")
    print(
        f"reference (plain 64-64 MLP step, batch 32): {reference_before['wall_us']:.0f} us "
        f"before, {reference_after['wall_us']:.0f} us after (load indicator)"
    )
    print(
        f"{'runs batched':>12} {'env steps/s/run':>16} {'env steps/s total':>18} {'grad steps/s/run':>17}"
    )
    for r in rows:
        print(
            f"{r['members']:>12} {r['env_steps_per_s_per_run']:>16.0f} "
            f"{r['env_steps_per_s_total']:>18.0f} {r['gradient_steps_per_s_per_run']:>17.0f}"
        )
    base = rows[0]["env_steps_per_s_total"]
    for r in rows[1:]:
        print(
            f"batching {r['members']} runs: {r['env_steps_per_s_total'] / base:.1f}x the throughput of one"
        )
    for c in completion:
        state = (
            f"complete at episode {c['complete_episode']}" if c["completed"] else "not completed"
        )
        print(
            f"one maze run, {c['method']}, seed {c['seed']}, one core: {c['wall_s']:.1f} s "
            f"({c['cpu_s']:.1f} s CPU), "
            f"{c['env_steps']} env steps, {state}"
        )
    data = {
        "benchmark": "rl",
        "quick": args.quick,
        "torch": torch.__version__,
        "python": platform.python_version(),
        "warm_up_s": warm_up,
        "reference": {"before": reference_before, "after": reference_after},
        "throughput": rows,
        "batching_speedup": {str(r["members"]): r["env_steps_per_s_total"] / base for r in rows},
        "run_to_completion": completion,
        "note": "the machine is shared; numbers vary with its load",
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(data, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
