"""An ES objective on FetchPush that makes a local search push towards the goal (not in the paper).

The paper's measured reward −(d1 + d2) gives bounded ES, which only follows the local gradient, no reason to go
round the block: it drives the gripper straight at the block and pushes it along the gripper → block line, which
points at the goal only by chance (measured: ES alone on −(d1 + d2) does not beat the zero-action policy on the
moving goal). This objective keeps the paper's d2 term and replaces d1 by the distance to the *pre-push pose*, the
point behind the block on the goal → block line,

    J = −(‖p − p*‖ + d2),    p* = b − δ·ĝ,   ĝ = (g − b)_xy / ‖(g − b)_xy‖,   p*_z = b_z,

with p the gripper, b the block, g the goal and δ the pusher offset (block half-size plus finger: 0.04 m). From
p* a dither towards the block moves it along ĝ, which lowers d2; p* moves with the block, so ES follows it.
With ``approach_height`` h > 0 the pose is raised while the gripper is far from it in the table plane,
p*_z = b_z + h·min(1, ‖(p − p*)_xy‖ / ``approach_radius``), so that the straight path ES takes towards p* passes
over the block instead of knocking it. All three positions are measured (the paper's reward already needs them),
so this is an objective, not a model.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs import Transform

from esdrl.errors import ConfigError
from esdrl.plants.fetch.env import BLOCK_KEY, D2_KEY, GOAL_KEY, GRIP_KEY
from esdrl.plants.fetch.scripted import pre_push_pose

PUSH_OBJECTIVE_KEY = ("diag", "push_objective")


class PushPoseObjective(Transform):
    """Writes J = −(‖p − p*‖ + d2) to ``("diag", "push_objective")`` on reset and after every step."""

    def __init__(self, offset: float = 0.04, approach_height: float = 0.0, approach_radius: float = 0.05):
        super().__init__(in_keys=[], out_keys=[])
        for name, value in (("offset", offset), ("approach_height", approach_height)):
            if not 0.0 <= value < 0.5:
                raise ConfigError(
                    owner="PushPoseObjective", field=name, value=value, allowed="a distance in [0, 0.5) m"
                )
        if not approach_radius > 0:
            raise ConfigError(
                owner="PushPoseObjective", field="approach_radius", value=approach_radius, allowed="> 0 m"
            )
        self.offset, self.approach_height, self.approach_radius = (
            float(offset),
            float(approach_height),
            float(approach_radius),
        )

    def objective(self, td: TensorDictBase) -> torch.Tensor:
        grip = td.get(GRIP_KEY)
        target = pre_push_pose(td.get(BLOCK_KEY), td.get(GOAL_KEY), self.offset)
        if self.approach_height > 0:
            far = torch.linalg.vector_norm((grip - target)[..., :2], dim=-1, keepdim=True) / self.approach_radius
            lift = self.approach_height * far.clamp(max=1.0)
            target = torch.cat([target[..., :2], target[..., 2:] + lift], dim=-1)
        return -(torch.linalg.vector_norm(grip - target, dim=-1, keepdim=True) + td.get(D2_KEY))

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict.set(PUSH_OBJECTIVE_KEY, self.objective(next_tensordict))

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return tensordict_reset.set(PUSH_OBJECTIVE_KEY, self.objective(tensordict_reset))

    def transform_observation_spec(self, observation_spec):
        from torchrl.data import Unbounded

        scalar = observation_spec[D2_KEY]
        observation_spec[PUSH_OBJECTIVE_KEY] = Unbounded(shape=scalar.shape, dtype=scalar.dtype, device=scalar.device)
        return observation_spec
