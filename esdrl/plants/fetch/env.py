"""FetchPush-v4 (gymnasium-robotics) as a batched TorchRL ``EnvBase``: N MuJoCo sims stepped in a loop.

Paper Sec. "ES-DRL controller for Intermittent Contact robot task": s_t ∈ R²⁸ is gym's 25-dim observation
⊕ the desired goal, a_t = [Δx, Δy, Δz, g] ∈ [−1, 1]⁴ (FetchPush ignores g), dense reward
r_t = −(d1 + d2) + 2·1[d2 < 0.05] (:mod:`.reward`), and the contact flag c_t (:mod:`.contact`) for the supervisor.

Keys (batch ``[N]``; scalars have shape (N, 1)):

- ``"observation"`` (N, 28) float32; ``"action"`` (N, 4) in [−1, 1]; ``"reward"``;
  ``"done"``/``"terminated"``/``"truncated"`` — FetchPush is truncated after ``max_steps``; it terminates only on a
  non-finite action (status ``NONFINITE_ACTION``: the sim is held, reward and objective ``FAILURE_REWARD``).
- ``("diag", "objective")``: r of the current state (also on reset; equals ``"reward"`` on a step) — the ES
  objective, to be maximised; ``("diag", "status")`` int64 :class:`FetchStatus`.
- ``("diag", "contact" | "success")`` bool; ``("diag", "d1" | "d2")``; ``("diag", "grip_pos" | "block_pos")`` (N, 3).
- ``("plant", "step")`` int64, steps since the env's reset; ``("plant", "goal")`` (N, 3), an input as well as
  an output: each step uses the goal found in the input tensordict (a transform may move it,
  :class:`esdrl.transforms.goal_drift.GoalDrift`), and a reset samples one as FetchPush does. Without a
  transform the goal stays where the reset put it (the stationary-goal task used for training).

Seeding: ``set_seed(s)`` gives sim i the generator ``np.random.default_rng(env_seeds(s, N)[i])``, the one
``gym_env.reset(seed=env_seeds(s, N)[i])`` would give it.
"""

import copy
import functools
from contextlib import contextmanager
from enum import IntEnum
from pathlib import Path

import gymnasium as gym
import gymnasium_robotics
import mujoco
import numpy as np
import torch
from gymnasium_robotics.envs.fetch.push import MODEL_XML_PATH
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase, ParallelEnv

from esdrl import keys
from esdrl.errors import ConfigError
from esdrl.plants.batching import done_specs, reset_mask
from esdrl.plants.fetch.contact import BlockContact
from esdrl.plants.fetch.reward import PushTerms, push_terms
from esdrl.plants.fetch.stepper import GYM_OBS_DIM, PushStepper

gym.register_envs(gymnasium_robotics)

GYM_ID = "FetchPush-v4"
MODEL_PATH = Path(gymnasium_robotics.__file__).parent / "envs" / "assets" / MODEL_XML_PATH
OBS_DIM = GYM_OBS_DIM + 3
ACTION_DIM = 4
GRIP_SLICE, BLOCK_SLICE = slice(0, 3), slice(3, 6)
"""Gripper and block positions in gym's observation (``grip_pos`` then ``object_pos``)."""
GOAL_SLICE = slice(GYM_OBS_DIM, OBS_DIM)
"""Where the desired goal sits in ``"observation"``."""

GOAL_KEY = ("plant", "goal")
CONTACT_KEY = ("diag", "contact")
SUCCESS_KEY = ("diag", "success")
D1_KEY = ("diag", "d1")
D2_KEY = ("diag", "d2")
GRIP_KEY = ("diag", "grip_pos")
BLOCK_KEY = ("diag", "block_pos")


FAILURE_REWARD = -10.0
"""Reward and objective of a step with a non-finite action: below any −(d1 + d2) on the table (each distance is
under 2 m), so a diverged policy never scores well."""


class FetchStatus(IntEnum):
    """Per-env status of the FetchPush plant."""

    OK = 0
    SIM_WARNING = 1  # MuJoCo raised a warning during the step (e.g. bad qacc, after which it resets the sim)
    NONFINITE_ACTION = 2  # a NaN/inf action: the sim is not stepped (held), the env terminates


def _require(condition: bool, field: str, allowed: str, value) -> None:
    if not condition:
        raise ConfigError(owner="FetchPushEnv", field=field, value=value, allowed=f"{allowed}")


