"""The LANSCE LEBT as a batched TorchRL env (paper, "ES-DRL for Particle Accelerators").

Each step applies a setting of the 22 quadrupole gradients, solves the KV envelope equations (eq. kvx, kvy) over
z ∈ [0, z_max] and returns the observation o(t) = [X, Y, X', Y'] on the grid (eq. obs), the reward
R = 1/(1 + P) (eq. reward) and diagnostics: the grid means X̄, Ȳ (eq. avg) the supervisor watches, the exit
values, the solver status and where along z it failed.

Actions (``action_mode``):

* ``"absolute"`` — the 22 setpoints in T/m;
* ``"relative"`` — û, relative to the initial operating point: Q(t+1) = Q(0) + û (the paper's u_RL), with Q(0) the
  nominal setting (overridden quads replaced) in every episode.

Either way the setting is saturated to the actuator limits (also stated in the action spec). Exogenous inputs,
written by transforms: ``("plant", "quad_override")`` (NaN = not overridden; the magnet perturbation) and
``("plant", "quad_shift")`` (the geometric drift of quad entrances, m).

Actions outside the action spec are clipped to it and counted per env in ``("diag", "action_clipped")``; a
non-finite action (NaN/±inf in any quad) fails its env (status ``NONFINITE_ACTION``), whatever the other envs do.

A failed solve (beam lost, under-resolved waist, numerical failure, non-finite action) never passes garbage on: the
step gets the
``failure_reward`` penalty, terminates, keeps the last feasible setting in force and observes it (re-solved
under the current exogenous inputs); the next episode of that env starts with the last feasible setting in force
instead of the nominal one (paper: "reset to the last feasible setting"), if it solves for the episode's beam. The
reference Q(0) of relative actions stays the nominal setting: restarting from the last feasible setting moves the
state, not the origin of the actions, so the runtime law Q(t+1) = Q(0) + û keeps one meaning (a moving origin walks,
failure after failure, into settings where every action fails).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from esdrl import keys
from esdrl.errors import ConfigError
from esdrl.plants.batching import done_specs, keep_unreset, reset_mask
from esdrl.plants.lebt.kernel import KVStatus, solve_kv
from esdrl.plants.lebt.lattice import DEFAULT_LATTICE_PATH, Lattice, load_lattice
from esdrl.plants.lebt.reward import RewardWeights
from esdrl.plants.lebt.reward import reward as kv_reward

SETTING_KEY = ("plant", "setting")  # Q(t), the gradients in force (T/m)
INITIAL_SETTING_KEY = ("plant", "initial_setting")  # Q(0), the reference of relative actions (nominal)
LAST_FEASIBLE_KEY = ("plant", "last_feasible")  # the latest setting whose solve succeeded
APPLIED_ACTION_KEY = ("plant", "applied_action")  # the action that reproduces Q(t) (ES's start when alone)
INIT_KEY = ("plant", "beam_init")  # (X, Y, X', Y') at z = 0 this episode
OVERRIDE_KEY = ("plant", "quad_override")
SHIFT_KEY = ("plant", "quad_shift")
X_MEAN_KEY, Y_MEAN_KEY = ("diag", "x_mean"), ("diag", "y_mean")
EXIT_KEY, FAIL_Z_KEY = ("diag", "exit"), ("diag", "fail_z")
CLIPPED_KEY = ("diag", "action_clipped")  # action components clipped to the action spec this step
NO_FAILURE_Z = -1.0
"""``("diag", "fail_z")`` of an env whose solve succeeded (outside [0, z_max]; never NaN)."""

ACTION_MODES = ("absolute", "relative")
INITIAL_CONDITIONS = ("fixed", "random")


def lattice_file(path: str | Path | None = None) -> Lattice:
    """:func:`~esdrl.plants.lebt.lattice.load_lattice` of ``path`` (default: ``conf/lebt/lattice.yaml``), parsed
    once per version of the file (its modification time and size) and shared by every plant built from it: a
    :class:`Lattice` is frozen, its arrays read-only. A file that cannot be read is left to ``load_lattice``, whose
    error names it."""
    path = Path(path) if path is not None else DEFAULT_LATTICE_PATH
    try:
        stat = path.stat()
    except OSError:
        return load_lattice(path)
    return _parsed_lattice(path.resolve(), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=8)
def _parsed_lattice(path: Path, mtime_ns: int, size: int) -> Lattice:
    return load_lattice(path)


class LEBTEnv(EnvBase):
    """Batched KV-envelope LEBT.

    Args:
        lattice: a :class:`Lattice` or a path to its YAML (default: ``conf/lebt/lattice.yaml``).
        action_mode: ``"absolute"`` or ``"relative"`` (see the module docstring).
        relative_range: |û_i| ≤ relative_range T/m in relative mode.
        initial_condition: ``"fixed"`` (the nominal beam; Phases I/II) or ``"random"`` (X, Y ~ U[1.5, 4.5] mm,
            X', Y' ~ U[−10, 10] mrad from the lattice's box, each episode; Phase III).
        weights: reward weights (:class:`RewardWeights`).
        failure_reward: the reward of a failed solve (a large penalty against R ∈ (0, 1]).
        max_steps: episode length (truncation), ``None`` for none.
        waist_resolution: the kernel's under-resolution criterion (see ``esdrl.plants.lebt.kernel``).
    """

    def __init__(
        self,
        lattice: Lattice | str | Path | None = None,
        action_mode: str = "relative",
        relative_range: float = 1.0,
        initial_condition: str = "fixed",
        weights: RewardWeights | dict | None = None,
        failure_reward: float = -1.0,
        max_steps: int | None = 50,
        waist_resolution: float = 6.0,
        batch_size: int = 1,
        seed: int | None = None,
        device: str = "cpu",
    ):
        if action_mode not in ACTION_MODES:
            raise ConfigError(owner="LEBTEnv", field="action_mode", value=action_mode, allowed=f"{ACTION_MODES}")
        if initial_condition not in INITIAL_CONDITIONS:
            raise ConfigError(
                owner="LEBTEnv", field="initial_condition", value=initial_condition, allowed=f"{INITIAL_CONDITIONS}"
            )
        if not relative_range > 0:
            raise ConfigError(owner="LEBTEnv", field="relative_range", value=relative_range, allowed="> 0 [T/m]")
        if not np.isfinite(failure_reward):
            raise ConfigError(owner="LEBTEnv", field="failure_reward", value=failure_reward, allowed="a finite number")
        if max_steps is not None and int(max_steps) < 1:
            raise ConfigError(owner="LEBTEnv", field="max_steps", value=max_steps, allowed="an integer ≥ 1 or None")
        if int(batch_size) < 1:
            raise ConfigError(owner="LEBTEnv", field="batch_size", value=batch_size, allowed="an integer ≥ 1")
        super().__init__(device=device, batch_size=torch.Size([int(batch_size)]))
        self.lattice = lattice if isinstance(lattice, Lattice) else lattice_file(lattice)
        self.action_mode, self.relative_range = action_mode, float(relative_range)
        self.initial_condition = initial_condition
        self.weights = (
            weights
            if isinstance(weights, RewardWeights)
            else RewardWeights(**{name: value for name, value in (weights or {}).items() if value is not None})
        )  # None: the default
        self.failure_reward, self.max_steps = float(failure_reward), max_steps
        self.waist_resolution = float(waist_resolution)
        self.rng = torch.Generator(device=device)
        # per env, the latest setting whose solve succeeded and whether the last step failed: kept by the plant, not
        # read from the tensordict, because TorchRL's collectors reset a done env with only its "_reset" flag
        n, nq = int(batch_size), self.lattice.n_quads
        self.last_feasible = (
            torch.from_numpy(np.array(self.lattice.quad_nominal, dtype=np.float32)).expand(n, nq).clone()
        )
        self.failed = torch.zeros(n, 1, dtype=torch.bool)
        self._nominal = torch.from_numpy(np.array(self.lattice.quad_nominal))  # float64: the fallback's last resort
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    # --- specs ----------------------------------------------------------------------------------------------
    def _make_specs(self) -> None:
        lat, n = self.lattice, self.batch_size
        nq, npts = lat.n_quads, lat.n_points
        lo, hi = lat.gradient_limits
        per_quad = (*n, nq)
        vec = lambda shape=(*n, 1), dtype=torch.float32: Unbounded(shape=shape, dtype=dtype)  # noqa: E731
        self.observation_spec = Composite(
            {
                keys.OBSERVATION: vec((*n, 4, npts)),
                keys.OBJECTIVE: vec(),
                keys.STATUS: Categorical(len(KVStatus), shape=(*n, 1), dtype=torch.int64),
                keys.PLANT_STEP: vec(dtype=torch.int64),
                X_MEAN_KEY: vec(),
                Y_MEAN_KEY: vec(),
                EXIT_KEY: vec((*n, 4)),
                FAIL_Z_KEY: vec(),
                CLIPPED_KEY: vec(dtype=torch.int64),
                SETTING_KEY: Bounded(lo, hi, shape=per_quad, dtype=torch.float32),
                APPLIED_ACTION_KEY: vec(per_quad),
                LAST_FEASIBLE_KEY: vec(per_quad),  # the plant's own memory (``last_feasible``), for diagnostics
            },
            shape=n,
        )
        self.state_spec = Composite(
            {
                INITIAL_SETTING_KEY: vec(per_quad),
                INIT_KEY: vec((*n, 4), torch.float64),
                OVERRIDE_KEY: vec(per_quad),
                SHIFT_KEY: vec(per_quad),
            },
            shape=n,
        )
        if self.action_mode == "absolute":
            self.action_spec = Bounded(lo, hi, shape=per_quad, dtype=torch.float32)
        else:
            self.action_spec = Bounded(-self.relative_range, self.relative_range, shape=per_quad, dtype=torch.float32)
        # the bounds of one env's action (the same in every env), read once: the spec's properties copy them
        self._action_bounds = (self.action_spec.space.low[0], self.action_spec.space.high[0])
        self.reward_spec = Unbounded(shape=(*n, 1), dtype=torch.float32)
        self.full_done_spec = done_specs(n)

    # --- physics --------------------------------------------------------------------------------------------
    def setting_from_action(self, action: torch.Tensor, initial: torch.Tensor, override: torch.Tensor) -> torch.Tensor:
        """Q(t+1): the action as absolute gradients, saturated to the limits, with overridden quads replaced."""
        setting = action if self.action_mode == "absolute" else initial + action
        return self.with_override(setting, override)

    def with_override(self, setting: torch.Tensor, override: torch.Tensor) -> torch.Tensor:
        """``setting`` with the overridden quads replaced, saturated to the actuator limits."""
        lo, hi = self.lattice.gradient_limits
        return torch.where(torch.isnan(override), setting, override.to(setting.dtype)).clamp(lo, hi)

    def applied_action(self, setting: torch.Tensor, initial: torch.Tensor) -> torch.Tensor:
        return setting if self.action_mode == "absolute" else setting - initial

    def solve(self, setting: torch.Tensor, init: torch.Tensor, shift: torch.Tensor, store: bool = True) -> dict:
        """KV solve of every env, as tensors: observation (with ``store``), reward, diagnostics and status."""
        result = solve_kv(
            self.lattice,
            setting.double().numpy(),
            init.double().numpy(),
            shift.double().numpy(),
            waist_resolution=self.waist_resolution,
            store=store,
        )
        ok = result.ok
        reward = np.where(ok, kv_reward(result, self.lattice.r_max, self.weights), self.failure_reward)
        col = lambda a: torch.from_numpy(np.ascontiguousarray(a, dtype=np.float32)).reshape(-1, 1)  # noqa: E731
        trajectory = {keys.OBSERVATION: torch.from_numpy(result.traj)} if store else {}
        return {
            "ok": torch.from_numpy(ok).reshape(-1, 1),
            **trajectory,
            keys.REWARD: col(reward),
            keys.STATUS: torch.from_numpy(result.status.astype(np.int64)).reshape(-1, 1),
            X_MEAN_KEY: col(result.x_mean),
            Y_MEAN_KEY: col(result.y_mean),
            EXIT_KEY: torch.from_numpy(result.exit.astype(np.float32)),
            FAIL_Z_KEY: col(np.where(ok, NO_FAILURE_Z, result.fail_z)),
        }

    def predict(self, tensordict: TensorDictBase, action: torch.Tensor) -> TensorDict:
        """What ``action`` would do if it were applied now: the KV solve of the setting it asks for under the
        lattice ``tensordict`` holds (its beam, Q(0), magnet overrides and quad shifts: those of the current
        observation), without applying it — no trajectory is stored, the plant's memory of the last feasible
        setting is untouched, and nothing is written into ``tensordict``.

        ``action`` has the action spec's shape with any leading rows ``(*lead, *batch, 22)``: each row is one
        candidate for its env (the paper's supervisor integrates the KV equations for u_RL, eq. beta; a fallback
        tries several scalings at once). Returns a TensorDict of batch ``action.shape[:-1]`` with
        ``("diag", "status")``, ``("diag", "objective")`` (the reward the step would earn: R = 1/(1 + P), or the
        failure reward), ``("diag", "x_mean")``, ``("diag", "y_mean")`` (NaN where it fails), ``("diag", "fail_z")``
        and the setting Q(t+1) it asks for (``("plant", "setting")``: saturated, overridden quads replaced) — equal
        to what :meth:`step` returns for the same action while the lattice stays as it is (a failed step then keeps
        the last feasible setting instead). ``tensordict`` may be any 1-D sub-batch of envs (``td[rows]``).
        """
        lead, nq = action.shape[:-1], self.lattice.n_quads
        if tensordict.batch_dims != 1 or tuple(action.shape[-2:]) != (tensordict.batch_size[0], nq):
            raise ValueError(
                f"LEBTEnv.predict: action of shape {tuple(action.shape)} for a tensordict of batch "
                f"{tuple(tensordict.batch_size)} is invalid; allowed: (..., envs, {nq}) (any leading "
                "candidate rows, then the tensordict's envs)"
            )
        expand = lambda key, width: tensordict.get(key).expand(*lead[:-1], -1, width).reshape(-1, width)  # noqa: E731
        safe, finite, _ = self._checked_action(action.reshape(-1, nq))
        setting = self.setting_from_action(safe, expand(INITIAL_SETTING_KEY, nq), expand(OVERRIDE_KEY, nq))
        solved = self.solve(setting, expand(INIT_KEY, 4), expand(SHIFT_KEY, nq), store=False)
        status = torch.where(finite, solved[keys.STATUS], int(KVStatus.NONFINITE_ACTION))
        failed = status != 0
        nan = torch.tensor(float("nan"))
        out = {
            keys.STATUS: status,
            keys.OBJECTIVE: torch.where(finite, solved[keys.REWARD], self.failure_reward),
            X_MEAN_KEY: torch.where(failed, nan, solved[X_MEAN_KEY]),
            Y_MEAN_KEY: torch.where(failed, nan, solved[Y_MEAN_KEY]),
            FAIL_Z_KEY: torch.where(finite, solved[FAIL_Z_KEY], 0.0),
            SETTING_KEY: setting.float(),
        }
        return TensorDict({k: v.reshape(*lead, -1) for k, v in out.items()}, batch_size=lead, device=self.device)

    # --- EnvBase --------------------------------------------------------------------------------------------
    def _draw_beam_init(self) -> torch.Tensor:
        lat, n = self.lattice, self.batch_size[0]
        if self.initial_condition == "fixed":
            return torch.from_numpy(np.array(lat.init_nominal)).expand(n, 4).clone()
        low, high = torch.from_numpy(np.array(lat.init_low)), torch.from_numpy(np.array(lat.init_high))
        u = torch.rand((n, 4), generator=self.rng, dtype=torch.float64, device=self.device)
        return low + (high - low) * u

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        n, nq = self.batch_size[0], self.lattice.n_quads
        nominal = torch.from_numpy(np.array(self.lattice.quad_nominal, dtype=np.float32)).expand(n, nq).clone()
        override = self._input(tensordict, OVERRIDE_KEY, torch.full((n, nq), float("nan")))
        shift = self._input(tensordict, SHIFT_KEY, torch.zeros(n, nq))
        initial = self.with_override(nominal, override)
        beam_init = self._draw_beam_init()
        start = self.with_override(torch.where(self.failed, self.last_feasible, nominal), override)
        solved = self.solve(start, beam_init, shift)
        retry = ~solved["ok"][:, 0] & self.failed[:, 0]  # a restart whose last feasible setting fails for the new beam
        if bool(retry.any()):  # starts at the nominal
            start[retry] = initial[retry]
            for key, value in self.solve(start[retry], beam_init[retry], shift[retry]).items():
                solved[key][retry] = value
        ok = solved.pop("ok")
        reward = solved.pop(keys.REWARD)
        if not bool(ok.all()):  # even Q(0) fails for this beam: observe the nominal setting, else zeros
            solved = self._fallback_observation(solved, ~ok[:, 0], start, beam_init, shift)
        fresh = TensorDict(
            {
                **solved,
                keys.OBJECTIVE: reward,
                CLIPPED_KEY: torch.zeros(n, 1, dtype=torch.int64),
                keys.PLANT_STEP: torch.zeros(n, 1, dtype=torch.int64),
                SETTING_KEY: start.float(),
                APPLIED_ACTION_KEY: self.applied_action(start, initial).float(),
                INITIAL_SETTING_KEY: initial.float(),
                LAST_FEASIBLE_KEY: start.float(),
                INIT_KEY: beam_init,
                OVERRIDE_KEY: override.float(),
                SHIFT_KEY: shift.float(),
            },
            batch_size=self.batch_size,
            device=self.device,
        )
        mask = reset_mask(tensordict, self.batch_size)
        rows = slice(None) if mask is None else mask.reshape(-1)
        self.last_feasible[rows] = start.float()[rows]
        self.failed[rows] = False
        return keep_unreset(fresh, tensordict, mask)

    def plant_state(self) -> dict:
        """What the next step depends on outside the tensordict (exact resume): the generator and the memory of
        the last feasible settings."""
        return {"rng": self.rng.get_state(), "last_feasible": self.last_feasible.clone(), "failed": self.failed.clone()}

    def load_plant_state(self, state: dict) -> None:
        self.rng.set_state(state["rng"])
        self.last_feasible.copy_(state["last_feasible"])
        self.failed.copy_(state["failed"])

    @staticmethod
    def _input(tensordict: TensorDictBase | None, key, default: torch.Tensor) -> torch.Tensor:
        if tensordict is None:
            return default
        value = tensordict.get(key, None)
        return default if value is None else value

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        inputs = {key: tensordict.get(key) for key in (INITIAL_SETTING_KEY, INIT_KEY, OVERRIDE_KEY, SHIFT_KEY)}
        out = self.advance(
            tensordict.get(keys.ACTION),
            tensordict.get(keys.PLANT_STEP),
            inputs[INITIAL_SETTING_KEY],
            inputs[OVERRIDE_KEY],
            inputs[SHIFT_KEY],
            inputs[INIT_KEY],
        )
        return TensorDict({**out, **inputs}, batch_size=self.batch_size, device=self.device)

    def advance(
        self,
        action: torch.Tensor,
        step: torch.Tensor,
        initial: torch.Tensor,
        override: torch.Tensor,
        shift: torch.Tensor,
        beam_init: torch.Tensor,
    ) -> dict:
        """One control step on plain tensors (what :meth:`_step` runs): Q(t+1) from the action (saturated,
        overridden quads replaced), its KV solve (eq. kvx, kvy) under the beam ``beam_init`` and the quad shifts,
        the reward of eq. reward, and on a failure the last feasible setting kept in force and observed. Takes the
        action, the step counter and the episode's inputs (Q(0), the overrides, the shifts, the beam) as the
        tensordict holds them; returns the step's output keys but those inputs (observation, reward and
        objective, diagnostics, the setting in force, the counter, the done flags) as a dict, and updates the
        plant's memory of the last feasible setting."""
        action, finite, clipped = self._checked_action(action)
        setting = self.setting_from_action(action, initial, override)
        solved = self.solve(setting, beam_init, shift)
        ok = solved.pop("ok") & finite
        reward = torch.where(finite, solved.pop(keys.REWARD), self.failure_reward)
        solved[keys.STATUS] = torch.where(finite, solved[keys.STATUS], int(KVStatus.NONFINITE_ACTION))
        solved[FAIL_Z_KEY] = torch.where(finite, solved[FAIL_Z_KEY], 0.0)
        in_force = torch.where(ok, setting, self.last_feasible)
        if not bool(ok.all()):
            solved = self._fallback_observation(solved, ~ok[:, 0], in_force, beam_init, shift)
        step = step + 1
        truncated = step >= self.max_steps if self.max_steps is not None else torch.zeros_like(ok)
        failed = ~ok
        self.last_feasible, self.failed = in_force.float().clone(), failed.clone()
        return {
            **solved,
            keys.REWARD: reward,
            keys.OBJECTIVE: reward,
            CLIPPED_KEY: clipped,
            keys.PLANT_STEP: step,
            SETTING_KEY: in_force.float(),
            APPLIED_ACTION_KEY: self.applied_action(in_force, initial).float(),
            LAST_FEASIBLE_KEY: in_force.float(),
            "terminated": failed,
            "truncated": truncated & ok,
            "done": failed | truncated,
        }

    def _checked_action(self, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The action clipped to the action spec (non-finite entries zeroed: that env fails anyway), whether each
        env's action is finite (B, 1), and how many finite components were clipped (B, 1)."""
        low, high = self._action_bounds
        finite = torch.isfinite(action)
        clipped = (finite & ((action < low) | (action > high))).sum(-1, keepdim=True)
        safe = torch.where(finite, action, torch.zeros_like(action)).clamp(low, high)
        return safe, finite.all(-1, keepdim=True), clipped.to(torch.int64)

    def _fallback_observation(self, solved: dict, failed: torch.Tensor, in_force, beam_init, shift) -> dict:
        """For failed envs, observe the setting kept in force (the last feasible one) under the current inputs,
        else the nominal setting, else zeros: nothing non-finite leaves the plant, whatever transforms follow."""
        rows = failed.nonzero().reshape(-1)
        pending = torch.ones(len(rows), dtype=torch.bool)
        for candidate in (in_force[rows], self._nominal.expand(len(rows), -1)):
            if not bool(pending.any()):
                break
            alt = self.solve(candidate, beam_init[rows], shift[rows])
            take = pending & alt["ok"][:, 0]
            into = rows[take]
            for key in (keys.OBSERVATION, X_MEAN_KEY, Y_MEAN_KEY, EXIT_KEY):
                solved[key][into] = alt[key][take]
            pending &= ~take
        if bool(pending.any()):
            into = rows[pending]
            for key in (keys.OBSERVATION, X_MEAN_KEY, Y_MEAN_KEY, EXIT_KEY):
                solved[key][into] = 0.0
        return solved

    def _set_seed(self, seed: int | None) -> None:
        self.rng.manual_seed(int(seed) if seed is not None else torch.seed())
