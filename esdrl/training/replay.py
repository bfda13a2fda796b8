"""Uniform experience replay (paper: |D| = 10⁶ transitions, uniform) on TorchRL's replay buffers."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from torchrl.data import LazyMemmapStorage, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler

STORAGES = ("tensor", "memmap")


@dataclass
class ReplayConfig:
    """``storage``: ``"tensor"`` (RAM, ``LazyTensorStorage``) or ``"memmap"`` (disk-backed, ``LazyMemmapStorage``)."""

    size: int = 1_000_000
    storage: str = "tensor"

    def __post_init__(self):
        if int(self.size) < 1:
            raise ValueError(f"ReplayConfig: size={self.size!r} is invalid; allowed: an integer ≥ 1")
        if self.storage not in STORAGES:
            raise ValueError(f"ReplayConfig: storage={self.storage!r} is invalid; allowed: one of {STORAGES}")


def make_replay_buffer(config: ReplayConfig, batch_size: int, scratch_dir: Path | None = None) -> TensorDictReplayBuffer:
    """A uniformly sampled buffer of ``config.size`` transitions; memmap files go under ``scratch_dir``."""
    if config.storage == "memmap":
        storage = LazyMemmapStorage(config.size, scratch_dir=str(scratch_dir) if scratch_dir else None)
    else:
        storage = LazyTensorStorage(config.size)
    return TensorDictReplayBuffer(storage=storage, sampler=RandomSampler(), batch_size=batch_size)
