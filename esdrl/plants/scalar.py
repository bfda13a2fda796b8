"""The 1-D open-loop-unstable plant with an unknown control direction (paper, "Motivating Example").

    ẋ = a·x + b(t)·u,      V(x) = exp(−x²)

The control direction ``b`` is an exogenous input read from ``("plant", "b")``: the nominal plant holds it at
``b0``; :class:`esdrl.transforms.ControlDirectionDrift` makes it ``b0·cos(2πft)``. ``u`` is held constant over
each control interval ``dt`` (zero-order hold), and so is ``b`` (the transform samples it at the interval's
midpoint), so the ``"exact"`` method is the closed-form solution of the linear ODE over the interval.
"""

from __future__ import annotations

import math
from enum import IntEnum

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from esdrl import keys
from esdrl.errors import ConfigError
from esdrl.plants.batching import done_specs, keep_unreset, reset_mask

B_KEY = ("plant", "b")
X_KEY = ("diag", "x")

INTEGRATORS = ("exact", "rk4")


class ScalarStatus(IntEnum):
    """Per-env status of the 1-D plant."""

    OK = 0
    DIVERGED = 1  # |x| left the bound x_max: the episode terminates and x is held at the bound
    NONFINITE = 2  # a NaN/inf action, control direction b or state: terminates, x held at +x_max (worst V)


_OK, _DIVERGED, _NONFINITE = (int(s) for s in ScalarStatus)


def _require(condition: bool, field: str, allowed: str, value) -> None:
    if not condition:
        raise ConfigError(owner="ScalarTVEnv", field=field, value=value, allowed=allowed)


