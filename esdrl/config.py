"""Structured configs (Hydra schemas) for every config group, and validation at start.

Each YAML option in ``conf/<group>/`` extends a schema stored here, so an unknown key or a wrong type fails
when Hydra composes the config; :func:`validate` then builds the runtime dataclasses, whose checks reject
out-of-range values with a message naming the field. Groups: plant, perturbation, controller, agent, buffer,
logging, experiment (none collides with TorchRL's own ConfigStore groups).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from esdrl.hparams import DDPGConfig, ESConfig, ReplayConfig, TrainConfig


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
    max_steps: Optional[int] = 500


@dataclass
class PerturbationConf:
    """Named time-variation transforms, applied in order: ``{name: {_target_: ..., **arguments}}``; empty for none."""

    transforms: Dict[str, Any] = field(default_factory=dict)


@dataclass
class SupervisorConf:
    """One supervisor: ``kind`` ∈ always_rl, always_es, handoff_once, threshold (see esdrl.control.supervisors)."""

    kind: str = MISSING
    handoff_step: int = 1
    keys: List[List[str]] = field(default_factory=list)
    threshold: float = 0.0
    hysteresis: float = 0.0
    es_when: str = "above"


@dataclass
class ControllerConf:
    """Bounded-ES parameters and the named supervisors that make the paper's controllers."""

    es: ESConfig = field(default_factory=lambda: ESConfig(n_params=1))
    init_key: Optional[str] = None
    track_key: Optional[str] = None
    supervisors: Dict[str, SupervisorConf] = field(default_factory=dict)


@dataclass
class LoggingConf:
    """``backend``: csv (default), wandb (offline: no network, no account) or none."""

    backend: str = "csv"
    project: str = "esdrl"


@dataclass
class ScalarTVExperimentConf:
    """Fig. 1: train DDPG on the stationary plant, evaluate controllers at a low and a high f."""

    name: str = "scalar_tv"
    seeds: List[int] = field(default_factory=lambda: [0, 1, 2])
    f_values: List[float] = field(default_factory=lambda: [0.05, 5.0])
    train_f: float = 0.0
    horizon_s: float = 20.0
    controllers: List[str] = field(default_factory=lambda: ["drl", "es", "esdrl"])
    v_threshold: float = 0.9
    train: TrainConfig = field(default_factory=TrainConfig)
    train_envs: int = 4


@dataclass
class FetchPlantConf:
    """FetchPush (``esdrl.plants.fetch.env.make_fetch_env`` arguments; ``num_envs`` and ``seed`` come from the
    experiment)."""

    _target_: str = "esdrl.plants.fetch.env.make_fetch_env"
    max_steps: int = 50
    num_workers: int = 1


@dataclass
class FetchEvalConf:
    """Stationary-goal evaluation of the deterministic actor: ``episodes`` fresh episodes of ``steps`` steps."""

    episodes: int = 100
    steps: int = 50
    seed: int = 12345


@dataclass
class FetchTrainExperimentConf:
    """DDPG on the stationary-goal FetchPush task (esdrl.experiments.fetch_train)."""

    name: str = "fetch_train"
    seed: int = 0
    train_envs: int = 2
    episode_steps: int = 50
    obs_norm_frames: int = 5000
    success_bonus: bool = True
    d1_weight: float = 1.0
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: FetchEvalConf = field(default_factory=FetchEvalConf)
    ship_to: Optional[str] = None
    ship_note: Optional[str] = None  # free text for the manifest (e.g. how the shipped checkpoint was chosen)


@dataclass
class FetchMovingGoalExperimentConf:
    """RL, ES and ES-DRL on the moving goal (esdrl.experiments.fetch_moving_goal)."""

    name: str = "fetch_moving_goal"
    seed: int = 0
    episodes: int = 5
    steps: int = 400
    controllers: List[str] = field(default_factory=lambda: ["rl", "es", "esdrl"])
    actor: str = "checkpoints/fetch/actor.pt"
    retrain: bool = False
    training: FetchTrainExperimentConf = field(default_factory=FetchTrainExperimentConf)


