"""Bounded extremum seeking as a batched TensorDictModule (paper, "Bounded Extremum Seeking").

Two forms share one dither, with ω_i = r_i·ω and distinct r_i (eq. uESopt):

* feedback form — the ES signal is the control input (the 1-D plant):
      u_i(t) = √(α ω_i) · cos(ω_i t + s·k·y)
* parameter form — the discrete ES of eq. (ES), for magnets and the robot:
      θ_i(t+1) = θ_i(t) + Δt · √(α ω_i) · cos(ω_i t Δt + s·k·y)

with s = +1 to minimise the cost y and s = −1 to maximise it (the paper's "− kV"). Because |cos| ≤ 1, every
update is bounded whatever the cost: |u_i| ≤ √(α ω_i) and |θ_i(t+1) − θ_i(t)| ≤ Δt·√(α ω_i). Clipping θ to
per-parameter bounds only shortens a step.

State lives in the tensordict — ``("es", "theta")``, ``("es", "step")`` (the dither clock, in control steps),
``("es", "engaged")`` — created on reset by the TensorDictPrimer that :meth:`BoundedES.primer_specs` describes,
so it survives collectors and partial resets. When ES becomes engaged (β goes to 0, or at the first step of an
always-ES controller), θ is warm-started from ``init_key`` (the RL action, or the plant's current setting). In the
feedback form the output is the dither itself and θ is only bookkept: there the warm start is the plant's state —
ES continues from wherever the RL left the plant (FetchPush: the end effector's position, which integrates the
displacement command).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.data import Binary, Unbounded

from esdrl import keys
from esdrl.control.es_adaptive import (
    adaptive_one,
    amplitude,
    f32_bounds,
    gain_factor,
    phase_turning_point,
    running_cost,
    running_step_one,
)
from esdrl.control.es_backend import NumpyIO, ScalarOps, TorchIO
from esdrl.errors import ConfigError
from esdrl.hparams import ESConfig

ES_STATE = keys.ES_THETA[:-1]  # the sub-tensordict that holds the ES state (every ES_* key)
ES_AMPLITUDE = ("es", "amplitude")  # the dither factor A(t) of the last step (amplitude schedules)
ES_COST_AVG = ("es", "cost_avg")  # the averaged cost c̄ that drives the adaptive amplitude
ES_COST_STATS = ("es", "cost_stats")  # [count, mean, mean |c − mean|] of the running cost normalisation
ES_COST_OK = ("es", "cost_ok")
_ONE32, _ZERO32 = np.float32(1.0), np.float32(0.0)  # A(t) of the paper's rule; of a step whose cost is not finite


class NonFiniteCostError(ValueError):
    """The ES cost is NaN or infinite; ES never lets it propagate silently."""


class NonFiniteStateError(ValueError):
    """θ — stored, tracked from the plant, or warm-started — is NaN or infinite; ES would step from it."""


def dither_ratios(n: int, spread: str = "linear", r_min: float = 1.0, r_max: float = 1.75) -> torch.Tensor:
    """Distinct frequency ratios r_i for ``n`` parameters (ω_i = r_i ω, eq. uESopt).

    ``"linear"`` spreads them evenly over [r_min, r_max], as public bounded-ES implementations do: with
    ~10 samples per period at ω_max the slowest dither is still ≥ 1/1.75 as fast, and distinct ratios
    keep the averaged cross terms cos(ω_i t)cos(ω_j t), i ≠ j, at zero. ``"sqrt"`` maps √(p_i) for the first
    ``n`` primes p_i affinely onto [r_min, r_max]: an uneven spread whose interior ratios are generically
    irrational (the end ones are r_min and r_max themselves, so r_n / r_1 = r_max / r_min).
    """
    if n < 1:
        raise ConfigError(owner="dither_ratios", field="n", value=n, allowed="≥ 1")
    if not (0 < r_min <= r_max):
        raise ValueError(f"dither_ratios: r_min={r_min!r}, r_max={r_max!r}; allowed: 0 < r_min ≤ r_max")
    if n == 1:
        return torch.tensor([r_min], dtype=torch.float64)
    if r_min == r_max:
        raise ValueError("dither_ratios: r_min == r_max gives equal frequencies; allowed: r_min < r_max for n > 1")
    if spread == "linear":
        return torch.linspace(r_min, r_max, n, dtype=torch.float64)
    if spread == "sqrt":
        roots = torch.tensor(_primes(n), dtype=torch.float64).sqrt()
        unit = (roots - roots[0]) / (roots[-1] - roots[0])
        return r_min + (r_max - r_min) * unit
    raise ConfigError(owner="dither_ratios", field="spread", value=spread, allowed="'linear', 'sqrt'")


def _primes(n: int) -> list[int]:
    found: list[int] = []
    candidate = 2
    while len(found) < n:
        if all(candidate % p for p in found if p * p <= candidate):
            found.append(candidate)
        candidate += 1
    return found


class BoundedES(TensorDictModuleBase):
    """Bounded ES over a batch of envs (shape ``(*batch, n_params)``).

    Reads ``cost_key`` (the plant's objective of the current state, shape ``(*batch, 1)``), ``beta`` (if
    present: ES is engaged where β = 0; absent means always engaged) and ``init_key`` (warm start of θ,
    parameter form; absent: θ starts at 0; the feedback form's output does not depend on θ — see the module
    docstring); writes ``action_es`` and its state under ``("es", ...)``. With ``track_key`` (parameter form),
    θ(t) is read from the plant's applied setting every step, so that a plant which overrides or rejects a
    setting (the LEBT keeps the last feasible one after a failed solve) is followed rather than left behind.

    The options of :mod:`esdrl.control.es_adaptive` (``amplitude``, ``cost_norm``) add their state under
    ``("es", ...)`` too; ``alpha_scale``, ``alpha_total`` and ``normalize`` only change the per-parameter
    amplitudes √(α_i ω_i) (α_i = α·alpha_scale[i], divided by n with ``alpha_total``; times the half-range
    (high − low)/2 with ``normalize``). A single env on the CPU takes a lean path
    (:meth:`_update_one`): the same update on numbers and numpy views (:mod:`esdrl.control.es_backend`).
    """

    def __init__(
        self,
        config: ESConfig,
        cost_key: NestedKey = keys.OBJECTIVE,
        init_key: NestedKey | None = None,
        out_key: NestedKey = keys.ACTION_ES,
        beta_key: NestedKey = keys.BETA,
        track_key: NestedKey | None = None,
    ):
        super().__init__()
        self.config = config
        _warn_phase_stall(config)
        self.cost_key, self.init_key, self.out_key, self.beta_key = cost_key, init_key, out_key, beta_key
        self.track_key = track_key
        self.state_keys = [keys.ES_THETA, keys.ES_STEP, keys.ES_ENGAGED] + list(self._option_specs())
        extra = [k for k in (init_key, track_key) if k is not None]
        self.in_keys = [cost_key] + self.state_keys + extra
        self.out_keys = [out_key] + self.state_keys
        n = int(config.n_params)
        ratios = (
            torch.tensor(list(config.ratios), dtype=torch.float64)
            if config.ratios is not None
            else dither_ratios(n, config.spread, config.r_min, config.r_max)
        )
        omegas = config.omega * ratios
        self.register_buffer("omegas", omegas)  # ω_i, float64 so the phase stays exact over long runs
        self.register_buffer("omega_dt", omegas * config.dt)
        self.register_buffer("low", _bound("low", config.low, n, -math.inf))
        self.register_buffer("high", _bound("high", config.high, n, math.inf))
        if (self.low > self.high).any():
            raise ValueError(f"BoundedES: low={config.low!r} > high={config.high!r}; allowed: low ≤ high")
        self.register_buffer("amplitudes", self._amplitudes(omegas))  # √(α_i ω_i), × half-range if normalize
        self.bounded = bool(torch.isfinite(self.low).any() or torch.isfinite(self.high).any())
        self.sign = -1.0 if config.maximize else 1.0
        self._numpy_constants()

    def _amplitudes(self, omegas: torch.Tensor) -> torch.Tensor:
        cfg = self.config
        if cfg.alpha_scale is None and not cfg.normalize and not cfg.alpha_total:
            return torch.sqrt(cfg.alpha * omegas).float()  # the paper's rule, bit for bit
        alphas = cfg.alpha * torch.as_tensor(
            [1.0] * len(omegas) if cfg.alpha_scale is None else list(cfg.alpha_scale), dtype=torch.float64
        )
        if cfg.alpha_total:
            alphas = alphas / len(omegas)
        amplitudes = torch.sqrt(alphas * omegas)
        if cfg.normalize:
            half = (self.high.double() - self.low.double()) / 2
            if not bool(torch.isfinite(half).all()):
                raise ValueError(
                    f"BoundedES: normalize=True with low={cfg.low!r}, high={cfg.high!r} is invalid; "
                    "allowed: finite low and high for every parameter"
                )
            amplitudes = amplitudes * half
        return amplitudes.float()

    def _numpy_constants(self) -> None:
        """The lean path's constants (the buffers depend on the config only), as numpy arrays of shape (n,)."""
        self._np = {name: getattr(self, name).cpu().numpy() for name in ("omega_dt", "amplitudes", "low", "high")}
        self._phase_table = (0, np.empty((0, len(self._np["low"]))))  # (first clock, rows): see _clock_phases
        self._np_ok = (
            self.omega_dt.device.type == "cpu"
            and self.omega_dt.dtype == torch.float64
            and all(getattr(self, name).dtype == torch.float32 for name in ("amplitudes", "low", "high"))
        )
        self._io = NumpyIO()
        self._amp_bounds = f32_bounds(self.config)
        self._dt32 = float(np.float32(self.config.dt))  # Δt as torch's float32 add(alpha=Δt) rounds it
        self._kernel = None  # es_kernel.es_step, imported at the first lean step (numba loads where used)

    def _apply(self, fn, *args, **kwargs):
        out = super()._apply(fn, *args, **kwargs)
        self._numpy_constants()
        return out

    @property
    def max_step(self) -> torch.Tensor:
        """The guaranteed bound on one update: A_max·√(α_i ω_i) (feedback) or Δt·A_max·√(α_i ω_i) (parameter
        form), A_max = amp_max with an amplitude schedule, else 1."""
        scale = self.config.dt if self.config.form == "parameter" else 1.0
        if self.config.amplitude != "constant":
            scale *= self.config.amp_max
        return self.amplitudes * scale

    def _option_specs(self) -> dict:
        cfg, specs = self.config, {}
        if cfg.amplitude != "constant":
            specs[ES_AMPLITUDE] = Unbounded(shape=(1,), dtype=torch.float32)
        if cfg.amplitude == "adaptive":
            specs[ES_COST_AVG] = Unbounded(shape=(1,), dtype=torch.float64)
        if cfg.cost_norm == "running":
            specs[ES_COST_STATS] = Unbounded(shape=(3,), dtype=torch.float64)
        return specs

    def primer_specs(self) -> dict:
        """Unbatched specs of the ES state, for a ``TensorDictPrimer`` on the env."""
        n = int(self.config.n_params)
        return {
            keys.ES_THETA: Unbounded(shape=(n,), dtype=torch.float32),
            keys.ES_STEP: Unbounded(shape=(1,), dtype=torch.int64),
            keys.ES_ENGAGED: Binary(n=1, shape=(1,), dtype=torch.bool),
            **self._option_specs(),
        }

    def _lean(self, tensordict: TensorDictBase) -> bool:
        """A single env on the CPU, in a plain TensorDict: the numpy path."""
        if type(tensordict) is not TensorDict or tensordict.batch_size.numel() != 1 or not self._np_ok:
            return False
        device = tensordict.device
        return device is None or device.type == "cpu"

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self._lean(tensordict):
            return self._update_one(tensordict)
        return self._update(tensordict, TorchIO, self._buffers)

    def _update_one(self, td: TensorDict) -> TensorDict:
        """:meth:`_update` for a single CPU env, with the same float bits (tested): the per-env values (cost,
        clock, engagement, amplitude, cost statistics) as numbers (:class:`ScalarOps`, and the Python-float forms
        ``running_step_one``/``adaptive_one`` of the option formulas), the n parameters in one call of a compiled
        kernel (:func:`esdrl.control.es_kernel.es_step`: the clip of a warm start, the finiteness check, the dither
        and the step), tensordict leaves through :class:`NumpyIO` — a few µs of dispatch per torch operation and
        per validated get/set are what a batch of one pays otherwise, ~0.5 µs per numpy operation, and ~1 µs per
        tensor created, so each output is one tensor (out and θ share theirs, as in :meth:`_update`), and a flag
        leaf that keeps its value (engaged, cost_ok) is left as it is. A θ of another dtype than the primer's
        float32 takes :meth:`_update`."""
        cfg, io = self.config, self._io
        state = io.leaf(td, ES_STATE)  # the sub-tensordict of every ES_* key
        if state is None:
            td.get(keys.ES_STEP)  # the public get raises its KeyError
        theta = theta_in = io.state_get(td, state, keys.ES_THETA)
        if theta.dtype != np.float32:  # not the primer's θ: torch's float64 add(alpha=Δt) rounds its own way
            return self._update(td, TorchIO, self._buffers)
        step_view = io.state_get(td, state, keys.ES_STEP)
        shape = step_view.shape
        cell = (0,) * len(shape)
        cost = io.leaf(td, self.cost_key)
        if cost is None:
            cost = td.get(self.cost_key)  # the public get raises its KeyError
        if cost.shape != shape:
            self._check_cost_shape(cost.shape, shape)
        step, raw = step_view.item(), float(cost.item())
        ok = math.isfinite(raw)
        if not ok:
            if cfg.on_nonfinite == "raise":
                raise self._nonfinite_cost([0])
            raw = 0.0
        y, stats = raw, None
        if cfg.cost_norm == "running":
            old = io.state_get(td, state, ES_COST_STATS)
            y, *new = running_step_one(raw, *(old.tolist()[0] if old.ndim == 2 else old.tolist()), cfg)  # doubles
            if ok:  # a cost that is not finite keeps the statistics, and their leaf
                stats = np.asarray(new, dtype=np.float64).reshape(old.shape)
        elif cfg.cost_offset != 0.0 or cfg.cost_scale != 1.0:
            y = (raw - cfg.cost_offset) / cfg.cost_scale

        beta = io.leaf(td, self.beta_key)
        engaged = (None if self.init_key is None else True) if beta is None else beta.item() < 0.5
        just = None
        if engaged is not None and (self.init_key is not None or cfg.amplitude != "constant"):
            just = engaged and not io.state_get(td, state, keys.ES_ENGAGED)[cell]
        if cfg.amplitude != "constant":
            amp_prev = io.state_get(td, state, ES_AMPLITUDE)[cell]  # numpy float32: it rounds as the batched path
            fresh = amp_prev == 0 or bool(just)
            if cfg.amplitude == "adaptive":
                avg_prev = io.state_get(td, state, ES_COST_AVG).item()
                amp, avg = adaptive_one(raw, amp_prev, avg_prev, fresh, cfg, ok, self._amp_bounds)
            else:  # decay: float32, as the batched path's A (its floor amp_min comes back a Python float)
                amp, avg = amplitude(ScalarOps, raw, amp_prev, None, fresh, cfg, ok)
                amp = np.float32(amp)
            if cfg.amp_gain:  # the gain schedule: k·A^p
                y = y * gain_factor(float(amp), cfg)

        if self.track_key is not None:
            theta = io.get(td, self.track_key).astype(np.float32, copy=False)
        if self.init_key is not None and just:
            theta = io.get(td, self.init_key).astype(np.float32)
        # eq. ES / uESopt: √(α ω_i) cos(ω_i t Δt ± k y), the phase reduced mod 2π in float64
        phases, row = self._clock_phases(step)
        scale = (amp if cfg.amplitude != "constant" else _ONE32) if ok else _ZERO32
        feedback, clip_theta = cfg.form == "feedback", self.init_key is not None
        out = np.empty(theta.shape, np.float32)
        kept = np.empty(theta.shape, np.float32) if feedback and clip_theta else out  # θ(t+1) (feedback: θ(t))
        rows = (theta, kept, out) if theta.ndim == 2 else [a.reshape(1, -1) for a in (theta, kept, out)]  # (1, n)
        kernel, flat = self._kernel or self._import_kernel(), self._np
        if not kernel(
            rows[0],
            phases,
            row,
            self.sign * cfg.k * y,
            flat["amplitudes"],
            scale,
            self._dt32,
            flat["low"],
            flat["high"],
            clip_theta,
            feedback,
            engaged is not False,
            rows[1],
            rows[2],
        ):
            self._raise_nonfinite_theta(io, td, None if just is None else np.full(shape, just))
        if not feedback or clip_theta:
            theta = kept
        out_tensor = io.set(td, self.out_key, out)
        if theta is out:
            io.state_set(state, keys.ES_THETA, theta, out_tensor)
        elif theta is not theta_in:
            io.state_set(state, keys.ES_THETA, theta)
        io.state_scalar(state, keys.ES_STEP, shape, cell, np.int64, step + 1)
        io.state_flag(state, keys.ES_ENGAGED, shape, cell, engaged is not False)
        if cfg.on_nonfinite == "hold":
            io.state_flag(state, ES_COST_OK, shape, cell, ok)
        if cfg.amplitude != "constant":
            io.state_scalar(state, ES_AMPLITUDE, shape, cell, np.float32, amp)
            if avg is not None:
                io.state_scalar(state, ES_COST_AVG, shape, cell, np.float64, avg)
        if stats is not None:
            io.state_set(state, ES_COST_STATS, stats)
        return td

    def _import_kernel(self):
        from esdrl.control.es_kernel import es_step

        self._kernel = es_step
        return es_step

    def _clock_phases(self, step: int) -> tuple[np.ndarray, int]:
        """A table of ω_i·n·Δt mod 2π in float64 and the row of the clock n = ``step`` in it: the table holds the
        64 clocks from the first one asked for — the same float64 operations per element, and one call's numpy
        dispatch for 64 calls."""
        start, table = self._phase_table
        index = step - start
        if not 0 <= index < len(table):
            clocks = np.arange(step, step + 64, dtype=np.int64)[:, None]
            start, table, index = step, np.remainder(clocks * self._np["omega_dt"], 2 * math.pi), 0
            self._phase_table = (start, table)
        return table, index

    def _update(self, td: TensorDictBase, io, const: dict) -> TensorDictBase:
        cfg, ops = self.config, io.ops
        step = io.get(td, keys.ES_STEP)
        raw, ok = self._cost(ops, io.get(td, self.cost_key), step.shape)
        y, stats = raw, None
        if cfg.cost_norm == "running":
            y, stats = running_cost(ops, raw, io.get(td, ES_COST_STATS), cfg, ok)
        elif cfg.cost_offset != 0.0 or cfg.cost_scale != 1.0:
            y = (raw - cfg.cost_offset) / cfg.cost_scale
        # phase_i = ω_i·n·Δt ± k·y, reduced mod 2π in float64 so long runs keep an exact dither
        engaged = self._engaged(io, td, step)
        just_engaged = None
        if engaged is not None and (self.init_key is not None or cfg.amplitude != "constant"):
            just_engaged = engaged & ~io.get(td, keys.ES_ENGAGED)
        if cfg.amplitude != "constant":
            amp_prev = io.get(td, ES_AMPLITUDE)
            fresh = amp_prev == 0 if just_engaged is None else (amp_prev == 0) | just_engaged
            avg_prev = io.get(td, ES_COST_AVG) if cfg.amplitude == "adaptive" else None
            amp, avg = amplitude(ops, raw, amp_prev, avg_prev, fresh, cfg, ok)
            if cfg.amp_gain:  # the gain schedule: k·A^p
                y = y * gain_factor(ops.f64(amp), cfg)
        clock = step.reshape(-1)[:1] if ops.uniform(step) else step  # every env at the same n: one row of phases
        phase = ops.axpy(ops.remainder(clock * const["omega_dt"], 2 * math.pi), y, self.sign * cfg.k)
        dither = ops.f32(ops.cos(phase)) * const["amplitudes"]  # √(α ω_i) cos(ω_i t Δt ± k y)
        if ok is not None:
            dither = ops.where(ok, dither, 0.0)
        if cfg.amplitude != "constant":
            dither = dither * amp

        theta = io.get(td, keys.ES_THETA)
        if self.track_key is not None:  # θ(t) is the setting in force, whatever the plant did with θ's last value
            theta = ops.like(io.get(td, self.track_key), theta)
        if self.init_key is not None:
            theta = ops.where(just_engaged, ops.like(io.get(td, self.init_key), theta), theta)
            theta = self._clip(ops, const, theta)
        if not ops.all_finite(theta):
            self._raise_nonfinite_theta(io, td, just_engaged)

        if cfg.form == "feedback":
            out = self._clip(ops, const, dither)
        else:
            stepped = self._clip(ops, const, ops.axpy(theta, dither, cfg.dt))
            theta = stepped if engaged is None else ops.where(engaged, stepped, theta)
            out = theta
        io.set(td, self.out_key, out)
        io.set(td, keys.ES_THETA, theta)
        io.set(td, keys.ES_STEP, step + 1)
        io.set(td, keys.ES_ENGAGED, ops.true_like(step) if engaged is None else engaged)
        if cfg.on_nonfinite == "hold":
            io.set(td, ES_COST_OK, ops.true_like(step) if ok is None else ok)
        if cfg.amplitude != "constant":
            io.set(td, ES_AMPLITUDE, amp)
            if avg is not None:
                io.set(td, ES_COST_AVG, avg)
        if stats is not None:
            io.set(td, ES_COST_STATS, stats)
        return td

    def _cost(self, ops, cost, shape) -> tuple:
        """The cost as float64 and, only if some cost is not finite, the per-env finite mask (those costs → 0)."""
        self._check_cost_shape(cost.shape, shape)
        cost = ops.f64(cost)
        finite = ops.isfinite(cost)
        if ops.all(finite):
            return cost, None
        if self.config.on_nonfinite == "raise":
            raise self._nonfinite_cost(ops.where_all(~finite))
        return ops.where(finite, cost, 0.0), finite

    def _check_cost_shape(self, cost_shape, shape) -> None:
        if tuple(cost_shape) != tuple(shape):
            raise ValueError(
                f"BoundedES: cost {self.cost_key!r} of shape {tuple(cost_shape)} is invalid; allowed: "
                f"{tuple(shape)} (the batch shape, then 1)"
            )

    def _nonfinite_cost(self, bad: list[int]) -> NonFiniteCostError:
        return NonFiniteCostError(
            f"BoundedES: cost {self.cost_key!r} is not finite for envs {bad[:10]}"
            f"{' …' if len(bad) > 10 else ''}; fix the plant or set on_nonfinite='hold'"
        )

    def _raise_nonfinite_theta(self, io, td, just_engaged) -> None:
        """Name where a non-finite θ came from: the warm start, the tracked setting, or the stored θ."""
        ops = io.ops
        source = self.track_key if self.track_key is not None else keys.ES_THETA
        bad = ~ops.row_all(ops.isfinite(io.get(td, source)))
        if self.init_key is not None:
            warm = ~ops.row_all(ops.isfinite(io.get(td, self.init_key))) & just_engaged
            if ops.all(~warm):
                bad = bad & ~just_engaged  # those envs start from the warm start instead
            else:
                source, bad = self.init_key, warm
        envs = ops.where_all(bad)
        raise NonFiniteStateError(
            f"BoundedES: {source!r} is not finite for envs {envs[:10]}{' …' if len(envs) > 10 else ''}; "
            "allowed: finite values (ES steps θ from it)"
        )

    def _clip(self, ops, const: dict, value):
        return ops.clip(value, const["low"], const["high"]) if self.bounded else value

    def _engaged(self, io, td, step):
        """Where ES drives the plant (β = 0); ``None`` means everywhere (no supervisor in the chain)."""
        beta = io.opt(td, self.beta_key)
        if beta is None:
            return None if self.init_key is None else io.ops.true_like(step)
        return beta.reshape(step.shape) < 0.5


