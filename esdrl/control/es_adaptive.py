"""Options of bounded ES beyond the paper's rule: a running cost normalisation and a dither-amplitude schedule.

Both act only on *how much* of the bounded dither is applied and on the phase it is given, never on its form:
with a factor A(t) ∈ [amp_min, amp_max] the parameter-form update (paper eq. ES) becomes

    θ_i(t+1) = θ_i(t) + Δt · A(t) · √(α_i ω_i) · cos(ω_i t Δt + s·k·y(t))

so |θ_i(t+1) − θ_i(t)| ≤ Δt · amp_max · √(α_i ω_i) whatever the cost — the paper's bound, scaled by amp_max.

* Running cost normalisation: y = (c − m)/max(s, scale_min), with m and s the running mean and mean absolute
  deviation of the cost c (a plain average over the first 1/rate samples, then an exponential one at ``rate``).
  The phase swing k·y then counts in typical deviations of the cost, so one k serves plants whose costs differ
  by orders of magnitude (the LEBT reward, −(d1 + d2), exp(−x²)). Only a slowly moving offset is removed, which
  shifts the dither's phase slowly and leaves its averaged gradient step unchanged.
* Adaptive amplitude (as cernml-extremum-seeking's ``AdaptiveAmplitude``): A = amp_min + (amp_max − amp_min) ·
  σ(sensitivity · (|c̄ − target| − midpoint)), large far from the target cost and small near it, where c̄ is the
  cost averaged at ``amp_rate`` (1: the measured cost) so that noise does not shake the amplitude.
* Geometric decay: A(t) = max(amp_min, amp_max · decay^n), n counted from the start or the last engagement.
* Gain schedule (``amp_gain`` p > 0, with either schedule): the phase gain k becomes k·A(t)^p. Averaged, the
  update climbs at a rate ∝ k·A² and the measurement noise σ makes θ wander about the optimum with a variance
  ∝ k·σ² that does not depend on the dither amplitude; a gain that falls with A near the target keeps the fast
  climb far from it and shrinks the wander near it. The phase does not enter the bound, so the bound holds.
  With an adaptive A that follows the measured cost (``amp_rate`` near 1) the phase k·y·A(c)^p is a function
  of the cost that can stop rising before the target; ES then settles there (:func:`phase_turning_point`;
  BoundedES warns). Measuring y from the target (``cost_offset`` = ``amp_target``) keeps it rising.

Every function takes an ops backend (:mod:`esdrl.control.es_backend`) and works on batched arrays of shape
``(*batch, 1)`` or, with ``ScalarOps``, on one env's numbers; the state it returns lives in the tensordict, so a run
resumes exactly.
"""

from __future__ import annotations

import math

import numpy as np

from esdrl.hparams import ESConfig


def stats_cap(rate: float) -> float:
    """Samples after which the running average becomes an exponential one (the count saturates there)."""
    return float(math.ceil(1.0 / rate))


def running_step(ops, cost, count, mean, dev, cfg: ESConfig):
    """One update of the running statistics: the normalised cost y and the new count, mean and mean |c − mean|
    (arrays of one column, or one env's numbers with :class:`~esdrl.control.es_backend.ScalarOps`)."""
    rate = ops.clamp_min(1.0 / (count + 1.0), cfg.cost_rate)
    mean = mean + rate * (cost - mean)
    dev = dev + rate * (ops.abs(cost - mean) - dev)
    count = ops.clamp_max(count + 1.0, stats_cap(cfg.cost_rate))
    return (cost - mean) / ops.clamp_min(dev, cfg.cost_scale_min), count, mean, dev


def running_cost(ops, cost, stats, cfg: ESConfig, ok=None):
    """Normalised cost y and the new running statistics ``[count, mean, mean |c − mean|]`` (shape ``(*batch, 3)``).

    The first sample gives y = 0 (its own mean). Envs whose cost is not finite (``ok`` False) keep their
    statistics.
    """
    y, *new = running_step(ops, cost, stats[..., 0:1], stats[..., 1:2], stats[..., 2:3], cfg)
    new = ops.cat(new)
    if ok is not None:
        new = ops.where(ok, new, stats)
    return y, new


def amplitude(ops, cost, amp, avg, fresh, cfg: ESConfig, ok=None):
    """The dither factor A(t) (float32, ``(*batch, 1)``) and the new averaged cost c̄ (``None`` for "decay").

    ``amp``/``avg`` are last step's A and c̄; ``fresh`` marks envs starting anew (their state is the primer's
    zero, or ES just engaged): decay restarts from amp_max, the average from the cost itself.
    """
    if cfg.amplitude == "decay":
        new = ops.where(fresh, cfg.amp_max, ops.clamp_min(amp * cfg.amp_decay, cfg.amp_min))
        return (new if ok is None else ops.where(ok, new, amp)), None
    avg_new = ops.where(fresh, cost, avg + cfg.amp_rate * (cost - avg))
    error = ops.abs(avg_new - cfg.amp_target)
    span = cfg.amp_max - cfg.amp_min
    new = ops.f32(cfg.amp_min + span / (1.0 + ops.exp(-cfg.amp_sensitivity * (error - cfg.amp_midpoint))))
    new = ops.clip(new, cfg.amp_min, cfg.amp_max)  # σ rounds to exactly 0 or 1 at the extremes; float32 may not
    if ok is not None:
        new, avg_new = ops.where(ok, new, amp), ops.where(ok, avg_new, avg)
    return new, avg_new


