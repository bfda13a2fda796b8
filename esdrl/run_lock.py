"""One run per run folder: a lock file taken before any work and released on exit.

Two runs writing one folder would interleave their logs and overwrite each other's checkpoints and metrics (a
``resume=true`` started while the first run still trains would resume from its in-flight checkpoint). The lock is
``<run dir>/.esdrl.lock``, created atomically (``O_CREAT | O_EXCL``) with the owner's PID and host; a lock whose
process is gone (killed, the machine restarted) is stale and taken over with a warning.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from esdrl.errors import UserError

log = logging.getLogger(__name__)

LOCK_NAME = ".esdrl.lock"


class RunFolderInUse(UserError):
    """Another live run holds the run folder."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def _owner(lock: Path) -> tuple[int | None, str]:
    try:
        pid, _, host = lock.read_text().strip().partition(" ")
        return int(pid), host
    except (OSError, ValueError):
        return None, ""


def _create(lock: Path) -> bool:
    try:
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        return False
    with os.fdopen(fd, "w") as handle:
        handle.write(f"{os.getpid()} {socket.gethostname()}\n")
    return True


@contextmanager
def run_folder_lock(run_dir: Path) -> Iterator[Path]:
    """Hold ``run_dir``'s lock while inside; :class:`RunFolderInUse` (naming the folder and the owner's PID) if a
    live process holds it. A lock of a dead process on this host is taken over; one from another host is trusted
    (its PID cannot be checked from here)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    lock = run_dir / LOCK_NAME
    if not _create(lock):
        pid, host = _owner(lock)
        here = host in ("", socket.gethostname())
        if pid is not None and (not here or _alive(pid)):
            raise RunFolderInUse(
                f"hydra.run.dir={str(run_dir)!r} is in use by process {pid}{'' if here else f' on {host}'} "
                f"({lock} exists); allowed: another hydra.run.dir, or wait until that run ends"
            )
        log.warning("run folder %s: taking over the stale lock of process %s, which is gone", run_dir, pid)
        lock.unlink(missing_ok=True)
        if not _create(lock):
            raise RunFolderInUse(
                f"hydra.run.dir={str(run_dir)!r} was locked by another run just now; allowed: another hydra.run.dir"
            )
    try:
        yield lock
    finally:
        if _owner(lock)[0] == os.getpid():
            lock.unlink(missing_ok=True)
