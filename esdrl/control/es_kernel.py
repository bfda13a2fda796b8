"""One env's bounded-ES step (paper eqs. ES and uESopt), compiled with numba: the lean single-env path of
:class:`~esdrl.control.es.BoundedES` calls it once per step instead of a dozen numpy operations, each of which
costs more in call overhead than in arithmetic on 22 numbers (``scripts/bench_es.py``).

It computes what the batched torch path computes, with the same roundings (tested bit for bit):

    d_i   = f32(cos(ω_i n Δt mod 2π ± k y)) · √(α_i ω_i) · A      float32 products, as the batched path's
    θ_i'  = clip(θ_i + Δt · d_i)      parameter form: Δt rounded to float32 as torch's add does, and one rounding
                                      of the float64 sum of θ_i and the exact product Δt · d_i, as its fused add
    u_i   = clip(d_i)                 feedback form

numba's ``cos`` is the C library's; like numpy's it can differ from torch's by one ulp in float64, which the float32
rounding of d_i hides except with probability ~2⁻²⁹ per value (see :mod:`esdrl.control.es_backend`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_JIT = dict(cache=True, error_model="numpy", fastmath=False, nogil=True)


@nb.njit(**_JIT)
def es_step(
    theta, phases, row, shift, amplitudes, scale, dt, low, high, clip_theta, feedback, engaged, theta_out, out
) -> bool:
    """Write one env's output into ``out`` and, in the feedback form with ``clip_theta``, its θ into
    ``theta_out`` (float32 arrays of shape (1, n)); ``False`` if some θ_i is not finite (the outputs are then
    incomplete).

    ``theta``: θ(t), float32 of shape (1, n); ``phases[row]``: ω_i n Δt mod 2π; ``shift``: ±k·y; ``scale``: A(t)
    as float32 (1 for the paper's rule; 0 where the cost is not finite: no dither); ``dt``: Δt rounded to float32;
    ``clip_theta``: clip θ(t) to [low, high] first (a warm-started controller); ``feedback``: the feedback form
    (``out`` is the dither u), else the parameter form, where ``out`` is θ(t+1) if ``engaged``, else θ(t) (after
    ``clip_theta``)."""
    for i in range(theta.shape[1]):
        x = _clip(theta[0, i], low[i], high[i]) if clip_theta else theta[0, i]
        if not math.isfinite(x):
            return False
        if not (feedback or engaged):
            out[0, i] = x
            continue
        d = np.float32(0.0)  # a cost that is not finite: no dither (+0, as the batched path's where(ok, d, 0))
        if scale != 0:
            d = np.float32(math.cos(phases[row, i] + shift)) * amplitudes[i] * scale
        if feedback:
            out[0, i] = _clip(d, low[i], high[i])
            if clip_theta:
                theta_out[0, i] = x
        else:
            out[0, i] = _clip(x + np.float64(d) * dt, low[i], high[i])
    return True


@nb.njit(inline="always", **_JIT)
def _clip(x, low, high):
    """min(max(x, low), high), NaN kept (as ``torch.clamp``)."""
    if x < low:
        return low
    if x > high:
        return high
    return x
