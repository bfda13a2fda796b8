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

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.data import Binary, Unbounded

from esdrl import keys
from esdrl.hparams import ESConfig


class NonFiniteCostError(ValueError):
    """The ES cost is NaN or infinite; ES never lets it propagate silently."""


def dither_ratios(n: int, spread: str = "linear", r_min: float = 1.0, r_max: float = 1.75) -> torch.Tensor:
    """Distinct frequency ratios r_i for ``n`` parameters (ω_i = r_i ω, eq. uESopt).

    ``"linear"`` spreads them evenly over [r_min, r_max], as public bounded-ES implementations do: with
    ~10 samples per period at ω_max the slowest dither is still ≥ 1/1.75 as fast, and distinct ratios
    keep the averaged cross terms cos(ω_i t)cos(ω_j t), i ≠ j, at zero. ``"sqrt"`` maps √(p_i) for the first
    ``n`` primes p_i affinely onto [r_min, r_max]: an uneven spread whose interior ratios are generically
    irrational (the end ones are r_min and r_max themselves, so r_n / r_1 = r_max / r_min).
    """
    if n < 1:
        raise ValueError(f"dither_ratios: n={n!r} is invalid; allowed: ≥ 1")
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
    raise ValueError(f"dither_ratios: spread={spread!r} is invalid; allowed: 'linear', 'sqrt'")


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

    Reads ``cost_key`` (the plant's objective of the current state), ``beta`` (if present: ES is engaged where
    β = 0; absent means always engaged) and ``init_key`` (warm start of θ, parameter form; absent: θ starts at 0;
    the feedback form's output does not depend on θ — see the module docstring); writes
    ``action_es`` and its state under ``("es", ...)``. With ``track_key`` (parameter form), θ(t) is read from the
    plant's applied setting every step, so that a plant which overrides or rejects a setting (the LEBT keeps
    the last feasible one after a failed solve) is followed rather than left behind.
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
        self.cost_key, self.init_key, self.out_key, self.beta_key = cost_key, init_key, out_key, beta_key
        self.track_key = track_key
        extra = [k for k in (init_key, track_key) if k is not None]
        self.in_keys = [cost_key, keys.ES_THETA, keys.ES_STEP, keys.ES_ENGAGED] + extra
        self.out_keys = [out_key, keys.ES_THETA, keys.ES_STEP, keys.ES_ENGAGED]
        n = int(config.n_params)
        ratios = (
            torch.tensor(list(config.ratios), dtype=torch.float64)
            if config.ratios is not None
            else dither_ratios(n, config.spread, config.r_min, config.r_max)
        )
        omegas = config.omega * ratios
        self.register_buffer("omegas", omegas)  # ω_i, float64 so the phase stays exact over long runs
        self.register_buffer("omega_dt", omegas * config.dt)
        self.register_buffer("amplitudes", torch.sqrt(config.alpha * omegas).float())  # √(α ω_i)
        self.register_buffer("low", _bound("low", config.low, n, -math.inf))
        self.register_buffer("high", _bound("high", config.high, n, math.inf))
        if (self.low > self.high).any():
            raise ValueError(f"BoundedES: low={config.low!r} > high={config.high!r}; allowed: low ≤ high")
        self.bounded = bool(torch.isfinite(self.low).any() or torch.isfinite(self.high).any())
        self.sign = -1.0 if config.maximize else 1.0

    @property
    def max_step(self) -> torch.Tensor:
        """The guaranteed bound on one update: √(α ω_i) (feedback) or Δt·√(α ω_i) (parameter form)."""
        scale = self.config.dt if self.config.form == "parameter" else 1.0
        return self.amplitudes * scale

    def primer_specs(self) -> dict:
        """Unbatched specs of the ES state, for a ``TensorDictPrimer`` on the env."""
        n = int(self.config.n_params)
        return {
            keys.ES_THETA: Unbounded(shape=(n,), dtype=torch.float32),
            keys.ES_STEP: Unbounded(shape=(1,), dtype=torch.int64),
            keys.ES_ENGAGED: Binary(n=1, shape=(1,), dtype=torch.bool),
        }

    def _cost(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The normalised cost y (float64) and, only if some cost is not finite, the per-env finite mask."""
        cost = tensordict.get(self.cost_key).double()
        if bool(torch.isfinite(cost).all()):
            ok = None
        else:
            ok = torch.isfinite(cost).all(dim=-1, keepdim=True)
            if self.config.on_nonfinite == "raise":
                bad = (~ok).reshape(-1).nonzero().reshape(-1).tolist()
                raise NonFiniteCostError(
                    f"BoundedES: cost {self.cost_key!r} is not finite for envs {bad[:10]}"
                    f"{' …' if len(bad) > 10 else ''}; fix the plant or set on_nonfinite='hold'"
                )
            cost = torch.where(ok, cost, torch.zeros_like(cost))
        if self.config.cost_offset != 0.0 or self.config.cost_scale != 1.0:
            cost = (cost - self.config.cost_offset) / self.config.cost_scale
        return cost, ok

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        cfg = self.config
        y, ok = self._cost(tensordict)
        step = tensordict.get(keys.ES_STEP)
        # phase_i = ω_i·n·Δt ± k·y, reduced mod 2π in float64 so long runs keep an exact dither
        phase = torch.remainder(step * self.omega_dt, 2 * math.pi).add_(y, alpha=self.sign * cfg.k)
        dither = torch.cos(phase).float().mul_(self.amplitudes)  # √(α ω_i) cos(ω_i t Δt ± k y)
        if ok is not None:
            dither = torch.where(ok, dither, torch.zeros_like(dither))

        engaged = self._engaged(tensordict, step)
        theta = tensordict.get(keys.ES_THETA)
        if self.track_key is not None:  # θ(t) is the setting in force, whatever the plant did with θ's last value
            theta = tensordict.get(self.track_key).to(theta.dtype)
        if self.init_key is not None:
            just_engaged = engaged & ~tensordict.get(keys.ES_ENGAGED)
            theta = torch.where(just_engaged, tensordict.get(self.init_key).to(theta.dtype), theta)
            theta = self._clip(theta)

        if cfg.form == "feedback":
            out = self._clip(dither)
        else:
            stepped = self._clip(theta.add(dither, alpha=cfg.dt))
            theta = stepped if engaged is None else torch.where(engaged, stepped, theta)
            out = theta
        tensordict.set(self.out_key, out)
        tensordict.set(keys.ES_THETA, theta)
        tensordict.set(keys.ES_STEP, step + 1)
        tensordict.set(keys.ES_ENGAGED, torch.ones_like(step, dtype=torch.bool) if engaged is None else engaged)
        if cfg.on_nonfinite == "hold":
            tensordict.set(("es", "cost_ok"), torch.ones_like(step, dtype=torch.bool) if ok is None else ok)
        return tensordict

    def _clip(self, value: torch.Tensor) -> torch.Tensor:
        return value.clamp(self.low, self.high) if self.bounded else value

    def _engaged(self, tensordict: TensorDictBase, step: torch.Tensor) -> torch.Tensor | None:
        """Where ES drives the plant (β = 0); ``None`` means everywhere (no supervisor in the chain)."""
        beta = tensordict.get(self.beta_key, None)
        if beta is None:
            return None if self.init_key is None else torch.ones_like(step, dtype=torch.bool)
        return beta.reshape(step.shape) < 0.5


def _bound(name: str, value, n: int, default: float) -> torch.Tensor:
    if value is None:
        return torch.full((n,), default, dtype=torch.float32)
    tensor = torch.as_tensor(value, dtype=torch.float32)
    if tensor.ndim == 0:
        return tensor.expand(n).clone()
    if tensor.shape != (n,):
        raise ValueError(f"BoundedES: {name} of shape {tuple(tensor.shape)} is invalid; allowed: a scalar or ({n},) "
                         f"(n_params={n})")
    return tensor

