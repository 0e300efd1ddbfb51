"""Benchmark: env steps per second of the three games beside Gymnasium's FrozenLake-v1, and
MCTS trajectories per second on the Maze.

Every env is made with ``gym.make`` (so each carries the same default wrappers: the passive
env checker, order enforcing and, where registered, a TimeLimit), driven by the same seeded
random actions, and reset whenever an episode ends. Repeats are interleaved across envs so
that a slow moment of a shared machine hits every env alike. The goal is a ratio
game / FrozenLake of at least 1 for every game.

Usage::

    python benchmarks/bench_games.py            # full run, writes benchmarks/results/games.json
    python benchmarks/bench_games.py --quick    # a short run for a smoke test
"""

from __future__ import annotations

import argparse
import datetime
import json
import logging
import os
import platform
import statistics
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

REPO = Path(__file__).resolve().parents[1]

import games  # noqa: E402  (registers the errp/* ids)
from games.mcts import MCTSSettings, generate_trajectories  # noqa: E402

logger = logging.getLogger("bench_games")

BASELINE_ID = "FrozenLake-v1"
GAME_IDS = dict(games.ENV_IDS)
DEFAULT_OUTPUT = REPO / "benchmarks" / "results" / "games.json"


def steps_per_second(env_id: str, n_steps: int, seed: int) -> float:
    """Time ``n_steps`` random steps of ``gym.make(env_id)``, resetting when an episode ends.

    Parameters
    ----------
    env_id : str
    n_steps : int
    seed : int
        Seeds the env's first reset and the action sequence (drawn before timing starts).

    Returns
    -------
    rate : float
        Steps per second, resets included in the time.
    """
    env = gym.make(env_id)
    actions = np.random.default_rng(seed).integers(0, env.action_space.n, size=n_steps).tolist()
    env.reset(seed=seed)
    step, reset = env.step, env.reset
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = step(action)
        if terminated or truncated:
            reset()
    elapsed = time.perf_counter() - start
    env.close()
    return n_steps / elapsed


def bench_steps(n_steps: int, repeats: int, seed: int) -> dict[str, dict]:
    """Steps/s of FrozenLake and every game, ``repeats`` interleaved rounds."""
    ids = {"frozenlake": BASELINE_ID, **GAME_IDS}
    rates: dict[str, list[float]] = {name: [] for name in ids}
    for repeat in range(repeats):
        for name, env_id in ids.items():
            rate = steps_per_second(env_id, n_steps, seed + repeat)
            rates[name].append(rate)
            logger.info("repeat %d %-10s %10.0f steps/s", repeat, name, rate)
    baseline = statistics.median(rates["frozenlake"])
    baseline_best = max(rates["frozenlake"])
    results = {}
    for name, env_id in ids.items():
        wrappers = str(gym.make(env_id))
        results[name] = {
            "env_id": env_id,
            "wrappers": wrappers,
            "steps_per_s_median": statistics.median(rates[name]),
            "steps_per_s_best": max(rates[name]),
            "steps_per_s_all": rates[name],
            "ratio_median_vs_frozenlake": statistics.median(rates[name]) / baseline,
            "ratio_best_vs_frozenlake": max(rates[name]) / baseline_best,
        }
    return results


def bench_mcts(ks: tuple[int, ...], seeds: tuple[int, ...]) -> dict[str, dict]:
    """Wall time of MCTS trajectory generation on the Maze for each K, over ``seeds``."""
    results = {}
    for k in ks:
        runs = []
        for seed in seeds:
            settings = MCTSSettings(game="maze", k=k, seed=seed)
            start = time.perf_counter()
            result = generate_trajectories(settings)
            elapsed = time.perf_counter() - start
            steps = sum(len(t) for t in result.trajectories)
            runs.append(
                {
                    "seed": seed,
                    "seconds": elapsed,
                    "attempted": result.n_attempted,
                    "won": result.n_won,
                    "returned_saps": steps,
                }
            )
            logger.info(
                "MCTS maze k=%d seed=%d: %.3f s, %d attempted", k, seed, elapsed, result.n_attempted
            )
        seconds = sum(run["seconds"] for run in runs)
        results[f"k{k}"] = {
            "k": k,
            "runs": runs,
            "attempted_trajectories_per_s": sum(run["attempted"] for run in runs) / seconds,
            "returned_trajectories_per_s": k * len(runs) / seconds,
            "median_seconds_per_run": statistics.median(run["seconds"] for run in runs),
        }
    return results


def _table(steps: dict[str, dict], mcts: dict[str, dict]) -> str:
    lines = [
        f"{'env':<12}{'steps/s median':>16}{'steps/s best':>14}{'ratio vs FrozenLake':>21}",
    ]
    for name, row in steps.items():
        lines.append(
            f"{name:<12}{row['steps_per_s_median']:>16,.0f}{row['steps_per_s_best']:>14,.0f}"
            f"{row['ratio_median_vs_frozenlake']:>21.2f}"
        )
    lines.append("")
    lines.append(f"{'MCTS maze':<12}{'attempted traj/s':>18}{'returned traj/s':>17}{'s/run':>8}")
    for row in mcts.values():
        lines.append(
            f"{'k=' + str(row['k']):<12}{row['attempted_trajectories_per_s']:>18,.1f}"
            f"{row['returned_trajectories_per_s']:>17,.1f}{row['median_seconds_per_run']:>8.2f}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the table, write the JSON."""
    parser = argparse.ArgumentParser(
        description="Measure env steps/s of Wobble, Catch and Maze beside Gymnasium's "
        "FrozenLake-v1 (all through gym.make, same seeded random actions, same run), and "
        "MCTS trajectories/s on the Maze for K=10 and K=20. Writes a JSON result file.",
    )
    parser.add_argument("--quick", action="store_true", help="short run (smoke test)")
    parser.add_argument("--steps", type=int, help="steps per env and repeat (default 200000)")
    parser.add_argument("--repeats", type=int, help="interleaved repeats (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    parser.add_argument(
        "--output", type=Path, default=DEFAULT_OUTPUT, help=f"JSON file (default {DEFAULT_OUTPUT})"
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log every measurement")
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
    )

    n_steps = args.steps or (20_000 if args.quick else 200_000)
    repeats = args.repeats or (3 if args.quick else 5)
    mcts_seeds = (args.seed,) if args.quick else tuple(args.seed + i for i in range(3))
    started = time.perf_counter()
    steps = bench_steps(n_steps, repeats, args.seed)
    mcts = bench_mcts((10, 20), mcts_seeds)
    result = {
        "benchmark": "games",
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "quick": args.quick,
        "settings": {
            "steps": n_steps,
            "repeats": repeats,
            "seed": args.seed,
            "mcts_seeds": list(mcts_seeds),
        },
        "machine": {
            "python": platform.python_version(),
            "gymnasium": gym.__version__,
            "numpy": np.__version__,
            "cpu_count": os.cpu_count(),
            "system": platform.platform(),
        },
        "env_steps": steps,
        "mcts_maze": mcts,
        "goal_met": all(
            row["ratio_median_vs_frozenlake"] >= 1.0
            for name, row in steps.items()
            if name != "frozenlake"
        ),
        "wall_seconds": time.perf_counter() - started,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")
    print(_table(steps, mcts))
    print(
        f"\ngoal (every game >= FrozenLake per step): {'met' if result['goal_met'] else 'NOT met'}"
    )
    print(f"written to {args.output}")
    logger.info("benchmark took %.1f s", result["wall_seconds"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
