"""Any registered Gymnasium environment as a plant (``plant=gym``), through TorchRL's ``GymEnv``.

A ``SerialEnv`` of ``batch_size`` copies (batch ``[N]``, partial reset through ``"_reset"``), each seeded
``seed + i``, with the plant contract's keys added: ``("diag", "objective")`` — what ES maximises — is the step's
reward, or with ``objective_key`` a named entry of the env's ``info`` dict; ``("diag", "status")`` is 0, or 1
where the observation or the objective is not finite (the objective is then ``failure_objective``). On reset,
before any reward exists, the objective is ``reset_objective``. Time variation (a drifting gravity or mass) goes
in a transform: :class:`esdrl.transforms.attribute_drift.AttributeDrift`.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Unbounded
from torchrl.envs import SerialEnv, Transform, TransformedEnv

from esdrl import keys
from esdrl.errors import UserError


class GymPlantError(UserError, ValueError):
    """A ``plant=gym`` setting no run could honour (an unregistered env id, a bad key), named by its field."""


class ObjectiveAndStatus(Transform):
    """Writes ``("diag", "objective")`` and ``("diag", "status")`` (module docstring) on reset and every step."""

    def __init__(self, objective_key=None, reset_objective: float = 0.0, failure_objective: float = -1e3):
        super().__init__(in_keys=[], out_keys=[])
        self.objective_key = objective_key
        self.reset_objective, self.failure_objective = float(reset_objective), float(failure_objective)

    def _write(self, td: TensorDictBase, objective: torch.Tensor) -> TensorDictBase:
        obs = td.get(keys.OBSERVATION)
        objective = objective.reshape(*td.batch_size, 1).to(torch.float32)
        ok = torch.isfinite(obs.reshape(*td.batch_size, -1)).all(-1, keepdim=True) & torch.isfinite(objective)
        td.set(keys.OBJECTIVE, torch.where(ok, objective, torch.full_like(objective, self.failure_objective)))
        return td.set(keys.STATUS, (~ok).to(torch.int64))

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        key = keys.REWARD if self.objective_key is None else self.objective_key
        return self._write(next_tensordict, next_tensordict.get(key))

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._write(tensordict_reset, torch.full((*tensordict_reset.batch_size, 1), self.reset_objective))

    def transform_observation_spec(self, observation_spec):
        shape = (*observation_spec.shape, 1)
        observation_spec[keys.OBJECTIVE] = Unbounded(shape=shape, dtype=torch.float32)
        observation_spec[keys.STATUS] = Unbounded(shape=shape, dtype=torch.int64)
        return observation_spec


class GymBatch(SerialEnv):
    """The ``SerialEnv`` of Gymnasium envs under :class:`GymPlant`, holding their state outside the tensordict
    itself: the trainer's collection saves and restores the state of the plant under the transforms, and a plain
    ``SerialEnv`` forwards an attribute it lacks to its workers (without end, for a name none of them has)."""

    def plant_state(self) -> dict:
        """The unwrapped envs' generators and physical states (exact resume of the next step)."""
        envs = unwrapped_envs(self)
        return {
            "np_random": [e.np_random.bit_generator.state for e in envs],
            "state": [np.copy(getattr(e, "state", None)) for e in envs],
        }

    def load_plant_state(self, state: dict) -> None:
        for env, rng, physical in zip(unwrapped_envs(self), state["np_random"], state["state"]):
            env.np_random.bit_generator.state = rng
            if physical is not None and physical.shape != ():
                env.state = np.copy(physical)


class GymPlant(TransformedEnv):
    """``env_name`` (any registered Gymnasium id) as a batched plant (module docstring).

    Args:
        env_name: the Gymnasium id (``Pendulum-v1``).
        objective_key: ``None`` (the reward) or the name of an ``info`` entry (read through TorchRL's info reader).
        max_episode_steps: the TimeLimit (``None``: the env's registered one; -1 none).
        make_kwargs: more ``gymnasium.make`` arguments.
    """

    def __init__(
        self,
        env_name: str = "Pendulum-v1",
        objective_key: str | None = None,
        max_episode_steps: int | None = None,
        reset_objective: float = 0.0,
        failure_objective: float = -1e3,
        make_kwargs: dict | None = None,
        batch_size: int = 1,
        seed: int | None = None,
        device: str = "cpu",
    ):
        import gymnasium

        if env_name not in gymnasium.registry:
            close = sorted(n for n in gymnasium.registry if n.split("-")[0].lower() in env_name.lower())[:5]
            raise GymPlantError(
                f"plant.env_name={env_name!r} is invalid; allowed: a registered Gymnasium id"
                + (f" (close: {', '.join(close)})" if close else "")
            )
        if int(batch_size) < 1:
            raise GymPlantError(f"plant.batch_size={batch_size!r} is invalid; allowed: an integer ≥ 1")
        kwargs = dict(make_kwargs or {})
        if max_episode_steps is not None:
            kwargs["max_episode_steps"] = int(max_episode_steps)
        info_key = objective_key

        def make():
            from torchrl.envs import GymEnv
            from torchrl.envs.libs.gym import default_info_dict_reader

            env = GymEnv(env_name, device=device, **kwargs)
            if info_key is not None:
                env.set_info_dict_reader(default_info_dict_reader([info_key]))
            return env

        base = GymBatch(int(batch_size), make)
        super().__init__(base, ObjectiveAndStatus(objective_key, reset_objective, failure_objective))
        self.env_name, self.objective_key = env_name, objective_key
        if seed is not None:
            self.set_seed(int(seed))

    def plant_state(self) -> dict:
        """The unwrapped envs' generators and physical states (exact resume of the next step)."""
        return self.base_env.plant_state()

    def load_plant_state(self, state: dict) -> None:
        self.base_env.load_plant_state(state)


def unwrapped_envs(env) -> list:
    """The unwrapped Gymnasium envs behind a TorchRL env (a ``GymEnv``, a ``SerialEnv`` of them, or either
    inside a ``TransformedEnv``), one per batch entry."""
    from torchrl.envs import SerialEnv, TransformedEnv

    while isinstance(env, TransformedEnv):
        env = env.base_env
    if isinstance(env, SerialEnv):  # its workers live in this process (read without its attribute forwarding)
        if env.is_closed:
            env.start()
        return [e for sub in env.__dict__.get("_envs", []) for e in unwrapped_envs(sub)]
    inner = getattr(env, "_env", None)
    if inner is None:
        raise TypeError(f"{type(env).__name__} wraps no Gymnasium env")
    if hasattr(inner, "envs"):  # a gymnasium vector env
        return [e.unwrapped for e in inner.envs]
    return [inner.unwrapped]
