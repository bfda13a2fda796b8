"""Geometric drift of the LEBT (paper, "Simulation Results"): Q10's longitudinal position moves,

    L_9-10(t) = L*_9-10 + ΔL(t),   L* = 176 mm,

with ΔL ramped 0 → 150 mm over steps 100–200, held to 300 and ramped back to 0 by 400. Written as a per-quad
shift ``("plant", "quad_shift")`` [m] that the KV integrator applies to the quads' entrance positions.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from esdrl import keys
from esdrl.errors import ConfigError
from esdrl.transforms.exogenous import ExogenousSchedule
from esdrl.transforms.schedules import PiecewiseLinear

SHIFT_KEY = ("plant", "quad_shift")


class GeometricDrift(ExogenousSchedule):
    """Shifts quad ``magnet`` (0-based; Q10 = 9) by ΔL(t) metres for the setting each step makes."""

    def __init__(
        self,
        n_quads: int = 22,
        magnet: int = 9,
        steps: Sequence[float] = (100, 200, 300, 400),
        shifts_m: Sequence[float] = (0.0, 0.15, 0.15, 0.0),
        step_key=keys.PLANT_STEP,
    ):
        if not 0 <= int(magnet) < n_quads:
            raise ConfigError(
                owner="GeometricDrift", field="magnet", value=magnet, allowed=f"an index in [0, {n_quads})"
            )
        super().__init__(SHIFT_KEY, step_key, lead=1)
        self.n_quads, self.magnet = int(n_quads), int(magnet)
        self.delta = PiecewiseLinear(steps, shifts_m, name="GeometricDrift")

    def value(self, t: torch.Tensor) -> torch.Tensor:
        shift = torch.zeros((*t.shape[:-1], self.n_quads), dtype=torch.float64)
        shift[..., self.magnet] = self.delta(t)[..., 0]
        return shift
