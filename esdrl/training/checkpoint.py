"""Atomic checkpoints: a crash mid-write never leaves a half-written file behind, a full disk says so and keeps the
previous checkpoint, and loading runs no code from the file (``weights_only`` with an allow-list).

Errors name the file: :class:`CheckpointError` for a missing, corrupt, truncated or tampered checkpoint;
``OSError(ENOSPC, "no space left writing <path>")`` for a full disk.
"""

from __future__ import annotations

import errno
import os
import re
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np
import torch
from tensordict import TensorDict
from tensordict._reductions import _make_td

from esdrl.errors import UserError


class DiskFull(UserError, OSError):
    """No space left while writing a checkpoint; the previous file at that path is intact."""


class CheckpointError(UserError, RuntimeError):
    """A checkpoint that is missing, corrupt, incomplete, or holds something a checkpoint never holds."""


SAFE_GLOBALS = (
    # the process's RNG states (numpy's is a uint32 array) and FetchPush's MuJoCo state (float64/int64/bool arrays)
    np._core.multiarray._reconstruct,
    np.ndarray,
    np.dtype,
    np.dtypes.BoolDType,
    np.dtypes.Int8DType,
    np.dtypes.Int16DType,
    np.dtypes.Int32DType,
    np.dtypes.Int64DType,
    np.dtypes.UInt8DType,
    np.dtypes.UInt16DType,
    np.dtypes.UInt32DType,
    np.dtypes.UInt64DType,
    np.dtypes.Float16DType,
    np.dtypes.Float32DType,
    np.dtypes.Float64DType,
    # the collector's in-flight tensordict and the replay buffer's contents
    TensorDict,
    _make_td,
)
"""Everything besides tensors and plain containers that the trainer's checkpoints hold: loading allows these and
nothing else, so a tampered file cannot run code."""


class _RecordingWriter:
    """A binary file whose first ``OSError`` on write is kept: ``torch.save`` replaces it with its own error."""

    def __init__(self, f: BinaryIO):
        self.f, self.error = f, None

    def write(self, data) -> int:
        try:
            return self.f.write(data)
        except OSError as err:
            self.error = self.error or err
            raise

    def flush(self) -> None:
        self.f.flush()


def _write_atomic(path: str | os.PathLike, write: Callable[[BinaryIO], None]) -> Path:
    """``write`` into a temporary file in the same folder, fsync, then rename over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    for stale in path.parent.glob(f".{path.name}.*.tmp"):  # a write killed mid-way (kill -9 runs no finally);
        stale.unlink(missing_ok=True)  # one run per folder (esdrl.run_lock): none is live
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            writer = _RecordingWriter(f)
            try:
                write(writer)
            except Exception as err:
                if writer.error is not None and writer.error is not err:
                    raise writer.error from err
                raise
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as err:
        if err.errno == errno.ENOSPC:
            raise DiskFull(errno.ENOSPC, f"no space left writing {path}; the previous file there is intact") from err
        raise
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def save_atomic(obj, path: str | os.PathLike) -> Path:
    """``torch.save`` ``obj`` to ``path`` atomically."""
    return _write_atomic(path, lambda f: torch.save(obj, f))


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Replace ``path``'s contents with ``text`` (UTF-8) atomically."""
    return _write_atomic(path, lambda f: f.write(text.encode()))


def require_checkpoint(path: str | os.PathLike) -> Path:
    """``path`` if a checkpoint is there; else a :class:`CheckpointError` naming the path looked for (a resume
    that found nothing must not quietly train from scratch)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(
            f"resume=true: no checkpoint at {path.resolve()}; allowed: resume=true with the run folder of an "
            "earlier run (hydra.run.dir=<that folder>), or resume=false to start over"
        )
    return path


_DISALLOWED = re.compile(r"GLOBAL (\S+)|but got <class '([^']+)'>")


def load(path: str | os.PathLike):
    """Load a checkpoint written by :func:`save_atomic`: tensors, plain containers and :data:`SAFE_GLOBALS` only."""
    path = Path(path)
    require_checkpoint(path)
    try:
        with torch.serialization.safe_globals(list(SAFE_GLOBALS)):
            return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch reports a bad file as EOFError, OSError, RuntimeError or UnpicklingError
        found = _DISALLOWED.search(str(err))
        if found:
            raise CheckpointError(
                f"checkpoint {path} holds {found.group(1) or found.group(2)}, which no checkpoint of this project "
                "holds; not loaded (it could run code)"
            ) from err
        raise CheckpointError(f"checkpoint {path} is corrupt or incomplete ({type(err).__name__})") from err
