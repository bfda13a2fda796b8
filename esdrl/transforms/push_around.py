"""A planar ES objective on FetchPush: the push-pose objective plus a clearance term in front of the block (not in
the paper).

The push-pose objective J = −(‖p − p*‖ + d2) (:mod:`esdrl.transforms.push_objective`) draws the gripper p
straight at the pre-push pose p* = b − δ·ĝ behind the block b; from the goal's side that line runs through the
block, and ES shoves it away from the goal (on the moving goal at α = 0.004, k = 100: off the table in 6 of 10
episodes). Lifting the pose
(``approach_height``) clears the block, but ES's dither then keeps the gripper a few centimetres above the block's
centre, where it pushes on the top edge. This objective keeps the gripper at the block's height and adds a
clearance term that is zero behind the block and grows in front of it:

    J = −(‖p − p*‖ + d2 + λ·w·max(0, R − ‖(p − b)_xy‖)),    w = (1 − cos φ)/2,

with φ the angle in the table plane between p − b and −ĝ (w = 0 straight behind the block, 1 on the goal's
side), R the clearance radius and λ its weight. Its gradient turns ES's path round the block within R; behind
the block only the push-pose term acts, so pushing is unchanged. It reads the measured positions (gripper, block,
goal) the paper's reward already needs: an objective, not a model.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from esdrl.errors import ConfigError
from esdrl.plants.fetch.env import BLOCK_KEY, D2_KEY, GOAL_KEY, GRIP_KEY
from esdrl.plants.fetch.scripted import pre_push_pose
from esdrl.transforms.push_objective import PushPoseObjective


class PushAroundObjective(PushPoseObjective):
    """Writes J of the module docstring to ``("diag", "push_objective")`` on reset and after every step."""

    def __init__(self, offset: float = 0.04, radius: float = 0.07, weight: float = 2.0):
        super().__init__(offset)
        if not offset > 0.0:
            raise ConfigError(
                owner="PushAroundObjective", field="offset", value=offset, allowed="> 0 m (ĝ needs p* ≠ b)"
            )
        if not 0.0 < radius < 0.5:
            raise ConfigError(
                owner="PushAroundObjective", field="radius", value=radius, allowed="a distance in (0, 0.5) m"
            )
        if not weight >= 0.0:
            raise ConfigError(owner="PushAroundObjective", field="weight", value=weight, allowed="≥ 0")
        self.radius, self.weight = float(radius), float(weight)

    def clearance(self, grip: torch.Tensor, block: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """λ·w·max(0, R − ‖(p − b)_xy‖), shape (..., 1)."""
        back = (target - block)[..., :2] / self.offset  # −ĝ
        rel = (grip - block)[..., :2]
        dist = torch.linalg.vector_norm(rel, dim=-1, keepdim=True)
        cos = (rel * back).sum(-1, keepdim=True) / dist.clamp_min(1e-9)
        return self.weight * (1 - cos) / 2 * (self.radius - dist).clamp(min=0.0)

    def objective(self, td: TensorDictBase) -> torch.Tensor:
        grip, block = td.get(GRIP_KEY), td.get(BLOCK_KEY)
        target = pre_push_pose(block, td.get(GOAL_KEY), self.offset)
        distance = torch.linalg.vector_norm(grip - target, dim=-1, keepdim=True)
        return -(distance + td.get(D2_KEY) + self.clearance(grip, block, target))
