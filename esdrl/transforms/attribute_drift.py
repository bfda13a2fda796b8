"""A generic drift of any Gymnasium environment: a named attribute of the unwrapped env (Pendulum-v1's gravity
``g``, its mass ``m``) set from a schedule in control steps before every step,

    attr(t) = base + PiecewiseLinear(steps, values)(t) + amplitude·sin(ν t),

with t the number of steps since the transform was built (the machine's time: it runs on across episode
resets), so any registered environment becomes a time-varying plant from config, the controller never told.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.envs import Transform

from esdrl.errors import ConfigError
from esdrl.plants.gym_plant import unwrapped_envs
from esdrl.transforms.schedules import PiecewiseLinear


class AttributeDrift(Transform):
    """Sets ``attribute`` of every unwrapped env to the schedule's value (module docstring) before each step;
    ``values`` are offsets from ``base`` (default: the attribute's value when first seen)."""

    def __init__(
        self,
        attribute: str,
        steps: Sequence[float] = (0.0,),
        values: Sequence[float] = (0.0,),
        base: float | None = None,
        amplitude: float = 0.0,
        nu: float = 0.0,
        after: float | None = None,
    ):
        if not isinstance(attribute, str) or not attribute.isidentifier():
            raise ConfigError(owner="AttributeDrift", field="attribute", value=attribute, allowed="an attribute name")
        for name, value in (("amplitude", amplitude), ("nu", nu), ("base", 0.0 if base is None else base)):
            if not math.isfinite(value):
                raise ConfigError(owner="AttributeDrift", field=name, value=value, allowed="a finite number")
        super().__init__(in_keys=[], out_keys=[])
        self.attribute, self.base, self.amplitude, self.nu = attribute, base, float(amplitude), float(nu)
        last = float(list(values)[-1]) if after is None else float(after)
        self.schedule = PiecewiseLinear(steps, values, before=float(list(values)[0]), after=last, name="AttributeDrift")
        self.t = 0

    def value(self, t: int) -> float:
        offset = float(self.schedule(torch.tensor([float(t)]))[0])
        return float(self.base) + offset + self.amplitude * math.sin(self.nu * t)

    def _set_attribute(self) -> None:
        envs = unwrapped_envs(self.parent)
        if self.base is None:
            if not hasattr(envs[0], self.attribute):
                raise AttributeError(
                    f"AttributeDrift: attribute={self.attribute!r} is invalid; {type(envs[0]).__name__} has no "
                    "such attribute"
                )
            self.base = float(getattr(envs[0], self.attribute))
        value = self.value(self.t)
        for env in envs:
            setattr(env, self.attribute, value)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        self._set_attribute()  # the value in force during this step
        self.t += 1
        return tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        self._set_attribute()
        return tensordict_reset
