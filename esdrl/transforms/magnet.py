"""Sinusoidal magnet perturbation of the LEBT (paper, "Simulation Results"):

    Q_j(t) = Q_j* + A(t)·sin(ν t),   j ∈ {Q1, Q10},   Q1* = 1.21 T/m, Q10* = 3.5 T/m,   ν = π/50 rad/step

with A(t) = 0 before step 100, ramping 0.25 → 0.75 over steps 100–500, then 0. The perturbed magnets are
overridden whatever the controller asks (the plant reads ``("plant", "quad_override")``: NaN = not
overridden), so the controller effectively drives the other 20 — "the action space excludes Q1 and Q10".
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from esdrl import keys
from esdrl.errors import ConfigError
from esdrl.transforms.exogenous import ExogenousSchedule
from esdrl.transforms.schedules import PiecewiseLinear

OVERRIDE_KEY = ("plant", "quad_override")


class MagnetPerturbation(ExogenousSchedule):
    """Writes the overridden gradients of ``magnets`` (0-based quad indices) for the setting each step makes."""

    def __init__(
        self,
        n_quads: int = 22,
        magnets: Sequence[int] = (0, 9),
        setpoints: Sequence[float] = (1.21, 3.5),
        nu: float = math.pi / 50,
        amplitude_steps: Sequence[float] = (100, 500),
        amplitude_values: Sequence[float] = (0.25, 0.75),
        step_key=keys.PLANT_STEP,
    ):
        magnets, setpoints = list(magnets), [float(s) for s in setpoints]
        if len(magnets) != len(setpoints) or not magnets:
            raise ConfigError(
                owner="MagnetPerturbation",
                field="magnets",
                value=magnets,
                allowed=f"one or more indices, as many as setpoints ({len(setpoints)})",
            )
        if any(not 0 <= m < n_quads for m in magnets) or len(set(magnets)) != len(magnets):
            raise ConfigError(
                owner="MagnetPerturbation",
                field="magnets",
                value=magnets,
                allowed=f"distinct indices in [0, {n_quads})",
            )
        if not math.isfinite(nu):
            raise ConfigError(
                owner="MagnetPerturbation", field="nu", value=nu, allowed="a finite angular frequency [rad/step]"
            )
        super().__init__(OVERRIDE_KEY, step_key, lead=1)
        self.n_quads, self.magnets, self.nu = int(n_quads), magnets, float(nu)
        self.setpoints = torch.tensor(setpoints, dtype=torch.float64)
        self.amplitude = PiecewiseLinear(amplitude_steps, amplitude_values, name="MagnetPerturbation.amplitude")

    def gradients(self, t: torch.Tensor) -> torch.Tensor:
        """Q_j(t) for the perturbed magnets, shape ``(*t.shape[:-1], len(magnets))``."""
        return self.setpoints + self.amplitude(t) * torch.sin(self.nu * t.double())

    def value(self, t: torch.Tensor) -> torch.Tensor:
        override = torch.full((*t.shape[:-1], self.n_quads), math.nan, dtype=torch.float64)
        override[..., self.magnets] = self.gradients(t)
        return override
