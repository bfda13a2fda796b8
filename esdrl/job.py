"""What a run sets in its own process before its study imports torch or numba, so that a job is self-contained
wherever a launcher starts it (another process, another host): thread counts from the config, never the host's
core count, numba's compiled-kernel cache in a per-user folder rather than beside the installed package, and the
optional modules that are not installed marked so (nothing happens at ``import esdrl``)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from esdrl.optional_modules import mark_missing


def user_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/esdrl`` (default ``~/.cache/esdrl``): written by this user only, shared by their jobs."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "esdrl"


def prepare_process(threads: int) -> None:
    """Torch intra-op and numba threads from ``threads`` (the root config key); numba's cache per user unless
    ``NUMBA_CACHE_DIR`` is set. numba reads its environment once, at import: a process that has imported it
    already (the basic launcher runs every job in one process) gets ``numba.set_num_threads`` instead."""
    threads = int(threads)
    if threads < 1:
        raise ValueError(f"threads={threads!r} is invalid; allowed: an integer ≥ 1")
    os.environ.setdefault("NUMBA_CACHE_DIR", str(user_cache_dir() / "numba"))
    if "numba" in sys.modules:
        import numba

        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    else:
        os.environ["NUMBA_NUM_THREADS"] = str(threads)
    import torch

    torch.set_num_threads(threads)
    mark_missing()  # tensordict's per-call lookups of optional modules stop here (esdrl.optional_modules)
