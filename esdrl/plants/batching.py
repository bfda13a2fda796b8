"""Batch helpers shared by the plants: done specs and partial resets (only envs flagged by ``"_reset"``)."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite


def reset_mask(tensordict: TensorDictBase | None, batch_size: torch.Size) -> torch.Tensor | None:
    """The boolean ``"_reset"`` mask of shape ``batch_size``, or ``None`` when every env resets."""
    if tensordict is None or "_reset" not in tensordict.keys():
        return None
    return tensordict.get("_reset").reshape(batch_size)


def keep_unreset(fresh: TensorDictBase, current: TensorDictBase | None, mask: torch.Tensor | None) -> TensorDictBase:
    """Take ``fresh`` values for the reset envs and ``current`` ones for the others (keys present in both)."""
    if mask is None or current is None:
        return fresh
    present = set(current.keys(True, True))
    for key in fresh.keys(True, True):
        if key not in present:
            continue
        new = fresh.get(key)
        old = current.get(key).to(new.dtype)
        m = mask.reshape(mask.shape + (1,) * (new.ndim - mask.ndim))
        fresh.set(key, torch.where(m, new, old))
    return fresh


def done_specs(batch_size: torch.Size) -> Composite:
    """``done``, ``terminated`` and ``truncated`` flags of shape ``(*batch_size, 1)``."""
    flag = dict(n=2, shape=(*batch_size, 1), dtype=torch.bool)
    return Composite(
        done=Categorical(**flag), terminated=Categorical(**flag), truncated=Categorical(**flag), shape=batch_size
    )