def gain_factor(amp, cfg: ESConfig):
    """A^p, the factor on the phase gain k (``amp_gain`` p ∈ {½, 1}; A a Python float or a float64 tensor): √A
    through ``sqrt``, which is correctly rounded on every backend (a general power is not: torch's vectorised
    ``pow`` and the C library's differ in the last bit), so both update paths give the same bits."""
    if cfg.amp_gain == 1:
        return amp
    return math.sqrt(amp) if isinstance(amp, float) else amp.sqrt()


def phase_turning_point(cfg: ESConfig) -> float | None:
    """The cost at which the scheduled phase stops rising toward ``amp_target``, or ``None`` where it rises all
    the way (or there is no schedule that depends on the cost).

    With the amplitude driven by the cost (``amplitude: adaptive``) and a gain schedule (``amp_gain`` p > 0), the
    phase is k·y·A(c)^p, y = (c − cost_offset)/cost_scale. Where A follows the cost within a dither period
    (``amp_rate`` near 1) ES climbs that function of c rather than c itself, and its slope

        d/dc [y·A(c)^p] ∝ A(c) + p·(c − cost_offset)·dA/dc

    can fall to 0 before the target where A falls steeply towards it: ES then settles at that cost. Computed for
    A a function of the cost itself (c̄ = c), on the side of the target the cost comes from (below it when
    maximising). With ``cost_offset`` = ``amp_target`` the slope stays positive ((c − cost_offset)·dA/dc ≥ 0 on
    that side), whatever the amplitude range."""
    if cfg.amplitude != "adaptive" or not cfg.amp_gain or cfg.cost_norm != "fixed":
        return None
    side = -1.0 if cfg.maximize else 1.0  # c = target + side·e, e = |c − target|
    error = np.linspace(0.0, max(cfg.amp_midpoint, 0.0) + 40.0 / cfg.amp_sensitivity, 20001)
    sig = 0.5 * (1.0 + np.tanh(0.5 * cfg.amp_sensitivity * (error - cfg.amp_midpoint)))  # σ, without overflow
    span = cfg.amp_max - cfg.amp_min
    amp, slope_of_amp = cfg.amp_min + span * sig, span * cfg.amp_sensitivity * sig * (1.0 - sig)  # A, dA/de
    cost = cfg.amp_target + side * error
    slope = amp + cfg.amp_gain * (cost - cfg.cost_offset) * side * slope_of_amp
    stalled = np.flatnonzero(slope <= 0.0)
    return None if stalled.size == 0 else float(cost[stalled[-1]])


def running_step_one(cost: float, count: float, mean: float, dev: float, cfg: ESConfig) -> tuple:
    """:func:`running_step` for one env's Python floats (IEEE doubles, so the same bits), without the ops
    dispatch: the lean single-env path of :class:`~esdrl.control.es.BoundedES`."""
    rate = 1.0 / (count + 1.0)
    if cfg.cost_rate > rate:  # max(rate, cost_rate), as the builtin picks
        rate = cfg.cost_rate
    mean = mean + rate * (cost - mean)
    dev = dev + rate * (abs(cost - mean) - dev)
    count = min(count + 1.0, stats_cap(cfg.cost_rate))
    scale = cfg.cost_scale_min if cfg.cost_scale_min > dev else dev
    return (cost - mean) / scale, count, mean, dev


def adaptive_one(cost: float, amp, avg: float, fresh: bool, cfg: ESConfig, ok: bool, bounds: tuple | None = None):
    """The adaptive branch of :func:`amplitude` for one env (``amp`` a numpy float32, the others Python floats):
    the same float64 operations on Python floats, the one float32 rounding, and the clip to [amp_min, amp_max]
    by comparisons with their float32 values (a float32 lies below amp_min exactly when it lies below amp_min's
    float32 value, or equals it) — the same bits as :func:`amplitude` with ``ScalarOps``. ``bounds`` is
    :func:`f32_bounds` of ``cfg``, computed once by the caller."""
    if not ok:
        return amp, avg
    avg_new = cost if fresh else avg + cfg.amp_rate * (cost - avg)
    error = abs(avg_new - cfg.amp_target)
    span = cfg.amp_max - cfg.amp_min
    new = np.float32(cfg.amp_min + span / (1.0 + math.exp(-cfg.amp_sensitivity * (error - cfg.amp_midpoint))))
    low, high, low_value, high_value = f32_bounds(cfg) if bounds is None else bounds
    value = float(new)
    if value < low_value:
        return low, avg_new
    if value > high_value:
        return high, avg_new
    return new, avg_new


def f32_bounds(cfg: ESConfig) -> tuple:
    """amp_min and amp_max as numpy float32, and the Python floats of those values."""
    low, high = np.float32(cfg.amp_min), np.float32(cfg.amp_max)
    return low, high, float(low), float(high)
