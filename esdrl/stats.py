"""Means with 95 % confidence intervals over seeds or episodes (Student's t-interval: mean ± t₀.₉₇₅(n−1)·s/√n).

Undefined statistics are ``None`` with the reason under ``"why"`` (no finite value; one value has no interval),
so ``metrics.json`` stays strict JSON.
"""

from __future__ import annotations

import functools
import math
import statistics
from collections.abc import Iterable
from typing import Any


@functools.lru_cache
def t_975(dof: int) -> float:
    """The 0.975 quantile of Student's t with ``dof`` degrees of freedom (``scipy.special.stdtrit``: the function
    ``scipy.stats.t.ppf`` evaluates, equal to it bit for bit, without importing ``scipy.stats``)."""
    from scipy.special import stdtrit

    return float(stdtrit(dof, 0.975))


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


def format_interval(mean: float | None, half: float | None = None, unit: str = "", signed: bool = False) -> str:
    """``mean ± half`` rounded to the digits the interval supports, for every table (report, README, aggregate).

    The half-width keeps two significant digits if its first is 1 or 2, else one; the mean is rounded to the same
    decimal place, but to no more than three significant digits of its own — a half-width below that last digit
    is shown as ``< 0.001`` (e.g. ``0.999 ± < 0.001``, not ``0.999 ± 1.17e-11``). Where the larger of |mean| and
    the half-width is below 1e-3 or from 1e5, both share an exponent, ``(2.6 ± 0.5)e-41``. No interval (``half`` None
    or NaN): three
    significant digits. No mean: ``—``. ``signed``: the mean's sign always shown (a paired difference)."""
    if mean is None or not math.isfinite(mean):
        return "—"
    has_half = half is not None and math.isfinite(half)
    size = max(abs(mean), half if has_half else 0.0)  # a difference near 0 with a wide interval stays fixed-point
    if size != 0 and not 1e-3 <= size < 1e5:
        exponent = math.floor(math.log10(size))
        scale = 10.0**exponent
        inner = format_interval(mean / scale, half / scale if has_half else None, signed=signed)
        return (f"({inner})e{exponent}" if has_half else f"{inner}e{exponent}") + unit
    sign = "+" if signed else ""
    if not has_half:
        return f"{mean:{sign}.3g}{unit}"
    own = 2 - math.floor(math.log10(abs(mean))) if mean != 0 else 3  # three significant digits of the mean
    if half > 0:
        lead = half / 10.0 ** math.floor(math.log10(half))
        decimals = (1 if lead < 3 else 0) - math.floor(math.log10(half))
    else:
        decimals = own + 1
    decimals = max(0, min(decimals, max(own, 0)))
    step = 10.0**-decimals
    shown = f"< {step:.{decimals}f}" if round(half, decimals) < step else f"{half:.{decimals}f}"
    return f"{mean:{sign}.{decimals}f} ± {shown}{unit}"