class ScalarTVEnv(EnvBase):
    """Batched 1-D time-varying plant as a TorchRL env.

    Args:
        a: open-loop pole (> 0 makes the plant unstable).
        b0: nominal control direction, used when nothing writes ``("plant", "b")``.
        dt: control interval [s].
        method: ``"exact"`` (closed-form ZOH solution) or ``"rk4"`` (``substeps`` RK4 steps per interval).
        substeps: RK4 sub-steps per control interval.
        action_bound: |u| ≤ action_bound (saturated, and stated in the action spec).
        x0_low, x0_high: initial state x(0) ~ U[x0_low, x0_high] (equal bounds give a fixed start).
        x_max: divergence bound; beyond it the env terminates with status DIVERGED.
        max_steps: episode length (truncation), ``None`` for none.
        batch_size: number of parallel envs N.
        paired_starts: if set (a divisor of N), x(0) is drawn for the first ``paired_starts`` envs only and env i
            starts where env i mod ``paired_starts`` does: controllers compared side by side in one batch start
            alike (and as the first ``paired_starts`` envs of a batch of that size would).
    """

    def __init__(
        self,
        a: float = 1.0,
        b0: float = 1.0,
        dt: float = 1e-3,
        method: str = "exact",
        substeps: int = 4,
        action_bound: float = 20.0,
        x0_low: float = -0.5,
        x0_high: float = 0.5,
        x_max: float = 10.0,
        max_steps: int | None = 500,
        batch_size: int = 1,
        seed: int | None = None,
        device: str = "cpu",
        paired_starts: int | None = None,
    ):
        _require(method in INTEGRATORS, "method", f"one of {INTEGRATORS}", method)
        _require(dt > 0 and math.isfinite(dt), "dt", "a positive finite number", dt)
        _require(int(substeps) >= 1, "substeps", "an integer ≥ 1", substeps)
        _require(action_bound > 0, "action_bound", "> 0", action_bound)
        _require(x0_low <= x0_high, "x0_low", f"≤ x0_high ({x0_high})", x0_low)
        _require(x_max > max(abs(x0_low), abs(x0_high)), "x_max", "> |x0| bounds", x_max)
        _require(max_steps is None or max_steps >= 1, "max_steps", "an integer ≥ 1 or None", max_steps)
        _require(int(batch_size) >= 1, "batch_size", "an integer ≥ 1", batch_size)
        _require(
            paired_starts is None or (int(paired_starts) >= 1 and int(batch_size) % int(paired_starts) == 0),
            "paired_starts",
            f"None or a divisor of batch_size={batch_size}",
            paired_starts,
        )
        self.paired_starts = None if paired_starts is None else int(paired_starts)
        super().__init__(device=device, batch_size=torch.Size([int(batch_size)]))
        self.a, self.b0, self.dt = float(a), float(b0), float(dt)
        self.method, self.substeps = method, int(substeps)
        self.action_bound = float(action_bound)
        self.x0_low, self.x0_high, self.x_max = float(x0_low), float(x0_high), float(x_max)
        self.max_steps = max_steps
        self.rng = torch.Generator(device=device)
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    def _make_specs(self) -> None:
        n = self.batch_size
        scalar = (*n, 1)
        self.observation_spec = Composite(
            {
                keys.OBSERVATION: Unbounded(shape=scalar, dtype=torch.float32),
                keys.OBJECTIVE: Bounded(0.0, 1.0, shape=scalar, dtype=torch.float32),
                keys.STATUS: Categorical(len(ScalarStatus), shape=scalar, dtype=torch.int64),
                keys.PLANT_STEP: Unbounded(shape=scalar, dtype=torch.int64),
                X_KEY: Unbounded(shape=scalar, dtype=torch.float32),
            },
            shape=n,
        )
        self.state_spec = Composite({B_KEY: Unbounded(shape=scalar, dtype=torch.float32)}, shape=n)
        self.action_spec = Bounded(-self.action_bound, self.action_bound, shape=scalar, dtype=torch.float32)
        self.reward_spec = Bounded(0.0, 1.0, shape=scalar, dtype=torch.float32)
        self.full_done_spec = done_specs(n)

    # --- dynamics -------------------------------------------------------------------------------------------
    def propagate(self, x: torch.Tensor, b: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """x(t+dt) for constant b and u over the interval, in float64."""
        x, b, u = x.double(), b.double(), u.double()
        if self.method == "exact":
            return _zoh_exact(x, self.a, b * u, self.dt)
        return _rk4(x, self.a, b * u, self.dt, self.substeps)

    @staticmethod
    def objective(x: torch.Tensor) -> torch.Tensor:
        """V(x) = exp(−x²), the paper's objective for the 1-D system."""
        return torch.exp(-(x.double() ** 2)).float()

    def _observe(self, x: torch.Tensor, step: torch.Tensor, status: torch.Tensor, b: torch.Tensor) -> TensorDict:
        x32 = x.float()
        return TensorDict(
            {
                keys.OBSERVATION: x32,
                keys.OBJECTIVE: self.objective(x),
                keys.STATUS: status,
                keys.PLANT_STEP: step,
                X_KEY: x32,
                B_KEY: b.float(),
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        n = self.batch_size[0]
        draw = torch.rand((self.paired_starts or n, 1), generator=self.rng, dtype=torch.float64, device=self.device)
        draw = draw.repeat(n // draw.shape[0], 1)
        x0 = self.x0_low + (self.x0_high - self.x0_low) * draw
        step = torch.zeros((n, 1), dtype=torch.int64, device=self.device)
        status = torch.zeros((n, 1), dtype=torch.int64, device=self.device)
        b = torch.full((n, 1), self.b0, dtype=torch.float32, device=self.device)
        if tensordict is not None and B_KEY in tensordict.keys(True):
            b = tensordict.get(B_KEY).clone()  # an exogenous-input transform set b for the first interval
        fresh = self._observe(x0, step, status, b)
        return keep_unreset(fresh, tensordict, reset_mask(tensordict, self.batch_size))

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        """One control interval (:meth:`advance` on the tensordict's leaves)."""
        out = self.advance(
            tensordict.get(X_KEY),
            tensordict.get(keys.PLANT_STEP),
            tensordict.get(keys.STATUS),
            tensordict.get(B_KEY),
            tensordict.get(keys.ACTION),
        )
        return TensorDict(_nested(out), batch_size=self.batch_size, device=self.device)

    def advance(
        self,
        x: torch.Tensor,
        step: torch.Tensor,
        status: torch.Tensor,
        b: torch.Tensor,
        action: torch.Tensor,
        flags: bool = True,
    ) -> dict:
        """One control interval on plain tensors: ẋ = a·x + b·u over ``dt`` with b and the saturated u held
        (zero-order hold), then V = exp(−x²) of the new state. Takes the current x (float32, as the plant stores
        it), step counter, status, control direction and action, each of shape ``(*batch, 1)``; returns the
        step's output keys (observation, objective, status, step, x, b, reward and the done flags) as a dict; with
        ``flags=False`` without the reward and the done flags (a caller that reads neither).

        A non-finite action, ``b`` or state never becomes a good objective: the env gets status NONFINITE,
        terminates and is held at x = +x_max (V ≈ 0, the worst); ±inf actions are not saturated into valid ones.
        A non-finite b or x always gives a non-finite new state (the forcing b·u, and the state, enter it
        linearly), so the new state and the action are the two values checked (|v| < ∞: false for ±inf and
        NaN)."""
        x_max = self.x_max
        x_next = self.propagate(x.double(), b, action.clamp(-self.action_bound, self.action_bound))
        size = x_next.abs()
        nonfinite = ~((action.abs() < math.inf) & (size < math.inf))
        diverged = nonfinite | (size > x_max)
        x_next = torch.where(nonfinite, x_max, x_next.clamp(-x_max, x_max))  # diverged: held at the bound it left
        status = torch.where(
            nonfinite | (status == _NONFINITE),
            _NONFINITE,
            torch.where(diverged | (status == _DIVERGED), _DIVERGED, _OK),
        )
        step = step + 1
        x32 = x_next.float()
        objective = torch.where(nonfinite, 0.0, self.objective(x_next))
        out = {
            keys.OBSERVATION: x32,
            keys.OBJECTIVE: objective,
            keys.STATUS: status,
            keys.PLANT_STEP: step,
            X_KEY: x32,
            B_KEY: b.float(),
        }
        if not flags:
            return out
        if self.max_steps is None:
            truncated, done = torch.zeros_like(diverged), diverged.clone()
        else:
            truncated = step >= self.max_steps
            truncated, done = truncated & ~diverged, diverged | truncated
        out.update(
            {keys.REWARD: objective.clone(), "terminated": diverged.clone(), "truncated": truncated, "done": done}
        )
        return out

    def _set_seed(self, seed: int | None) -> None:
        self.rng.manual_seed(int(seed) if seed is not None else torch.seed())


def _nested(flat: dict) -> dict:
    """``{("diag", "x"): v, ...}`` as ``{"diag": {"x": v}, ...}`` (keys of depth ≤ 2), in the order of first
    appearance: the tensordict's key order."""
    tree: dict = {}
    for key, value in flat.items():
        if isinstance(key, tuple):
            tree.setdefault(key[0], {})[key[1]] = value
        else:
            tree[key] = value
    return tree


def _zoh_exact(x: torch.Tensor, a: float, forcing: torch.Tensor, dt: float) -> torch.Tensor:
    """Closed-form solution of ẋ = a x + c over dt for constant c: x e^{a dt} + c (e^{a dt} − 1)/a."""
    if a == 0.0:
        return x + forcing * dt
    growth = math.exp(a * dt)
    return x * growth + forcing * (math.expm1(a * dt) / a)


def _rk4(x: torch.Tensor, a: float, forcing: torch.Tensor, dt: float, substeps: int) -> torch.Tensor:
    """``substeps`` classical RK4 steps of ẋ = a x + c over dt."""
    h = dt / substeps
    for _ in range(substeps):
        k1 = a * x + forcing
        k2 = a * (x + 0.5 * h * k1) + forcing
        k3 = a * (x + 0.5 * h * k2) + forcing
        k4 = a * (x + h * k3) + forcing
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return x
