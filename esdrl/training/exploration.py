"""Exploration that mixes uniformly random actions into the noisy policy (not in the paper; baselines' HER recipe
for the Fetch tasks, ``random_eps``): with probability ε an env's action is drawn uniformly from the action box,
otherwise it is μ(s) + N(0, σ) as the paper's DDPG."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Bounded

from esdrl import keys
from esdrl.errors import ConfigError


class UniformActionMixing(TensorDictModuleBase):
    """Replaces ``"action"`` by a uniform draw from ``spec``'s box in each env with probability ``eps`` (draws from
    ``generator``, by default the global torch generator, whose state the trainer checkpoints)."""

    def __init__(self, spec: Bounded, eps: float, generator: torch.Generator | None = None):
        super().__init__()
        if not 0.0 <= eps <= 1.0:
            raise ConfigError(owner="UniformActionMixing", field="eps", value=eps, allowed="a number in [0, 1]")
        self.in_keys, self.out_keys = [keys.ACTION], [keys.ACTION]
        self.eps, self.generator = float(eps), generator
        self.register_buffer("low", spec.space.low.reshape(-1).clone())
        self.register_buffer("high", spec.space.high.reshape(-1).clone())

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(keys.ACTION)
        batch = action.shape[:-1]
        pick = torch.rand(*batch, 1, device=action.device, generator=self.generator) < self.eps
        uniform = self.low + (self.high - self.low) * torch.rand(
            action.shape, device=action.device, generator=self.generator
        )
        return tensordict.set(keys.ACTION, torch.where(pick, uniform.to(action.dtype), action))
