"""A hand-made FetchPush controller, the simple baseline every learned controller is measured beside (and the
source of demonstrations for training, ``experiment.demos``).

It reads the measured positions — gripper p, block b, goal g — that the paper's reward also needs, and pushes the
block along the block → goal line ĝ = (g − b)_xy/‖(g − b)_xy‖:

1. approach: go to the pre-push point q = b − δ·ĝ (:func:`pre_push_pose`, the pose the ES objective
   :mod:`esdrl.transforms.push_objective` also aims at), above the block (z = b_z + h) so as not to knock it, and
   while the gripper is low near the block rise first;
2. descend at q to the block's height;
3. push: aim beyond the block along ĝ (by d2, at most 5 cm) while the gripper stays behind the block (along ĝ) and in
line with
   it (within ``lateral`` of the line), and stop once d2 is below ``settle``.

The action is the displacement command a = clip(gain·(target − p)/0.05 m, −1, 1), at most ``push_speed`` while
pushing (the block slides on after a fast push and overshoots); FetchPush moves the gripper by 0.05 m·a per step.
The gripper dimension is 0 (FetchPush ignores it).
It knows only this plant's keys and geometry, so it lives beside the plant, not among the paper's controllers.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from esdrl import keys
from esdrl.plants.fetch.env import ACTION_DIM, BLOCK_KEY, GOAL_KEY, GRIP_KEY

STEP_M = 0.05
"""FetchPush's displacement per unit action and step (m)."""


def pre_push_pose(block: torch.Tensor, goal: torch.Tensor, offset: float) -> torch.Tensor:
    """p* = b − δ·ĝ at the block's height, for positions of shape (..., 3); ĝ is (1, 0) where g = b in the plane."""
    towards = goal[..., :2] - block[..., :2]
    norm = torch.linalg.vector_norm(towards, dim=-1, keepdim=True)
    unit = torch.where(norm > 1e-9, towards / norm.clamp_min(1e-9), torch.tensor([1.0, 0.0], dtype=block.dtype))
    return torch.cat([block[..., :2] - offset * unit, block[..., 2:]], dim=-1)


class ScriptedPusher(TensorDictModuleBase):
    """The three-phase pusher of the module docstring, batched; writes ``out_key``."""

    def __init__(
        self,
        out_key=keys.ACTION,
        offset: float = 0.06,
        hover: float = 0.05,
        lateral: float = 0.02,
        settle: float = 0.02,
        gain: float = 1.0,
        push_speed: float = 0.4,
    ):
        super().__init__()
        self.in_keys, self.out_keys = [GRIP_KEY, BLOCK_KEY, GOAL_KEY], [out_key]
        self.offset, self.hover, self.lateral, self.settle, self.gain = offset, hover, lateral, settle, gain
        self.push_speed = push_speed

    def target(self, grip: torch.Tensor, block: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Where the gripper heads this step (..., 3), and whether it is pushing (..., 1)."""
        towards = goal[..., :2] - block[..., :2]
        d2_xy = torch.linalg.vector_norm(towards, dim=-1, keepdim=True)
        unit = towards / d2_xy.clamp_min(1e-9)
        rel = grip[..., :2] - block[..., :2]
        behind = -(rel * unit).sum(-1, keepdim=True)  # > 0: the gripper is on the far side from the goal
        off_line = (rel[..., 0:1] * unit[..., 1:2] - rel[..., 1:2] * unit[..., 0:1]).abs()
        low = grip[..., 2:] < block[..., 2:] + 0.02
        pushing = (behind > 0.01) & (off_line < self.lateral) & low
        q = pre_push_pose(block, goal, self.offset)
        at_q = torch.linalg.vector_norm((grip - q)[..., :2], dim=-1, keepdim=True) < 0.01
        above = torch.cat([q[..., :2], block[..., 2:] + self.hover], dim=-1)
        near_block = torch.linalg.vector_norm(rel, dim=-1, keepdim=True) < 0.08
        rise = torch.cat([grip[..., :2], block[..., 2:] + self.hover], dim=-1)
        approach = torch.where(low & near_block & ~at_q, rise, torch.where(at_q, q, above))
        lead = d2_xy.clamp(max=0.05)  # aim less far beyond the block as it nears the goal, so it does not overshoot
        push = torch.cat([block[..., :2] + lead * unit, block[..., 2:]], dim=-1)
        target = torch.where(pushing, push, approach)
        return torch.where(d2_xy < self.settle, grip, target), pushing

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        grip, block, goal = (tensordict.get(k) for k in self.in_keys)
        target, pushing = self.target(grip, block, goal)
        move = (self.gain * (target - grip) / STEP_M).clamp(-1.0, 1.0)
        move = torch.where(pushing, move.clamp(-self.push_speed, self.push_speed), move)  # the block coasts
        action = torch.cat([move, move.new_zeros(*move.shape[:-1], ACTION_DIM - 3)], dim=-1)
        return tensordict.set(self.out_keys[0], action.to(torch.float32))