@dataclass
class LEBTPlantConf:
    """The LEBT (``esdrl.plants.lebt.env.LEBTEnv`` arguments)."""

    _target_: str = "esdrl.plants.lebt.env.LEBTEnv"
    lattice: Optional[str] = None
    action_mode: str = "relative"
    relative_range: float = 1.0
    initial_condition: str = "fixed"
    weights: Dict[str, float] = field(default_factory=dict)
    failure_reward: float = -1.0
    max_steps: Optional[int] = 50
    waist_resolution: float = 6.0


@dataclass
class LEBTRobustnessExperimentConf:
    """Controllers on the LEBT under the magnet perturbation and the geometric drift (esdrl.experiments.lebt_robustness)."""

    name: str = "lebt_robustness"
    seeds: List[int] = field(default_factory=lambda: [0, 1, 2])
    steps: int = 500
    controllers: List[str] = field(default_factory=lambda: ["es"])
    plateau: List[int] = field(default_factory=lambda: [200, 300])
    good_reward: float = 0.6
    initial_condition: str = "random"
    hold_baseline: bool = True


@dataclass
class LEBTKVExperimentConf:
    """The KV-solution figure (esdrl.experiments.lebt_kv)."""

    name: str = "lebt_kv"
    scale: float = 1.0


LOGGING_BACKENDS = ("csv", "wandb", "none")


def register_configs() -> None:
    """Store every schema in Hydra's ConfigStore (YAML options name them in their defaults list)."""
    cs = ConfigStore.instance()
    cs.store(group="plant", name="scalar_schema", node=ScalarPlantConf)
    cs.store(group="perturbation", name="perturbation_schema", node=PerturbationConf)
    cs.store(group="controller", name="controller_schema", node=ControllerConf)
    cs.store(group="agent", name="agent_schema", node=DDPGConfig)
    cs.store(group="buffer", name="buffer_schema", node=ReplayConfig)
    cs.store(group="logging", name="logging_schema", node=LoggingConf)
    cs.store(group="experiment", name="scalar_tv_schema", node=ScalarTVExperimentConf)
    cs.store(group="plant", name="lebt_schema", node=LEBTPlantConf)
    cs.store(group="experiment", name="lebt_robustness_schema", node=LEBTRobustnessExperimentConf)
    cs.store(group="experiment", name="lebt_kv_schema", node=LEBTKVExperimentConf)
    cs.store(group="plant", name="fetch_schema", node=FetchPlantConf)
    cs.store(group="experiment", name="fetch_train_schema", node=FetchTrainExperimentConf)
    cs.store(group="experiment", name="fetch_moving_goal_schema", node=FetchMovingGoalExperimentConf)


def validate(cfg: DictConfig) -> None:
    """Build the runtime dataclasses from ``cfg`` so range checks fire before any work starts."""
    for group in ("agent", "buffer", "experiment", "logging"):
        OmegaConf.to_object(cfg[group])
    controller = OmegaConf.to_object(cfg.controller)
    for name, sup in controller.supervisors.items():
        if sup.kind not in SUPERVISOR_KINDS:
            raise ValueError(f"controller.supervisors.{name}.kind={sup.kind!r} is invalid; allowed: {SUPERVISOR_KINDS}")
    if cfg.logging.backend not in LOGGING_BACKENDS:
        raise ValueError(f"logging.backend={cfg.logging.backend!r} is invalid; allowed: {LOGGING_BACKENDS}")
    unknown = [c for c in cfg.experiment.get("controllers", []) if c not in controller.supervisors]
    if unknown:
        raise ValueError(
            f"experiment.controllers={list(cfg.experiment.controllers)} names {unknown}; "
            f"allowed: {sorted(controller.supervisors)} (controller.supervisors)"
        )


SUPERVISOR_KINDS = ("always_rl", "always_es", "handoff_once", "threshold")
