"""Many experiments at once: runs batched per process, processes in parallel.

:func:`run_sweep` takes a list of :class:`~rl.settings.Settings`, splits each into its runs
(one per seed), groups the runs that can share a batched computation (same
``batch_key``: same game, observation and agent settings; methods and observers may
differ), and deals each group round-robin to ``workers`` processes. Each process trains its
share in one batched call (:func:`rl.experiment.train_runs`, torch with one thread), so the
per-step overhead of tiny networks is paid once per process rather than once per run. The same
plan gives the same numbers; a run's numbers can change with the batch it is trained in
(float32 batched kernels at other shapes: measured on the authors' protocol with 24 members),
so a reproduction compares runs of the same plan, not one run of two plans.

Progress: every process reports episode units (see :func:`rl.experiment.train_runs`) to the
parent, which shows a tqdm bar with an ETA, or calls ``progress`` for a custom display
(a Celery task's progress record, for example).
"""

from __future__ import annotations

import contextlib
import json
import logging
import multiprocessing as mp
import os
import queue
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from rl.settings import Settings

logger = logging.getLogger(__name__)

MAX_MEMBERS = 96
"""Most runs one process trains in one batched computation (memory: ~10 MB per run)."""


@contextlib.contextmanager
def progress_from_workers(advance: Callable[[int], None]) -> Iterator[Any]:
    """A queue that worker processes put progress units on (``queue.put(n)``); a thread of
    this process passes each to ``advance`` as it arrives, until the block ends and the
    queue is empty."""
    manager = mp.get_context("spawn").Manager()
    progress_queue = manager.Queue()
    stop = threading.Event()

    def pump() -> None:
        while not stop.is_set() or not progress_queue.empty():
            try:
                advance(progress_queue.get(timeout=0.2))
            except queue.Empty:
                continue

    thread = threading.Thread(target=pump, daemon=True)
    thread.start()
    try:
        yield progress_queue
    finally:
        stop.set()
        thread.join()
        manager.shutdown()


