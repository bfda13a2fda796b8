"""Group-wise actuation (paper, "DRL Training Procedure", Phase I): only one group of actuators moves.

The 22 LEBT quadrupoles are partitioned into longitudinally contiguous groups; while group g is trained, the
action components of every other quad are replaced by ``held`` (0 in the plant's relative mode: Q_i(t+1) = Q_i(0),
"the rest are held at nominal settings"). ``set_active(None)`` lifts the mask (Phases II and III).

The mask is applied in place to the policy's action tensor, so the transition a collector stores carries the
action actually applied and the critic learns Q(s, a) of that action, not of the components that were dropped.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.envs import Transform

from esdrl import keys
from esdrl.errors import ConfigError


def check_groups(groups: Sequence[Sequence[int]], n_actions: int) -> list[list[int]]:
    """``groups`` as lists of ints, checked to be non-empty, contiguous, disjoint and inside [0, n_actions)."""
    out = [[int(i) for i in g] for g in groups]
    flat = [i for g in out for i in g]
    if not out or any(not g for g in out):
        raise ConfigError(owner="ActionGroupMask", field="groups", value=out, allowed="one or more non-empty groups")
    if any(not 0 <= i < n_actions for i in flat) or len(set(flat)) != len(flat):
        raise ConfigError(
            owner="ActionGroupMask", field="groups", value=out, allowed=f"disjoint indices in [0, {n_actions})"
        )
    if any(g != list(range(g[0], g[0] + len(g))) for g in out):
        raise ConfigError(
            owner="ActionGroupMask", field="groups", value=out, allowed="contiguous ascending index ranges"
        )
    return out


class ActionGroupMask(Transform):
    """Replaces the action components outside the active group by ``held`` before the plant sees them."""

    def __init__(self, n_actions: int, groups: Sequence[Sequence[int]], held: float = 0.0, key=keys.ACTION):
        super().__init__(in_keys=[], out_keys=[], in_keys_inv=[key], out_keys_inv=[key])
        self.n_actions, self.held, self.key = int(n_actions), float(held), key
        self.groups = check_groups(groups, self.n_actions)
        self.register_buffer("mask", torch.ones(self.n_actions, dtype=torch.bool))
        self.active: int | None = None

    def set_active(self, group: int | None) -> None:
        """Train only group ``group`` (an index into ``groups``), or all actuators for ``None``."""
        if group is not None and not 0 <= int(group) < len(self.groups):
            raise ConfigError(
                owner="ActionGroupMask", field="group", value=group, allowed=f"None or 0..{len(self.groups) - 1}"
            )
        self.active = None if group is None else int(group)
        self.mask.fill_(group is None)
        if group is not None:
            self.mask[self.groups[self.active]] = True

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.active is not None:
            action = tensordict.get(self.key)
            action.masked_fill_(~self.mask, self.held)  # in place: the caller's (stored) action is the applied one
        return tensordict
