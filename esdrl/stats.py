"""Means with 95 % confidence intervals over seeds or episodes (Student's t-interval: mean ± t₀.₉₇₅(n−1)·s/√n).

Undefined statistics are ``None`` with the reason under ``"why"`` (no finite value; one value has no interval),
so ``metrics.json`` stays strict JSON.
"""

from __future__ import annotations

import functools
import math
import statistics
from typing import Any, Iterable


@functools.lru_cache
def t_975(dof: int) -> float:
    """The 0.975 quantile of Student's t with ``dof`` degrees of freedom."""
    from scipy.stats import t

    return float(t.ppf(0.975, dof))


def mean_ci(values: Iterable[float]) -> tuple[int, float, float]:
    """(n finite values, mean, 95 % CI half-width); NaN where undefined (no value; one value for the CI)."""
    finite = [float(v) for v in values if math.isfinite(float(v))]
    n = len(finite)
    if n == 0:
        return 0, math.nan, math.nan
    mean = statistics.fmean(finite)
    if n == 1:
        return 1, mean, math.nan
    return n, mean, t_975(n - 1) * statistics.stdev(finite) / math.sqrt(n)


def paired_mean_ci(a: Iterable[float], b: Iterable[float]) -> tuple[int, float, float]:
    """:func:`mean_ci` of a_i − b_i, pair by pair (the same seeds or episodes), over the pairs where both are
    finite."""
    return mean_ci(float(x) - float(y) for x, y in zip(a, b))


def ci_summary(values: Iterable[float], undefined_why: str | None = None) -> dict[str, Any]:
    """``{"mean", "ci95" (half-width), "n"}`` over the finite values (a tensor works: it iterates as floats)."""
    n, mean, half = mean_ci(float(v) for v in values)
    if n == 0:
        return {"mean": None, "ci95": None, "n": 0, "why": undefined_why or "no finite value"}
    if n == 1:
        return {"mean": mean, "ci95": None, "n": 1, "why": "ci95: one finite value has no interval"}
    return {"mean": mean, "ci95": half, "n": n}
