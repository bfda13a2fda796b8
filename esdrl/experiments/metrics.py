"""Summary statistics of recorded objective traces, and mean ± std across seeds."""

from __future__ import annotations

import math

import torch


def tracking_metrics(v: torch.Tensor, dt: float, threshold: float) -> dict[str, torch.Tensor]:
    """Per env (rows of ``v``, shape ``(envs, T)``): mean V over the last half, the time to the first
    V > threshold (NaN if never), and the fraction of time with V > threshold."""
    above = v > threshold
    steps = v.shape[-1]
    first = torch.where(above.any(-1), above.float().argmax(-1).double() * dt + dt, torch.tensor(math.nan))
    return {
        "mean_v_last_half": v[..., steps // 2 :].double().mean(-1),
        "time_to_v_above": first,
        "fraction_v_above": above.double().mean(-1),
    }


def mean_std(values: torch.Tensor) -> dict[str, float | int]:
    """Mean and sample std over seeds, ignoring NaNs (``n`` counts the finite values)."""
    finite = values[torch.isfinite(values)].double()
    n = int(finite.numel())
    mean = float(finite.mean()) if n else math.nan
    std = float(finite.std(unbiased=True)) if n > 1 else (0.0 if n == 1 else math.nan)
    return {"mean": mean, "std": std, "n": n}
