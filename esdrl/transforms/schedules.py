"""Piecewise-linear schedules in control steps, for the paper's perturbation and drift profiles."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from esdrl.errors import ConfigError


class PiecewiseLinear:
    """Linear interpolation through ``(steps[i], values[i])``; ``before`` / ``after`` outside the knots.

    The paper's magnet amplitude A(t) — 0 before step 100, 0.25 → 0.75 over 100–500, then 0 — is
    ``PiecewiseLinear([100, 500], [0.25, 0.75])``; the Q9–Q10 drift ΔL(t) is
    ``PiecewiseLinear([100, 200, 300, 400], [0, 0.15, 0.15, 0])``.
    """

    def __init__(
        self,
        steps: Sequence[float],
        values: Sequence[float],
        before: float = 0.0,
        after: float = 0.0,
        name: str = "schedule",
    ):
        steps, values = [float(s) for s in steps], [float(v) for v in values]
        if len(steps) < 1 or len(steps) != len(values):
            raise ConfigError(
                owner=name, field="steps", value=steps, allowed=f"one or more steps, as many as values ({len(values)})"
            )
        if any(b <= a for a, b in zip(steps, steps[1:])):
            raise ConfigError(owner=name, field="steps", value=steps, allowed="strictly increasing steps")
        if not all(math.isfinite(x) for x in steps + values + [before, after]):
            bad = [x for x in (*steps, *values, before, after) if not math.isfinite(x)]
            raise ConfigError(owner=name, field="values", value=bad, allowed="finite steps, values, before and after")
        self.steps = torch.tensor(steps, dtype=torch.float64)
        self.values = torch.tensor(values, dtype=torch.float64)
        self.before, self.after = float(before), float(after)

    def __call__(self, t: torch.Tensor) -> torch.Tensor:
        t = t.to(torch.float64)
        idx = torch.searchsorted(self.steps, t.contiguous(), right=True).clamp(1, max(len(self.steps) - 1, 1))
        if len(self.steps) == 1:
            inside = torch.full_like(t, float(self.values[0]))
        else:
            t0, t1 = self.steps[idx - 1], self.steps[idx]
            v0, v1 = self.values[idx - 1], self.values[idx]
            inside = v0 + (v1 - v0) * (t - t0) / (t1 - t0)
        out = torch.where(t < self.steps[0], torch.full_like(t, self.before), inside)
        return torch.where(t > self.steps[-1], torch.full_like(t, self.after), out)
