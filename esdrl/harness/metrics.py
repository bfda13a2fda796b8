"""Summary statistics of recorded objective traces, mean ± std across seeds, and ``metrics.json`` as strict JSON.

An undefined value is ``null`` in the file with the reason beside it (``"why"``), never a bare ``NaN``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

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


def failed(status: torch.Tensor) -> torch.Tensor:
    """Per env (rows of ``status``, shape ``(envs, T)``): whether the plant reported a failure (a status other
    than 0 = OK: diverged, a non-finite action or state, a failed solve) at any step."""
    return (status.reshape(status.shape[0], -1) != 0).any(-1)


def mean_std(values: torch.Tensor, undefined_why: str | None = None) -> dict[str, Any]:
    """Mean and sample std over seeds, ignoring NaNs (``n`` counts the finite values). Undefined statistics are
    ``None`` with ``"why"``: ``undefined_why`` (default: none is finite) when no value is finite, and the std of a
    single value."""
    finite = values[torch.isfinite(values)].double()
    n = int(finite.numel())
    if n == 0:
        return {"mean": None, "std": None, "n": 0, "why": undefined_why or "no seed has a finite value"}
    if n == 1:
        return {"mean": float(finite[0]), "std": None, "n": 1, "why": "std: one finite value has no sample std"}
    return {"mean": float(finite.mean()), "std": float(finite.std(unbiased=True)), "n": n}


def _finite_or_none(value: Any, where: str, undefined: dict[str, str]) -> Any:
    if isinstance(value, dict):
        return {k: _finite_or_none(v, f"{where}.{k}" if where else str(k), undefined) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v, f"{where}[{i}]", undefined) for i, v in enumerate(value)]
    if isinstance(value, float) and not math.isfinite(value):
        undefined[where] = f"{value} is not a JSON number"
        return None
    return value


def strict_json(result: dict) -> dict:
    """``result`` with every non-finite float replaced by ``None``; each replacement listed with its reason under
    ``"undefined"`` (by dotted path)."""
    undefined: dict[str, str] = {}
    clean = _finite_or_none(result, "", undefined)
    if undefined:
        clean["undefined"] = {**clean.get("undefined", {}), **undefined}
    return clean


def write_metrics(path: str | Path, result: dict) -> dict:
    """Write ``result`` to ``path`` as strict JSON (``allow_nan=False``, see :func:`strict_json`); returns what
    was written."""
    clean = strict_json(result)
    Path(path).write_text(json.dumps(clean, indent=2, allow_nan=False))
    return clean
