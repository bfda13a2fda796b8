"""Experience replay (paper: |D| = 10⁶ transitions, uniform) on TorchRL's replay buffers, with optional
hindsight goal relabelling (HER, Andrychowicz et al. 2017) through TorchRL's ``HERReplayBuffer``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, NamedTuple

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import HERReplayBuffer, LazyMemmapStorage, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler

from esdrl import keys

STORAGES = ("tensor", "memmap")
HER_STRATEGIES = ("future", "final", "episode", "random")


@dataclass
class ReplayConfig:
    """``storage``: ``"tensor"`` (RAM, ``LazyTensorStorage``) or ``"memmap"`` (disk-backed, ``LazyMemmapStorage``).

    ``her_ratio``: fraction of each sampled batch whose goal is replaced by one the episode achieved (0: plain
    uniform replay, the paper's DDPG); ``her_strategy``: where that goal comes from (TorchRL's strategies).
    """

    size: int = 1_000_000
    storage: str = "tensor"
    her_ratio: float = 0.0
    her_strategy: str = "future"

    def __post_init__(self):
        if int(self.size) < 1:
            raise ValueError(f"ReplayConfig: size={self.size!r} is invalid; allowed: an integer ≥ 1")
        if self.storage not in STORAGES:
            raise ValueError(f"ReplayConfig: storage={self.storage!r} is invalid; allowed: one of {STORAGES}")
        if not 0.0 <= self.her_ratio <= 1.0:
            raise ValueError(f"ReplayConfig: her_ratio={self.her_ratio!r} is invalid; allowed: a number in [0, 1]")
        if self.her_strategy not in HER_STRATEGIES:
            raise ValueError(
                f"ReplayConfig: her_strategy={self.her_strategy!r} is invalid; allowed: one of {HER_STRATEGIES}"
            )


class GoalRelabelling(NamedTuple):
    """What a goal-conditioned plant tells HER: where the goal and the achieved goal are stored, and
    ``relabel(td)``, which rewrites whatever else depends on the goal (observation, reward) in a sampled
    transition whose ``goal_key`` already holds the new goal, and returns the new reward."""

    goal_key: NestedKey
    achieved_goal_key: NestedKey
    relabel: Callable[[TensorDictBase], torch.Tensor]
    reads: tuple = ()
    """Every key ``relabel`` and the goal swap read, so the trainer stores them with the loss's keys."""


def make_replay_buffer(
    config: ReplayConfig,
    batch_size: int,
    scratch_dir: Path | None = None,
    relabelling: GoalRelabelling | None = None,
) -> TensorDictReplayBuffer:
    """A uniformly sampled buffer of ``config.size`` transitions; memmap files go under ``scratch_dir``.

    With ``config.her_ratio`` > 0 it is a ``HERReplayBuffer`` that relabels with ``relabelling`` (required) and
    never draws a goal across a :data:`esdrl.keys.SEGMENT_END` (set by the trainer at each stored piece's end).
    """
    if config.storage == "memmap":
        storage = LazyMemmapStorage(config.size, scratch_dir=str(scratch_dir) if scratch_dir else None)
    else:
        storage = LazyTensorStorage(config.size)
    if config.her_ratio == 0:
        return TensorDictReplayBuffer(storage=storage, sampler=RandomSampler(), batch_size=batch_size)
    if relabelling is None:
        raise ValueError(
            f"buffer.her_ratio={config.her_ratio!r} needs a goal-conditioned plant that says how to relabel goals; "
            "allowed for this plant: 0"
        )
    return HERReplayBuffer(
        relabelling.relabel,
        her_ratio=config.her_ratio,
        strategy=config.her_strategy,
        goal_key=relabelling.goal_key,
        achieved_goal_key=relabelling.achieved_goal_key,
        end_key=keys.SEGMENT_END,
        storage=storage,
        sampler=RandomSampler(),
        batch_size=batch_size,
    )
