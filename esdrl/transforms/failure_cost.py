"""An ES cost with a slope inside the LEBT's infeasible region (an option, not in the paper).

A failed solve earns the flat failure reward (−1) wherever the beam is lost, so ES, which climbs a measured cost,
has no direction to move while it sits among infeasible settings. This cost grades a failure by where along the
line it happened,

    c = R                                  where the solve succeeds (R = 1/(1 + P) ∈ (0, 1], eq. reward),
    c = −(1 − z_fail / z_max)              where it fails at z_fail ∈ [0, z_max],

so that a setting that carries the beam further before losing it costs less, and every failure still costs less
than any feasible setting (c ≤ 0 < R). ``z_fail`` is the plant's ``("diag", "fail_z")``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Unbounded
from torchrl.envs import Transform

from esdrl import keys
from esdrl.errors import ConfigError

FAIL_Z_KEY = ("diag", "fail_z")
GRADED_COST_KEY = ("diag", "graded_cost")


class GradedFailureCost(Transform):
    """Writes c (module docstring) to ``("diag", "graded_cost")`` on reset and after every step; set
    ``controller.cost_key: diag.graded_cost`` to have ES climb it."""

    def __init__(self, z_max: float = 11.70):
        super().__init__(in_keys=[], out_keys=[])
        if not z_max > 0:
            raise ConfigError(owner="GradedFailureCost", field="z_max", value=z_max, allowed="the line's length > 0 m")
        self.z_max = float(z_max)

    def cost(self, td: TensorDictBase) -> torch.Tensor:
        ok = td.get(keys.STATUS) == 0
        reached = (td.get(FAIL_Z_KEY) / self.z_max).clamp(0.0, 1.0)
        return torch.where(ok, td.get(keys.OBJECTIVE), -(1.0 - reached)).to(torch.float32)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict.set(GRADED_COST_KEY, self.cost(next_tensordict))

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return tensordict_reset.set(GRADED_COST_KEY, self.cost(tensordict_reset))

    def transform_observation_spec(self, observation_spec):
        scalar = observation_spec[keys.OBJECTIVE]
        observation_spec[GRADED_COST_KEY] = Unbounded(shape=scalar.shape, dtype=torch.float32, device=scalar.device)
        return observation_spec
