"""Observation decimation: keep every k-th point of a profile observation along its last axis.

The LEBT observation is [X, Y, X', Y'] on 4000 grid points (4×4000 float32 = 64 KB per state, twice per
transition in the replay buffer); ``k = 10`` keeps 4×400, 10× less memory and network input, for cheap training.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import Transform

from esdrl import keys
from esdrl.errors import ConfigError


class ObservationDecimation(Transform):
    """``observation[..., ::k]`` on step and reset, with the spec updated to match."""

    def __init__(self, k: int, key=keys.OBSERVATION):
        if int(k) < 1:
            raise ConfigError(owner="ObservationDecimation", field="k", value=k, allowed="an integer ≥ 1")
        super().__init__(in_keys=[key], out_keys=[key])
        self.k = int(k)

    def _apply_transform(self, obs: torch.Tensor) -> torch.Tensor:
        return obs[..., :: self.k].contiguous()

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        for key in self.in_keys:
            spec = observation_spec[key]
            n = spec.shape[-1]
            kept = (n + self.k - 1) // self.k
            shape = torch.Size([*spec.shape[:-1], kept])
            if isinstance(spec, Bounded):
                low, high = spec.space.low[..., :: self.k], spec.space.high[..., :: self.k]
                observation_spec[key] = Bounded(low, high, shape=shape, dtype=spec.dtype, device=spec.device)
            else:
                observation_spec[key] = Unbounded(shape=shape, dtype=spec.dtype, device=spec.device)
        return observation_spec
