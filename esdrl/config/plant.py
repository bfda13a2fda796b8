"""Schemas of the plant and perturbation groups (``conf/plant/``, ``conf/perturbation/``): the plants' constructor
arguments."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from esdrl.config.checks import _require
from esdrl.plants.epics.conf import EPICSPlantConf  # the machine plant's schema lives beside it (no torch there)


@dataclass
class ScalarPlantConf:
    """The 1-D plant (``esdrl.plants.scalar.ScalarTVEnv`` arguments)."""

    _target_: str = "esdrl.plants.scalar.ScalarTVEnv"
    a: float = 1.0
    b0: float = 1.0
    dt: float = 1e-3
    method: str = "exact"
    substeps: int = 4
    action_bound: float = 20.0
    x0_low: float = -0.5
    x0_high: float = 0.5
    x_max: float = 10.0
    max_steps: int | None = 500


@dataclass
class PerturbationConf:
    """Named time-variation transforms, applied in order: ``{name: {_target_: ..., **arguments}}``; empty for none."""

    transforms: dict[str, Any] = field(default_factory=dict)


@dataclass
class FetchPlantConf:
    """FetchPush (``esdrl.plants.fetch.env.make_fetch_env`` arguments; ``num_envs`` and ``seed`` come from the
    experiment)."""

    _target_: str = "esdrl.plants.fetch.env.make_fetch_env"
    max_steps: int = 50
    num_workers: int = 1


@dataclass
class LEBTRewardWeightsConf:
    """The LEBT reward's penalty weights (``esdrl.plants.lebt.reward.RewardWeights``, which documents and checks
    them): ``plant.weights.w_e=500``; a weight left null keeps its documented default."""

    w_e: float | None = None
    w_s: float | None = None
    w_r: float | None = None
    w_w: float | None = None
    w_t: float | None = None

    def __post_init__(self):
        for weight in dataclasses.fields(self):
            value = getattr(self, weight.name)
            _require(value is None or value >= 0, "LEBTRewardWeightsConf", weight.name, value, "a weight ≥ 0, or null")


@dataclass
class LEBTPlantConf:
    """The LEBT (``esdrl.plants.lebt.env.LEBTEnv`` arguments)."""

    _target_: str = "esdrl.plants.lebt.env.LEBTEnv"
    lattice: str | None = None
    action_mode: str = "relative"
    relative_range: float = 1.0
    initial_condition: str = "fixed"
    weights: LEBTRewardWeightsConf = field(default_factory=lambda: LEBTRewardWeightsConf())
    failure_reward: float = -1.0
    max_steps: int | None = 50
    waist_resolution: float = 6.0


@dataclass
class GymPlantConf:
    """Any registered Gymnasium env (``esdrl.plants.gym_plant.GymPlant`` arguments; ``batch_size`` and ``seed``
    come from the experiment). Whether ``env_name`` is registered is checked when the plant is built (that needs
    gymnasium)."""

    _target_: str = "esdrl.plants.gym_plant.GymPlant"
    env_name: str = "Pendulum-v1"
    objective_key: str | None = None
    max_episode_steps: int | None = None
    reset_objective: float = 0.0
    failure_objective: float = -1e3
    make_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        where = "GymPlantConf"
        _require(bool(self.env_name), where, "env_name", self.env_name, "a registered Gymnasium id (Pendulum-v1)")
        _require(
            self.objective_key is None or bool(self.objective_key),
            where,
            "objective_key",
            self.objective_key,
            "null (the reward) or the name of an info entry",
        )
        steps = self.max_episode_steps
        _require(steps is None or steps == -1 or steps >= 1, where, "max_episode_steps", steps, "null, -1 or ≥ 1")


PLANT_SCHEMAS = {
    "scalar": ScalarPlantConf,
    "lebt": LEBTPlantConf,
    "fetch": FetchPlantConf,
    "epics": EPICSPlantConf,
    "gym": GymPlantConf,
}
"""Every plant option (``conf/plant/<name>.yaml`` extends ``<name>_schema``): the one table of plants."""

PLANTS = {schema._target_: name for name, schema in PLANT_SCHEMAS.items()}
"""Plant option by the ``_target_`` it builds."""
