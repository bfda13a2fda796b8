"""Sign-changing control direction of the 1-D plant (paper, "Motivating Example"): b(t) = b0·cos(2πft)."""

from __future__ import annotations

import math

import torch

from esdrl import keys
from esdrl.errors import ConfigError
from esdrl.transforms.exogenous import ExogenousSchedule

B_KEY = ("plant", "b")


class ControlDirectionDrift(ExogenousSchedule):
    """Writes b(t) = b0·cos(2π f t) to ``("plant", "b")`` before every step.

    ``b`` is sampled at the midpoint t = (n + ½)·dt of the control interval n, so holding it over the interval
    (as the plant does) is second-order accurate in dt·f. ``f`` may be a scalar or one value per env
    (a tensor broadcastable to the batch), so one batched rollout can cover several frequencies.
    """

    def __init__(self, b0: float, f: float | torch.Tensor, dt: float, step_key=keys.PLANT_STEP):
        f_tensor = torch.as_tensor(f, dtype=torch.float64)
        if not torch.isfinite(f_tensor).all() or (f_tensor < 0).any():
            raise ConfigError(owner="ControlDirectionDrift", field="f", value=f, allowed="finite frequencies ≥ 0 [Hz]")
        if not (dt > 0 and math.isfinite(dt)):
            raise ConfigError(owner="ControlDirectionDrift", field="dt", value=dt, allowed="a positive finite number")
        super().__init__(B_KEY, step_key)
        self.b0, self.dt = float(b0), float(dt)
        self.register_buffer("f", f_tensor.reshape(-1, 1) if f_tensor.ndim else f_tensor)

    def value(self, step: torch.Tensor) -> torch.Tensor:
        t = (step.double() + 0.5) * self.dt
        return (self.b0 * torch.cos(2 * math.pi * self.f * t)).float()