STALL_RATE = 0.5  # amp_rate above which A follows the cost within a dither period (the quality benchmark's
# problem: 0.5 no longer stalls; scripts/es_gain_schedule.py prints it)


def _warn_phase_stall(config: ESConfig) -> None:
    """Warn where the gain schedule's phase stops rising before the target (:func:`phase_turning_point`)."""
    if config.amp_rate <= STALL_RATE:
        return
    stall = phase_turning_point(config)
    if stall is not None:
        warnings.warn(
            f"BoundedES: with amp_gain={config.amp_gain} and amp_rate={config.amp_rate} the phase k·y·A^p stops "
            f"rising toward amp_target={config.amp_target} at cost ≈ {stall:.3g}, where ES can settle instead; "
            f"set cost_offset={config.amp_target} (y measured from the target), amp_rate ≤ {STALL_RATE}, or amp_gain=0",
            RuntimeWarning,
            stacklevel=3,
        )


def _bound(name: str, value, n: int, default: float) -> torch.Tensor:
    if value is None:
        return torch.full((n,), default, dtype=torch.float32)
    tensor = torch.as_tensor(value, dtype=torch.float32)
    if tensor.ndim == 0:
        return tensor.expand(n).clone()
    if tensor.shape != (n,):
        raise ValueError(
            f"BoundedES: {name} of shape {tuple(tensor.shape)} is invalid; allowed: a scalar or ({n},) (n_params={n})"
        )
    return tensor