def env_seeds(seed: int, num_envs: int) -> list[int]:
    """Per-env seeds derived from one seed: the first ``num_envs`` words of ``np.random.SeedSequence(seed)``."""
    _require(seed >= 0, "seed", "an integer ≥ 0", seed)
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(num_envs)]


def table_top_bounds() -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the table top, read from the FetchPush model (box geom of body ``table0``).

    With gymnasium-robotics 1.4.2: centre (1.30, 0.75), half-sizes (0.25, 0.35) → x ∈ [1.05, 1.55],
    y ∈ [0.40, 1.10] (m), top at z = 0.40.
    """
    with one_model_per_file():
        model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geom_id = model.body_geomadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "table0")]
    axis_aligned = np.allclose(data.geom_xmat[geom_id], np.eye(3).ravel())
    if model.geom_type[geom_id] != mujoco.mjtGeom.mjGEOM_BOX or not axis_aligned:
        raise ValueError(f"table0 in {MODEL_PATH} is not an axis-aligned box; cannot read the table top")
    (cx, cy, _), (hx, hy, _) = data.geom_xpos[geom_id], model.geom_size[geom_id]
    return float(cx - hx), float(cx + hx), float(cy - hy), float(cy + hy)


_MODELS: dict[str, mujoco.MjModel] = {}
"""The models :func:`one_model_per_file` parsed in this process (forked workers inherit them), by path."""


@contextmanager
def one_model_per_file():
    """While inside, ``mujoco.MjModel.from_xml_path`` parses each file once per process and hands every later caller
    the same model, so sims built here (in any plant of this process) share one MjModel and each has its own
    MjData. FetchPush writes its model only when it renders (the target marker's site position, no physics), so the
    sims' dynamics and observations are those of separate models bit for bit (tests/plants/fetch/test_env.py steps
    them beside gym's own envs)."""
    original = mujoco.MjModel.from_xml_path

    def parse_once(path, *args, **kwargs):
        if args or kwargs:
            return original(path, *args, **kwargs)
        if path not in _MODELS:
            _MODELS[path] = original(path)
        return _MODELS[path]

    mujoco.MjModel.from_xml_path = staticmethod(parse_once)
    try:
        yield
    finally:
        mujoco.MjModel.from_xml_path = original


def make_sims(num_envs: int) -> tuple:
    """``num_envs`` unwrapped FetchPush sims, as fresh from ``gym.make`` (built, not reset): the first one is, the
    others are copies of it (:func:`copy_sim`) — gym's set-up steps 200 ``mj_step`` per sim to bring the gripper
    into place, the same for every sim of one model."""
    with one_model_per_file():  # the sims share one MjModel (8.6 MB of meshes each otherwise)
        first = gym.make(GYM_ID, max_episode_steps=-1).unwrapped
    return (first, *(copy_sim(first) for _ in range(num_envs - 1)))


def copy_sim(sim):
    """A second sim in the state of the unwrapped FetchPush ``sim``: its MjData copied (``mj_copyData``: every
    buffer, bit for bit), its own goal, spaces and renderer; the model and what gym only reads (initial state,
    names, settings) shared. Stepped beside ``gym.make``'s own envs it stays bit-identical
    (tests/plants/fetch/test_env.py)."""
    clone = object.__new__(type(sim))
    clone.__dict__.update(vars(sim))
    clone.data = copy.copy(sim.data)
    clone.goal = sim.goal.copy()
    clone.action_space, clone.observation_space = copy.deepcopy((sim.action_space, sim.observation_space))
    renderer = sim.mujoco_renderer
    clone.mujoco_renderer = type(renderer)(
        clone.model, clone.data, renderer.default_cam_config, width=renderer.width, height=renderer.height
    )
    return clone


class FetchPushEnv(EnvBase):
    """``num_envs`` FetchPush sims in one ``EnvBase`` of batch ``[num_envs]``; keys in the module docstring.

    Args:
        num_envs: number of sims N (one MuJoCo model + data each).
        max_steps: episode length; ``truncated`` is set at that step count (the moving-goal study needs ≥ 400).
        seed: if given, :meth:`set_seed` is called with it.
        device: where the output tensors live (the physics runs on the CPU).
    """

    def __init__(self, num_envs: int = 1, max_steps: int = 50, seed: int | None = None, device="cpu"):
        _require(int(num_envs) >= 1, "num_envs", "an integer ≥ 1", num_envs)
        _require(int(max_steps) >= 1, "max_steps", "an integer ≥ 1", max_steps)
        super().__init__(batch_size=torch.Size([int(num_envs)]), device=device)
        self.max_steps = int(max_steps)
        self.sims = make_sims(int(num_envs))
        contact = BlockContact(self.sims[0].model)  # same model file, same geom ids in every sim
        self._steppers = tuple(PushStepper(sim, contact) for sim in self.sims)
        self._obs = np.zeros((len(self.sims), OBS_DIM))  # gym's float64 observation ⊕ goal, one row per sim
        self._step_count = np.zeros(len(self.sims), dtype=np.int64)
        self._touched = np.zeros(len(self.sims), dtype=bool)
        self._status = np.zeros(len(self.sims), dtype=np.int64)
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    def _make_specs(self) -> None:
        n = self.batch_size
        scalar, vec3 = (*n, 1), (*n, 3)
        real = functools.partial(Unbounded, dtype=torch.float32)
        flag = functools.partial(Binary, n=1, shape=scalar, dtype=torch.bool)
        self.observation_spec = Composite(
            {
                keys.OBSERVATION: real(shape=(*n, OBS_DIM)),
                keys.OBJECTIVE: real(shape=scalar),
                keys.STATUS: Categorical(len(FetchStatus), shape=scalar, dtype=torch.int64),
                CONTACT_KEY: flag(),
                SUCCESS_KEY: flag(),
                D1_KEY: real(shape=scalar),
                D2_KEY: real(shape=scalar),
                GRIP_KEY: real(shape=vec3),
                BLOCK_KEY: real(shape=vec3),
                GOAL_KEY: real(shape=vec3),
                keys.PLANT_STEP: Unbounded(shape=scalar, dtype=torch.int64),
            },
            shape=n,
        )
        self.state_spec = Composite({GOAL_KEY: real(shape=vec3)}, shape=n)
        self.action_spec = Bounded(-1.0, 1.0, shape=(*n, ACTION_DIM), dtype=torch.float32)
        self.reward_spec = real(shape=scalar)
        self.full_done_spec = done_specs(n)

    def _set_seed(self, seed: int | None) -> None:
        seeds = [None] * len(self.sims) if seed is None else env_seeds(seed, len(self.sims))
        for sim, s in zip(self.sims, seeds):
            sim.np_random = np.random.default_rng(s)

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        mask = reset_mask(tensordict, self.batch_size)
        for i, (sim, stepper) in enumerate(zip(self.sims, self._steppers)):
            if mask is None or mask[i]:
                sim.reset()
                self._step_count[i], self._touched[i], self._status[i] = 0, False, FetchStatus.OK
            stepper.observe(self._obs[i])
        out, _ = self._observe()
        return out.update(self.full_done_spec.zero())

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = tensordict.get(keys.ACTION).detach().cpu().numpy()
        goals = tensordict.get(GOAL_KEY).detach().cpu().numpy().astype(np.float64)
        finite = np.isfinite(actions).all(-1)
        for i, (sim, stepper) in enumerate(zip(self.sims, self._steppers)):
            sim.goal = goals[i].copy()
            if not finite[i]:  # MuJoCo would reset the sim on the NaN (or clip ±inf into a valid action)
                self._touched[i], self._status[i] = False, FetchStatus.NONFINITE_ACTION
            else:
                warnings_before = stepper.warning_count()
                self._touched[i] = stepper.step(actions[i])
                warned = stepper.warning_count() > warnings_before
                self._status[i] = FetchStatus.SIM_WARNING if warned else FetchStatus.OK
            stepper.observe(self._obs[i])
        self._step_count += 1
        out, terms = self._observe()
        failed = torch.tensor(~finite, device=self.device).unsqueeze(-1)
        out.set(keys.OBJECTIVE, torch.where(failed, FAILURE_REWARD, out.get(keys.OBJECTIVE)))
        out.set(SUCCESS_KEY, out.get(SUCCESS_KEY) & ~failed)
        out.set(keys.REWARD, torch.where(failed, FAILURE_REWARD, terms.reward))
        truncated = torch.tensor(self._step_count >= self.max_steps, device=self.device).unsqueeze(-1)
        out.set("terminated", failed)
        out.set("truncated", truncated & ~failed)
        out.set("done", truncated | failed)
        return out

    def _observe(self) -> tuple[TensorDict, PushTerms]:
        """Observation, diagnostics, plant state and reward terms from the sims' observations (``self._obs``)."""
        state = torch.as_tensor(self._obs, dtype=torch.float32, device=self.device)  # a copy (float64 → float32)
        grip, block, goal = state[:, GRIP_SLICE].clone(), state[:, BLOCK_SLICE].clone(), state[:, GOAL_SLICE].clone()
        terms = push_terms(grip, block, goal)

        def column(values: np.ndarray) -> torch.Tensor:
            return torch.tensor(values, device=self.device).unsqueeze(-1)  # a copy: the arrays are reused

        out = TensorDict(
            {
                keys.OBSERVATION: state,
                keys.OBJECTIVE: terms.reward,
                keys.STATUS: column(self._status),
                CONTACT_KEY: column(self._touched),
                SUCCESS_KEY: terms.success,
                D1_KEY: terms.d1,
                D2_KEY: terms.d2,
                GRIP_KEY: grip,
                BLOCK_KEY: block,
                GOAL_KEY: goal,
                keys.PLANT_STEP: column(self._step_count),
            },
            batch_size=self.batch_size,
            device=self.device,
        )
        return out, terms

    def plant_state(self) -> dict:
        """What the sims' next steps depend on beyond the tensordict: MuJoCo's integration state (positions,
        velocities, mocap targets, warm start, time), each sim's generator and goal, and the step counters — so a
        checkpointed run resumes bit for bit (``esdrl.training.collection.SyncCollector.state_dict``)."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        physics = []
        for sim in self.sims:
            state = np.empty(mujoco.mj_stateSize(sim.model, spec))
            mujoco.mj_getState(sim.model, sim.data, state, spec)
            physics.append(state)
        return {
            "physics": physics,
            "np_random": [sim.np_random.bit_generator.state for sim in self.sims],
            "goal": [sim.goal.copy() for sim in self.sims],
            "counters": (self._step_count.copy(), self._touched.copy(), self._status.copy()),
        }

    def load_plant_state(self, state: dict) -> None:
        """Inverse of :meth:`plant_state` (same number of sims)."""
        if len(state["physics"]) != len(self.sims):
            raise ValueError(
                f"FetchPushEnv.load_plant_state: the state holds {len(state['physics'])} sims; "
                f"this env has num_envs={len(self.sims)}"
            )
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        for sim, physics, generator, goal in zip(self.sims, state["physics"], state["np_random"], state["goal"]):
            mujoco.mj_setState(sim.model, sim.data, physics, spec)
            mujoco.mj_forward(sim.model, sim.data)  # derived quantities (site positions) for the next observation
            sim.np_random.bit_generator.state = generator
            sim.goal = goal.copy()
        for mine, saved in zip((self._step_count, self._touched, self._status), state["counters"]):
            mine[:] = saved

    def close(self, *, raise_if_closed: bool = True) -> None:
        for sim in self.sims:
            sim.close()
        super().close(raise_if_closed=raise_if_closed)


def make_fetch_env(
    num_envs: int, max_steps: int = 50, num_workers: int = 1, seed: int | None = None, device="cpu"
) -> EnvBase:
    """``num_envs`` FetchPush sims in all: one :class:`FetchPushEnv` (batch ``[num_envs]``) for one worker, else a
    ``ParallelEnv`` of ``num_workers`` processes each holding ``num_envs // num_workers`` sims (batch
    ``[num_workers, num_envs // num_workers]``; ``set_seed`` on it seeds worker w with TorchRL's chained seed)."""
    if int(num_workers) < 1:
        raise ConfigError(owner="make_fetch_env", field="num_workers", value=num_workers, allowed="an integer ≥ 1")
    if num_workers == 1:
        return FetchPushEnv(num_envs, max_steps=max_steps, seed=seed, device=device)
    if num_envs % num_workers:
        raise ConfigError(
            owner="make_fetch_env",
            field="num_envs",
            value=num_envs,
            allowed=f"a multiple of num_workers ({num_workers})",
        )
    factory = functools.partial(FetchPushEnv, num_envs // num_workers, max_steps=max_steps, device=device)
    env = ParallelEnv(num_workers, factory, device=device)
    if seed is not None:
        env.set_seed(seed)
    return env