def default_workers() -> int:
    """Processes to use: the CPUs this process may run on."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # pragma: no cover - not Linux
        return max(os.cpu_count() or 1, 1)


def _worker(
    specs: list[tuple[dict[str, Any], int]], progress_queue: Any | None
) -> list[dict[str, Any]]:
    import torch

    from rl.experiment import train_runs

    torch.set_num_threads(1)
    logging.getLogger("rl").setLevel(logging.WARNING)
    runs = [(Settings.from_dict(s), seed) for s, seed in specs]

    def report(units: int) -> None:
        if progress_queue is not None:
            progress_queue.put(units)

    results = train_runs(runs, report)
    return [r.to_dict() for r in results]


def plan_chunks(
    settings_list: Sequence[Settings],
    workers: int,
    max_members: int = MAX_MEMBERS,
    *,
    share_labels: bool = False,
) -> list[list[tuple[int, int]]]:
    """Chunks of ``(settings index, seed)``: one batched computation each.

    Runs are grouped by ``batch_key`` (runs that can share a batched computation).

    - Without ``share_labels``, each group is dealt round-robin (longest expected first:
      no-feedback runs before feedback ones) into at least ``workers`` chunks, so every
      process gets a similar mix, and into chunks of at most ``max_members`` runs.
    - With ``share_labels``, the runs of the trajectory methods that label the same MCTS
      trajectories (one observer and seed: robust_10, robust_20, simple, no-baseline, ...)
      stay in one chunk, so a process (or a platform job's part) that shares no folder with
      the others labels them once. Label groups are dealt greedily, largest first, into the
      chunk with the fewest runs; at most ``workers`` chunks per batch group, more only
      where ``max_members`` needs them, never more than there are label groups.
    """
    from rl.settings import TRAJECTORY_METHODS

    if share_labels:
        by_batch: dict[str, dict[tuple, list[tuple[int, int]]]] = {}
        for index, s in enumerate(settings_list):
            for seed in s.seeds:
                if s.method in TRAJECTORY_METHODS:
                    key = ("labels", json.dumps(s.feedback.to_dict(), sort_keys=True), seed)
                else:
                    key = ("own", index, seed)
                by_batch.setdefault(s.batch_key(), {}).setdefault(key, []).append((index, seed))
        chunks: list[list[tuple[int, int]]] = []
        for by_labels in by_batch.values():
            total = sum(len(runs) for runs in by_labels.values())
            n = min(max(workers, -(-total // max_members)), len(by_labels))
            bins: list[list[tuple[int, int]]] = [[] for _ in range(n)]
            for _key, runs in sorted(by_labels.items(), key=lambda kv: (-len(kv[1]), str(kv[0]))):
                min(bins, key=len).extend(runs)
            chunks.extend(sorted(b) for b in bins if b)
        return chunks

    groups: dict[str, list[tuple[int, int]]] = {}
    for i, s in enumerate(settings_list):
        for seed in s.seeds:
            groups.setdefault(s.batch_key(), []).append((i, seed))
    chunks = []
    for runs in groups.values():
        runs.sort(key=lambda r: (settings_list[r[0]].method != "no_feedback", r[0], r[1]))
        n_chunks = max(workers, -(-len(runs) // max_members))
        n_chunks = min(n_chunks, len(runs))
        part: list[list[tuple[int, int]]] = [[] for _ in range(n_chunks)]
        for j, run in enumerate(runs):
            part[j % n_chunks].append(run)
        chunks.extend(part)
    return chunks


def run_sweep(
    settings_list: Sequence[Settings],
    workers: int | None = None,
    *,
    show_progress: bool = True,
    progress: Callable[[int, int], None] | None = None,
    description: str = "rl runs",
    max_members: int = MAX_MEMBERS,
) -> list:
    """Train every experiment of ``settings_list``; returns their :class:`~rl.experiment.Result`
    in order.

    Parameters
    ----------
    settings_list : sequence of Settings
    workers : int or None
        Processes (default: every CPU available). 1 trains in this process.
    show_progress : bool
        A tqdm bar (episode units, with an ETA) on stderr.
    progress : callable, optional
        ``progress(done, total)`` in episode units, called from a helper thread.
    description : str
        Label of the bar.
    max_members : int
        Most runs per batched computation (:data:`MAX_MEMBERS`); a long sweep on few
        processes may raise it so that every process gets one chunk and none waits alone.
    """
    from rl.experiment import train_runs
    from rl.result import Result, RunResult

    settings_list = list(settings_list)
    workers = workers or default_workers()
    chunks = plan_chunks(settings_list, workers, max_members)
    total = sum(s.max_episodes * len(s.seeds) for s in settings_list)
    bar = None
    if show_progress:
        from tqdm import tqdm

        bar = tqdm(total=total, desc=description, unit="ep", smoothing=0.05, dynamic_ncols=True)
    done = 0
    lock = threading.Lock()

    def advance(units: int) -> None:
        nonlocal done
        with lock:
            done += units
            if bar is not None:
                bar.update(units)
            if progress is not None:
                progress(done, total)

    started = time.perf_counter()
    outputs: dict[tuple[int, int], RunResult] = {}
    if workers == 1 or len(chunks) == 1:
        for chunk in chunks:
            specs = [(settings_list[i], seed) for i, seed in chunk]
            for (i, seed), result in zip(chunk, train_runs(specs, advance), strict=True):
                outputs[(i, seed)] = result
    else:
        with (
            progress_from_workers(advance) as progress_queue,
            ProcessPoolExecutor(
                max_workers=min(workers, len(chunks)), mp_context=mp.get_context("spawn")
            ) as pool,
        ):
            futures = []
            for chunk in chunks:
                specs = [(settings_list[i].to_dict(), seed) for i, seed in chunk]
                futures.append((chunk, pool.submit(_worker, specs, progress_queue)))
            for chunk, future in futures:
                for (i, seed), data in zip(chunk, future.result(), strict=True):
                    outputs[(i, seed)] = RunResult.from_dict(data)
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - started
    results = Result.gather(settings_list, ((i, run) for (i, _), run in outputs.items()))
    logger.info("sweep of %d experiments (%d runs) in %.1f s", len(results), len(outputs), wall)
    return results
