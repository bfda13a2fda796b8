"""Experience replay (paper: |D| = 10⁶ transitions, uniform) on TorchRL's replay buffers, with optional
hindsight goal relabelling (HER, Andrychowicz et al. 2017) through TorchRL's ``HERReplayBuffer``."""

from __future__ import annotations

from pathlib import Path

from torchrl.data import HERReplayBuffer, LazyMemmapStorage, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler

from esdrl import keys
from esdrl.errors import ConfigError
from esdrl.hparams import ReplayConfig
from esdrl.plants.contract import GoalRelabelling  # re-exported: the trainer and HER take it from here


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
        raise ConfigError(
            key="buffer.her_ratio",
            value=config.her_ratio,
            allowed="0 for this plant (hindsight relabelling needs a goal-conditioned plant that says how)",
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
