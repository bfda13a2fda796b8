"""Independent jobs side by side in forked worker processes (the FetchPush rollouts, the main job's studies).

Forked, not spawned: a worker inherits the imported modules, the configs and the actor instead of paying the
import again (seconds here), and nothing it needs has to be picklable except its arguments and its result.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Hashable
from concurrent.futures import ProcessPoolExecutor, as_completed

import torch


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity: ``taskset -c 0`` gives 1)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def worker_count(workers: int, jobs: int) -> int:
    """``workers`` processes (0: :func:`usable_cpus`), at most one per job."""
    return min(jobs, workers or usable_cpus())


def run_side_by_side(
    fn: Callable,
    jobs: dict[Hashable, tuple],
    count: int,
    threads: int | None = None,
    on_done: Callable[[Hashable], None] | None = None,
) -> dict:
    """``fn(*args)`` for every ``key: args`` of ``jobs`` in ``count`` forked processes (each with ``threads`` torch
    threads, default the parent's); the results in the order of ``jobs``. ``on_done(key)`` runs in this process as
    each job finishes. A job's exception is raised here."""
    threads = torch.get_num_threads() if threads is None else threads
    context = multiprocessing.get_context("fork")
    done = {}
    with ProcessPoolExecutor(count, mp_context=context, initializer=torch.set_num_threads, initargs=(threads,)) as pool:
        futures = {pool.submit(fn, *args): key for key, args in jobs.items()}
        for future in as_completed(futures):
            done[futures[future]] = future.result()
            if on_done is not None:
                on_done(futures[future])
    return {key: done[key] for key in jobs}
