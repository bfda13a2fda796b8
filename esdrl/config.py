"""Structured configs (Hydra schemas) for every config group, and validation at start.

Each YAML option in ``conf/<group>/`` extends a schema stored here, so an unknown key or a wrong type fails
when Hydra composes the config; :func:`validate` then builds the typed configs (:class:`Settings`), whose checks
reject out-of-range values with a message naming the field, and returns them for the experiment to use. Groups:
plant, perturbation, controller, agent, buffer, logging, experiment (none collides with TorchRL's own ConfigStore
groups).

How objects are built (ARCHITECTURE.md): by ``hydra.utils.instantiate`` from a ``_target_`` node. The YAML writes
the node where anyone may add a class (plants, perturbation transforms, ES measurements); where the set of classes
is closed (supervisors, loggers) the YAML names a member (``kind``, ``backend``) and this module's table of the set
(:data:`SUPERVISORS`, :data:`LOGGERS`) turns it into the node. Tensordict keys are written with dots
(``diag.x_mean``, :func:`esdrl.keys.from_dotted`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from hydra.errors import InstantiationException
from omegaconf import MISSING, DictConfig, ListConfig, OmegaConf
from omegaconf.errors import InterpolationResolutionError

from esdrl import keys
from esdrl.errors import UserError
from esdrl.hparams import ES_WHEN, HANDBACKS, MIXES, DDPGConfig, ESConfig, ReplayConfig, TrainConfig

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
"""The project's Hydra configs, by absolute path: the ``esdrl`` console script (an editable install's import hook)
would otherwise make Hydra look for a Python package ``conf``."""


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


@dataclass(frozen=True)
class SupervisorKind:
    """A supervisor class (``target``, a dotted path), its constructor arguments as ``{argument: SupervisorConf
    field}``, and whether a controller with it ever runs the DDPG actor."""

    target: str
    arguments: dict[str, str]
    uses_rl: bool = True
    predictive: bool = False  # its constructor takes the plant's ``predictor`` (handed over by the builder)


SUPERVISORS = {
    "always_rl": SupervisorKind("esdrl.control.supervisors.AlwaysRL", {}),
    "always_es": SupervisorKind("esdrl.control.supervisors.AlwaysES", {}, uses_rl=False),
    "handoff_once": SupervisorKind("esdrl.control.supervisors.HandoffOnce", {"handoff_step": "handoff_step"}),
    "threshold": SupervisorKind(
        "esdrl.control.supervisors.Threshold",
        {"keys_": "keys", "threshold": "threshold", "hysteresis": "hysteresis", "es_when": "es_when", "latch": "latch"},
    ),
    "progress": SupervisorKind(
        "esdrl.control.supervisors.Progress",
        {"keys_": "keys", "window": "window", "min_drop": "min_drop", "satisfied": "satisfied"},
    ),
    "predictive": SupervisorKind(
        "esdrl.control.supervisors.Predictive",
        {
            "keys_": "keys",
            "threshold": "threshold",
            "reward_threshold": "reward_threshold",
            "handback": "handback",
            "margin": "margin",
        },
        predictive=True,
    ),
}
"""Every supervisor kind (``controller.supervisors.<name>.kind``): the one list of them."""
SUPERVISOR_KINDS = tuple(SUPERVISORS)


@dataclass
class SupervisorConf:
    """One supervisor: ``kind``, a key of :data:`SUPERVISORS` (classes in esdrl.control.supervisors); ``keys``:
    the diagnostics a threshold watches (or a predictive supervisor predicts), dotted (``diag.x_mean``).

    ``warm_start_scales`` / ``warm_start_checked`` and ``recovery_scales`` shape the ES part of the chain
    (:class:`esdrl.control.feasibility.FeasibleScaling`): ES's warm start at a hand-off is the first of the scales
    times u_RL (with ``warm_start_checked``, the first whose predicted solve is safe; empty: u_RL itself, the
    paper's), and after a failed step in ES mode θ moves to the first safe scaling of the setting in force
    (empty: off). Both checks use the plant's predictor and the supervisor's ``keys`` and ``threshold``.
    ``cost_key``: what this controller's ES climbs, instead of ``controller.cost_key`` (the graded failure cost for
    ES-DRL alone, while ES and ES warm climb the paper's objective)."""

    kind: str = MISSING
    handoff_step: int = 1
    keys: list[str] = field(default_factory=list)
    threshold: float = 0.0
    hysteresis: float = 0.0
    es_when: str = "above"
    latch: bool = False  # threshold: ES for the rest of the episode once it has taken over
    reward_threshold: float | None = None
    handback: str = "safe"
    margin: float = 0.0
    warm_start_scales: list[float] = field(default_factory=list)
    warm_start_checked: bool = False
    recovery_scales: list[float] = field(default_factory=list)
    cost_key: str | None = None  # what this controller's ES climbs (default: controller.cost_key)
    window: int = 40  # progress: the steps over which the watched distance must fall
    min_drop: float = 0.0  # progress: by at least this much
    satisfied: float = 0.0  # progress: below this value the distance is at its target, no stall
    mix: str = "switch"  # switch (eq. ESRL) or residual (RL + ES where beta = 0, clipped to the action bounds)
    es: dict[str, Any] = field(default_factory=dict)  # this controller's changes to controller.es ({k: 0.0})

    def __post_init__(self):
        _require(self.kind in SUPERVISORS, "SupervisorConf", "kind", self.kind, f"{SUPERVISOR_KINDS}")
        _require(
            all(keys.is_dotted(k) for k in self.keys),
            "SupervisorConf",
            "keys",
            list(self.keys),
            f"a list of keys, {keys.DOTTED}",
        )
        _require(self.handoff_step >= 0, "SupervisorConf", "handoff_step", self.handoff_step, "an integer ≥ 0")
        _require(self.es_when in ES_WHEN, "SupervisorConf", "es_when", self.es_when, f"one of {ES_WHEN}")
        _require(self.handback in HANDBACKS, "SupervisorConf", "handback", self.handback, f"one of {HANDBACKS}")
        _require(self.mix in MIXES, "SupervisorConf", "mix", self.mix, f"one of {MIXES}")
        _require(self.window >= 1, "SupervisorConf", "window", self.window, "an integer ≥ 1 [steps]")
        _require(self.min_drop >= 0, "SupervisorConf", "min_drop", self.min_drop, "≥ 0")
        es_fields = {f.name for f in dataclasses.fields(ESConfig)}
        _require(
            set(self.es) <= es_fields,
            "SupervisorConf",
            "es",
            dict(self.es),
            f"changes to fields of controller.es ({', '.join(sorted(es_fields))})",
        )
        for name in ("warm_start_scales", "recovery_scales"):
            scales = list(getattr(self, name))
            _require(all(0 <= v <= 1 for v in scales), "SupervisorConf", name, scales, "a list of values in [0, 1]")
        _require(
            not self.warm_start_checked or self.warm_start_scales,
            "SupervisorConf",
            "warm_start_checked",
            self.warm_start_checked,
            "false, or true with warm_start_scales (the candidates to check)",
        )
        _require(
            self.cost_key is None or keys.is_dotted(self.cost_key),
            "SupervisorConf",
            "cost_key",
            self.cost_key,
            f"null or a key, {keys.DOTTED}",
        )
        checks = bool(self.recovery_scales) or self.warm_start_checked
        _require(
            not checks or (self.keys and self.threshold > 0),
            "SupervisorConf",
            "threshold",
            self.threshold,
            "> 0 with keys (the safety limit recovery_scales and warm_start_checked check against)",
        )
        # back to RL only once the value is hysteresis clear of the threshold: beyond |threshold| a value that
        # cannot change sign (an objective in [0, 1], a mean envelope, a contact flag) never gets there
        _require(
            0 <= self.hysteresis <= abs(self.threshold),
            "SupervisorConf",
            "hysteresis",
            self.hysteresis,
            f"0 ≤ hysteresis ≤ |threshold| = {abs(self.threshold):g} (a larger one latches ES on for good)",
        )

    @property
    def uses_rl(self) -> bool:
        """Whether a controller with this supervisor ever runs the DDPG actor."""
        return SUPERVISORS[self.kind].uses_rl

    def target(self) -> dict:
        """The ``_target_`` node ``hydra.utils.instantiate`` builds this supervisor from."""
        kind = SUPERVISORS[self.kind]
        values = {"keys": [keys.from_dotted(k) for k in self.keys]}
        return {
            "_target_": kind.target,
            "_convert_": "all",
            **{arg: values.get(name, getattr(self, name)) for arg, name in kind.arguments.items()},
        }


@dataclass
class ControllerConf:
    """Bounded-ES parameters and the named supervisors that make the paper's controllers."""

    es: ESConfig = field(default_factory=lambda: ESConfig(n_params=1))
    init_key: str | None = None  # tensordict keys, dotted (plant.applied_action)
    track_key: str | None = None
    cost_key: str | None = None  # what ES maximises (default: the plant's objective, diag.objective)
    measurement: dict[str, Any] = field(default_factory=dict)  # transform that writes cost_key ({_target_: ...})
    supervisors: dict[str, SupervisorConf] = field(default_factory=dict)

    def __post_init__(self):
        for name in ("init_key", "track_key", "cost_key"):
            value = getattr(self, name)
            _require(
                value is None or keys.is_dotted(value), "ControllerConf", name, value, f"null or a key, {keys.DOTTED}"
            )

    def key(self, name: str):
        """The tensordict key of ``init_key``, ``track_key`` or ``cost_key`` (``None`` where unset)."""
        value = getattr(self, name)
        return None if value is None else keys.from_dotted(value)


LOGGERS = {
    "csv": lambda conf, run_dir, exp_name: {
        "_target_": "torchrl.record.loggers.CSVLogger",
        "exp_name": exp_name,
        "log_dir": str(run_dir),
    },
    "wandb": lambda conf, run_dir, exp_name: {
        "_target_": "torchrl.record.loggers.WandbLogger",
        "exp_name": exp_name,
        "offline": True,
        "save_dir": str(run_dir),
        "project": conf.project,
    },
    "none": lambda conf, run_dir, exp_name: None,
}
"""Every logging backend (``logging.backend``) and the ``_target_`` node of its TorchRL logger (``None``: no
logger): the one list of them."""
LOGGING_BACKENDS = tuple(LOGGERS)


@dataclass
class LoggingConf:
    """``backend``: csv (default), wandb (offline: no network, no account) or none (:data:`LOGGERS`)."""

    backend: str = "csv"
    project: str = "esdrl"

    def __post_init__(self):
        _require(self.backend in LOGGERS, "LoggingConf", "backend", self.backend, f"{LOGGING_BACKENDS}")

    def target(self, run_dir: Path, exp_name: str) -> dict | None:
        """The ``_target_`` node of a logger writing into ``run_dir`` (``None`` for backend none)."""
        return LOGGERS[self.backend](self, run_dir, exp_name)


@dataclass
class ScalarTVExperimentConf:
    """Fig. 1: DDPG actors trained on the stationary plant (shipped, or trained now), controllers evaluated at a low
    and a high f."""

    name: str = "scalar_tv"
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2, 3, 4])
    f_values: list[float] = field(default_factory=lambda: [0.05, 5.0])
    train_f: float = 0.0
    horizon_s: float = 20.0
    controllers: list[str] = field(default_factory=lambda: ["drl", "es", "esdrl"])
    v_threshold: float = 0.9
    actors: str = "checkpoints/scalar"  # the shipped DDPG actors, one seed<n>.pt per seed (relative: the checkout)
    retrain: bool = False  # train one actor per seed now (with ``train``) instead of loading ``actors``
    ship_to: str | None = None  # with retrain: save the trained actors and a manifest into this folder
    train: TrainConfig = field(default_factory=TrainConfig)
    train_envs: int = 4

    def __post_init__(self):
        where = "ScalarTVExperimentConf"
        _require(
            len(self.seeds) >= 1 and len(set(self.seeds)) == len(self.seeds),
            where,
            "seeds",
            list(self.seeds),
            "one or more distinct integers",
        )
        _require(
            len(self.f_values) >= 1 and all(f > 0 for f in self.f_values),
            where,
            "f_values",
            list(self.f_values),
            "one or more frequencies > 0 [Hz]",
        )
        _require(self.train_f >= 0, where, "train_f", self.train_f, "≥ 0 [Hz] (0: the stationary plant)")
        _require(self.horizon_s > 0, where, "horizon_s", self.horizon_s, "> 0 [s]")
        _require(0 <= self.v_threshold < 1, where, "v_threshold", self.v_threshold, "[0, 1): V = exp(−x²) ≤ 1")
        _require(len(self.controllers) >= 1, where, "controllers", list(self.controllers), "one or more names")
        _require(self.train_envs >= 1, where, "train_envs", self.train_envs, "an integer ≥ 1")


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

    def __post_init__(self):
        _require(self.episodes >= 1, "FetchEvalConf", "episodes", self.episodes, "an integer ≥ 1")
        _require(self.steps >= 1, "FetchEvalConf", "steps", self.steps, "an integer ≥ 1")


@dataclass
class FetchSelectConf:
    """Held-out evaluation during training (selection of the shipped checkpoint): every ``every`` frames
    (0: never; the last policy ships) on ``episodes`` fixed episodes seeded by ``seed``."""

    every: int = 0
    episodes: int = 50
    steps: int = 50
    seed: int = 777


@dataclass
class FetchDemoConf:
    """Demonstrations stored in the replay buffer before training (0 episodes: none): ``episodes`` stationary-goal
    episodes of the hand-made pusher (esdrl.plants.fetch.scripted) with N(0, ``noise_sigma``) action noise and a share
    ``random_eps`` of uniformly random actions, seeded by ``seed``."""

    episodes: int = 0
    noise_sigma: float = 0.1
    random_eps: float = 0.1
    seed: int = 999

    def __post_init__(self):
        where = "FetchDemoConf"
        _require(self.episodes >= 0, where, "episodes", self.episodes, "an integer ≥ 0")
        _require(self.noise_sigma >= 0, where, "noise_sigma", self.noise_sigma, "≥ 0")
        _require(0 <= self.random_eps <= 1, where, "random_eps", self.random_eps, "a number in [0, 1]")


@dataclass
class FetchTrainExperimentConf:
    """DDPG on the stationary-goal FetchPush task (esdrl.experiments.fetch_train)."""

    name: str = "fetch_train"
    seed: int = 0
    train_envs: int = 2
    episode_steps: int = 50
    obs_norm_frames: int = 5000
    reward: str = "dense"  # "dense" (the paper's, with d1_weight/success_bonus) or "sparse" (FetchPush's -1/0)
    success_bonus: bool = True
    d1_weight: float = 1.0
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: FetchEvalConf = field(default_factory=FetchEvalConf)
    select: FetchSelectConf = field(default_factory=lambda: FetchSelectConf())
    demos: FetchDemoConf = field(default_factory=lambda: FetchDemoConf())
    ship_to: str | None = None
    ship_note: str | None = None  # free text for the manifest (e.g. how the shipped checkpoint was chosen)


@dataclass
class FetchEvalExperimentConf:
    """Any FetchPush actor checkpoint and the zero-action policy on the same fresh stationary-goal episodes
    (esdrl.experiments.fetch_eval)."""

    name: str = "fetch_eval"
    actor: str = "checkpoints/fetch/actor.pt"
    episodes: int = 200
    steps: int = 50
    seed: int = 12345

    def __post_init__(self):
        where = "FetchEvalExperimentConf"
        _require(self.episodes >= 1, where, "episodes", self.episodes, "an integer ≥ 1")
        _require(self.steps >= 1, where, "steps", self.steps, "an integer ≥ 1")


@dataclass
class FetchMovingGoalExperimentConf:
    """RL, ES and ES-DRL on the moving goal (esdrl.experiments.fetch_moving_goal)."""

    name: str = "fetch_moving_goal"
    seed: int = 0
    tuning_seed: int = 1  # the episodes every option chosen by measurement was chosen on: never reported
    tuning: bool = False  # true: run on tuning_seed (scripts/tune_fetch_hybrid.py), the study refuses it otherwise
    episodes: int = 5
    steps: int = 400
    controllers: list[str] = field(default_factory=lambda: ["rl", "es", "esdrl"])
    floor: bool = True  # also run the zero-action policy on the same episodes (the floor every controller must beat)
    pusher: bool = True  # and the hand-made pusher (esdrl/plants/fetch/scripted.py), the simple hand-made reference
    moved_m: float = 0.02  # a step counts as "pushed within 5 cm" only once the block is this far from its start
    workers: int = 0  # processes running the rollouts side by side: 0 = one per CPU this process may use, 1 = none
    actor: str = "checkpoints/fetch/actor.pt"
    retrain: bool = False
    training: FetchTrainExperimentConf = field(default_factory=FetchTrainExperimentConf)

    def __post_init__(self):
        where = "FetchMovingGoalExperimentConf"
        _require(self.episodes >= 1, where, "episodes", self.episodes, "an integer ≥ 1")
        _require(self.steps >= 1, where, "steps", self.steps, "an integer ≥ 1")
        _require(len(self.controllers) >= 1, where, "controllers", list(self.controllers), "one or more names")
        _require(0 <= self.moved_m < 1, where, "moved_m", self.moved_m, "a distance in [0, 1) m")
        _require(self.workers >= 0, where, "workers", self.workers, "an integer ≥ 0 (0: one per usable CPU)")
        _require_fresh(self, where, "episodes", "scripts/tune_fetch_hybrid.py")


@dataclass
class FetchGoalMapExperimentConf(FetchMovingGoalExperimentConf):
    """The moving-goal study over the goal's radius and period, every controller on the same episodes
    (esdrl.experiments.fetch_goal_map)."""

    name: str = "fetch_goal_map"
    radii: list[float] = field(default_factory=lambda: [0.10, 0.15])
    periods: list[float] = field(default_factory=lambda: [200.0, 100.0, 50.0])

    def __post_init__(self):
        super().__post_init__()
        where = "FetchGoalMapExperimentConf"
        _require(
            len(self.radii) >= 1 and all(0 < r <= 0.25 for r in self.radii),
            where,
            "radii",
            list(self.radii),
            "one or more radii in (0, 0.25] m (a circle about the table's middle stays on it)",
        )
        _require(
            len(self.periods) >= 1 and all(p > 0 for p in self.periods),
            where,
            "periods",
            list(self.periods),
            "one or more periods > 0 [steps]",
        )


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
class LEBTRobustnessExperimentConf:
    """Controllers on the LEBT under the magnet perturbation and the geometric drift
    (esdrl.experiments.lebt_robustness)."""

    name: str = "lebt_robustness"
    seed: int = 0  # the beams' seed: beam i is the i-th draw of the plant's generator seeded with it
    beams: int = 20  # random beams (one env each)
    tuning_seed: int = 1  # the seed every option chosen by measurement was chosen on: never reported
    tuning: bool = False  # true: run on tuning_seed (scripts/tune_lebt_hybrid.py), the study refuses it otherwise
    steps: int = 500
    controllers: list[str] = field(default_factory=lambda: ["es"])
    plateau: list[int] = field(default_factory=lambda: [200, 300])
    good_reward: float = 0.6
    initial_condition: str = "random"
    hold_baseline: bool = True
    actor: str = "checkpoints/lebt/actor.pt"  # the DDPG actor of the drl/es_warm/esdrl controllers
    retrain: bool = False  # train one now with ``training`` (the lebt_train preset) instead
    training: dict[str, Any] = field(default_factory=dict)
    windows: list[list[int]] = field(default_factory=list)  # [first, last) step ranges reported as mean rewards

    def __post_init__(self):
        where = "LEBTRobustnessExperimentConf"
        _require(self.beams >= 2, where, "beams", self.beams, "an integer ≥ 2 (intervals over beams)")
        _require_fresh(self, where, "beams", "scripts/tune_lebt_hybrid.py")
        _require(self.steps >= 1, where, "steps", self.steps, "an integer ≥ 1")
        _require(
            len(self.plateau) == 2 and 0 <= self.plateau[0] < self.plateau[1] <= self.steps,
            where,
            "plateau",
            list(self.plateau),
            f"[first, last) steps with 0 ≤ first < last ≤ steps = {self.steps}",
        )
        _require(
            len(self.controllers) >= 1 or self.hold_baseline,
            where,
            "controllers",
            list(self.controllers),
            "one or more names (or hold_baseline=true)",
        )
        _require(
            0 < self.good_reward < 1,
            where,
            "good_reward",
            self.good_reward,
            "a reward in (0, 1): the LEBT's R = 1/(1 + P) is at most 1",
        )
        _require(
            all(len(w) == 2 and 0 <= w[0] < w[1] <= self.steps for w in self.windows),
            where,
            "windows",
            [list(w) for w in self.windows],
            f"[first, last) step ranges with 0 ≤ first < last ≤ steps = {self.steps}",
        )


@dataclass
class LEBTKVExperimentConf:
    """The KV-solution figure (esdrl.experiments.lebt_kv)."""

    name: str = "lebt_kv"
    scale: float = 1.0


@dataclass
class PaperExperimentConf:
    """The main job: the studies of ``studies`` in order, then report.md (esdrl.experiments.paper)."""

    name: str = "paper"
    studies: list[str] = field(default_factory=lambda: ["scalar_tv", "lebt_kv", "lebt_robustness", "fetch_moving_goal"])
    # study → Hydra overrides of that study (``experiment.overrides.scalar_tv=[experiment.seeds=[0,1]]``)
    overrides: dict[str, list[str]] = field(
        default_factory=lambda: {"scalar_tv": [], "lebt_kv": [], "lebt_robustness": [], "fetch_moving_goal": []}
    )
    workers: int = (
        0  # studies run side by side in this many processes: 0 = one per CPU this process may use, 1 = in turn
    )

    def __post_init__(self):
        where = "PaperExperimentConf"
        _require(self.workers >= 0, where, "workers", self.workers, "an integer ≥ 0 (0: one per usable CPU)")
        allowed = sorted(EXPERIMENT_PLANT)
        _require(
            len(self.studies) >= 1
            and len(set(self.studies)) == len(self.studies)
            and all(s in EXPERIMENT_PLANT for s in self.studies),
            where,
            "studies",
            list(self.studies),
            f"one or more distinct names of {allowed}",
        )
        idle = sorted(name for name, given in self.overrides.items() if given and name not in self.studies)
        _require(
            not idle,
            where,
            "overrides",
            {k: list(v) for k, v in self.overrides.items() if v},
            f"override lists for studies of experiment.studies={list(self.studies)} (not for {idle})",
        )


@dataclass
class RootConf:
    """The root of ``conf/config.yaml``: one node per group (typed by the group's own schema) and the run's
    switches. ``resume=ture`` or ``threads=many`` fail when Hydra composes the config."""

    plant: Any = MISSING
    perturbation: Any = MISSING
    controller: Any = MISSING
    agent: Any = MISSING
    buffer: Any = MISSING
    logging: Any = MISSING
    experiment: Any = MISSING
    threads: int = 1  # torch intra-op (and numba) threads, ≥ 1
    resume: bool = False  # continue from the run folder's checkpoint; an error if there is none
    progress: bool = True  # progress bars


def register_configs() -> None:
    """Store every schema in Hydra's ConfigStore (YAML options name them in their defaults list)."""
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=RootConf)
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
    cs.store(group="experiment", name="paper_schema", node=PaperExperimentConf)
    cs.store(group="plant", name="fetch_schema", node=FetchPlantConf)
    cs.store(group="experiment", name="fetch_train_schema", node=FetchTrainExperimentConf)
    cs.store(group="experiment", name="fetch_moving_goal_schema", node=FetchMovingGoalExperimentConf)
    cs.store(group="experiment", name="fetch_goal_map_schema", node=FetchGoalMapExperimentConf)
    cs.store(group="experiment", name="fetch_eval_schema", node=FetchEvalExperimentConf)


class ConfigError(UserError, ValueError):
    """A config value (or key) that no run could honour, named by its dotted config key: the CLI prints it as one
    line, without a traceback (``HYDRA_FULL_ERROR=1`` shows it)."""


def _require(ok: bool, where: str, name: str, value: Any, allowed: str) -> None:
    """Raise ``"<where>: <name>=<value> is invalid; allowed: <allowed>"`` unless ``ok``; :func:`validate`
    renames ``<where>: <name>`` to the config key."""
    if not ok:
        raise ValueError(f"{where}: {name}={value!r} is invalid; allowed: {allowed}")


GROUPS = ("plant", "perturbation", "controller", "agent", "buffer", "logging", "experiment")

PLANTS = {
    "esdrl.plants.scalar.ScalarTVEnv": "scalar",
    "esdrl.plants.lebt.env.LEBTEnv": "lebt",
    "esdrl.plants.fetch.env.make_fetch_env": "fetch",
}
"""Plant option (conf/plant/) by the ``_target_`` it builds."""

EXPERIMENT_PLANT = {
    "scalar_tv": "scalar",
    "lebt_robustness": "lebt",
    "lebt_kv": "lebt",
    "lebt_train": "lebt",
    "lebt_eval": "lebt",
    "fetch_train": "fetch",
    "fetch_moving_goal": "fetch",
    "fetch_goal_map": "fetch",
    "fetch_eval": "fetch",
}
"""The plant option each experiment runs on (every name of ``esdrl.experiments.EXPERIMENTS``)."""

_CHECK_MESSAGE = re.compile(r"^(\w+): (\w+)=(.*)$", re.S)


def _key_of_field(node: DictConfig, schema: str, name: str, value: str, path: str) -> str:
    """The dotted key under ``node`` of the field ``name`` that a ``schema`` check rejected with ``value``: of the
    nodes holding such a field (breadth first), the first whose schema is named ``schema`` and whose value
    matches, else the first whose value matches, else the first; ``path.name`` if none holds it."""
    found, level = [], [(path, node)]
    while level:
        found += [(f"{where}.{name}", sub) for where, sub in level if name in sub]
        level = [
            (f"{where}.{k}", sub._get_node(k))
            for where, sub in level
            for k in sub
            if isinstance(sub._get_node(k), DictConfig) and not sub._get_node(k)._is_none()
        ]

    def matches(sub: DictConfig) -> bool:
        return value.startswith(repr(sub._get_node(name)._value()))

    for wanted in (lambda sub: getattr(OmegaConf.get_type(sub), "__name__", "") == schema and matches(sub), matches):
        for key, sub in found:
            if wanted(sub):
                return key
    return found[0][0] if found else f"{path}.{name}"


def _named(err: ValueError, node: DictConfig, path: str) -> ConfigError:
    """``err`` ("<Class>: field=value is invalid; ...") restated with the config key of ``field`` under ``path``."""
    found = _CHECK_MESSAGE.match(str(err))
    if not found:
        return ConfigError(f"{path}: {err}")
    schema, name, rest = found.groups()
    return ConfigError(f"{_key_of_field(node, schema, name, rest, path)}={rest}")


@contextmanager
def config_errors(node: DictConfig, path: str) -> Iterator[None]:
    """Inside, a ``ValueError`` raised by an object built from ``node`` (``"ScalarTVEnv: x_max=..."``) becomes a
    :class:`ConfigError` naming the config key under ``path`` (``plant.x_max``)."""
    try:
        yield
    except ConfigError:
        raise
    except ValueError as err:
        raise _named(err, node, path) from err
    except InstantiationException as err:  # hydra.utils.instantiate wraps the object's own error
        if isinstance(err.__cause__, ValueError) and not isinstance(err.__cause__, ConfigError):
            raise _named(err.__cause__, node, path) from err
        raise


def unknown_keys(node: DictConfig, path: str = "") -> list[str]:
    """Dotted keys under ``node`` that its schema does not have (``+experiment.seedz=3``: Hydra's ``+`` adds a key
    even to a typed node). Nodes without a dataclass schema (free dicts: supervisors, transforms) take any key."""
    schema = OmegaConf.get_type(node)
    known = {f.name for f in dataclasses.fields(schema)} if dataclasses.is_dataclass(schema) else None
    found = []
    for key in node:
        full = f"{path}.{key}" if path else str(key)
        if known is not None and key not in known:
            found.append(full)
        child = node._get_node(key)
        if child._is_none() or child._is_missing() or child._is_interpolation():
            continue
        children = (
            [(full, child)]
            if isinstance(child, DictConfig)
            else (
                [(f"{full}[{i}]", c) for i, c in enumerate(child._iter_ex(resolve=False)) if isinstance(c, DictConfig)]
                if isinstance(child, ListConfig)
                else []
            )
        )
        for where, sub in children:
            found += unknown_keys(sub, where)
    return found


def _nonfinite(value: Any, path: str) -> list[tuple[str, float]]:
    if isinstance(value, dict):
        return [bad for k, v in value.items() for bad in _nonfinite(v, f"{path}.{k}" if path else str(k))]
    if isinstance(value, list):
        return [bad for i, v in enumerate(value) for bad in _nonfinite(v, f"{path}[{i}]")]
    return [(path, value)] if isinstance(value, float) and not math.isfinite(value) else []


def check_plant_fits(cfg: DictConfig) -> None:
    """The experiment runs on the plant it was written for (its controller and perturbation read that plant's
    keys): ``plant=lebt`` with ``experiment=scalar_tv`` is refused by name, not by a missing interpolation."""
    name = cfg.experiment.get("name")
    plant = PLANTS.get(cfg.plant.get("_target_"))
    wanted = EXPERIMENT_PLANT.get(name)
    if wanted is None or plant is None or plant == wanted:
        return
    others = sorted(e for e, p in EXPERIMENT_PLANT.items() if p == plant)
    raise ConfigError(
        f"plant={plant} is invalid with experiment={name}, which runs on plant={wanted}; allowed: plant={wanted}, "
        f"or an experiment for plant={plant}: {', '.join(others)}"
    )


@dataclass(frozen=True)
class Settings:
    """The typed configs of a validated run (:func:`validate`), which the experiment builds its objects from. The
    plant and the perturbations stay ``_target_`` nodes of the composed config (``cfg.plant``), built where the
    experiment knows their batch and seed."""

    agent: DDPGConfig
    buffer: ReplayConfig
    controller: ControllerConf
    logging: LoggingConf
    experiment: Any  # the experiment's schema (ScalarTVExperimentConf, ...)


def validate(cfg: DictConfig) -> Settings:
    """Check ``cfg`` before any work: every key known to its schema, every float finite, the plant the experiment
    was written for, and every typed config built (their range checks); returns them. Raises :class:`ConfigError`
    naming the config key (``agent.actor_lr``), whatever object checked it."""
    extra = unknown_keys(cfg)
    if extra:
        raise ConfigError(
            f"{extra[0]}={OmegaConf.select(cfg, extra[0])!r} is invalid: no such key; allowed: the "
            f"keys of {extra[0].rpartition('.')[0] or 'the root config'} (esdrl --cfg job lists them)"
        )
    check_plant_fits(cfg)
    _require_root(cfg.threads >= 1, "threads", cfg.threads, "an integer ≥ 1 (torch and numba threads)")
    try:
        resolved = OmegaConf.to_container(cfg, resolve=True)
    except InterpolationResolutionError as err:  # e.g. a plant override under the main job, whose studies choose theirs
        main_job = cfg.experiment.get("name") == "paper"
        hint = (
            (
                "the main job's studies each choose their plant: run one study with it (esdrl experiment=<study> "
                "plant=...) or set it per study with experiment.overrides.<study>=[...]"
            )
            if main_job
            else "a value that the keys it refers to can give"
        )
        raise ConfigError(f"{err.full_key} cannot be resolved ({str(err).splitlines()[0]}); allowed: {hint}") from None
    bad = _nonfinite(resolved, "")
    if bad:
        raise ConfigError(f"{bad[0][0]}={bad[0][1]!r} is invalid; allowed: a finite number")
    built = {}
    for group in ("agent", "buffer", "experiment", "logging", "controller"):
        with config_errors(cfg[group], group):
            built[group] = OmegaConf.to_object(cfg[group])
    with config_errors(cfg.plant, "plant"):  # its schema's checks (the plant itself is built by the study)
        OmegaConf.to_object(cfg.plant)
    controller = built["controller"]
    unknown = [c for c in cfg.experiment.get("controllers", []) if c not in controller.supervisors]
    if unknown:
        raise ConfigError(
            f"experiment.controllers={list(cfg.experiment.controllers)} names {unknown}; "
            f"allowed: {sorted(controller.supervisors)} (controller.supervisors)"
        )
    dt, horizon = cfg.plant.get("dt"), cfg.experiment.get("horizon_s")
    if dt is not None and horizon is not None:
        _require_root(horizon >= dt, "experiment.horizon_s", horizon, f"≥ plant.dt = {dt:g} s (one control step)")
    if dt is not None:
        _require_sampled(cfg, float(dt))
    ship_to = cfg.experiment.get("ship_to")
    if ship_to:
        _require_writable_folder("experiment.ship_to", str(ship_to))
    return Settings(**built)


def _require_writable_folder(key: str, value: str) -> None:
    """``value`` can become a folder this process writes into: its nearest existing ancestor is a writable folder
    (a path under a file, or in a read-only place, is refused now, not after hours of training)."""
    path = Path(value).expanduser()
    ancestor = path
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ConfigError(
            f"{key}={value!r} is invalid: {ancestor} is a file, so no folder can be made under it; "
            "allowed: a folder path (it is created if missing)"
        )
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ConfigError(
            f"{key}={value!r} is invalid: {ancestor} is not writable; allowed: a folder this user can write into"
        )


def _require_sampled(cfg: DictConfig, dt: float) -> None:
    """A time variation b(t) = b0·cos(2πft) sampled every ``dt`` is what it claims only below the Nyquist
    frequency 1/(2·dt): at f = 1/dt every sample is b0 and the "time-varying" plant is stationary."""
    nyquist = 1.0 / (2.0 * dt)
    for key in ("f_values", "train_f"):
        value = cfg.experiment.get(key)
        values = list(value) if isinstance(value, (list, ListConfig)) else [] if value is None else [value]
        fast = [f for f in values if f >= nyquist]
        _require_root(
            not fast,
            f"experiment.{key}",
            values if key == "f_values" else value,
            f"frequencies below the Nyquist limit 1/(2·plant.dt) = {nyquist:g} Hz (above it b(t) "
            f"sampled every {dt:g} s aliases: {fast} Hz would not be the plant it names)",
        )


def _require_fresh(conf, where: str, what: str, script: str) -> None:
    """A study whose options were chosen by measurement reports only fresh ``what``: ``conf.seed`` may equal
    ``conf.tuning_seed`` (the seed they were chosen on) only with ``conf.tuning`` (``script`` runs there)."""
    _require(
        conf.tuning or conf.seed != conf.tuning_seed,
        where,
        "seed",
        conf.seed,
        f"any seed but tuning_seed = {conf.tuning_seed}, the {what} the options were chosen on (their numbers "
        f"would overstate the options; {script} runs there with tuning=true)",
    )
    _require(
        not conf.tuning or conf.seed == conf.tuning_seed,
        where,
        "tuning",
        conf.tuning,
        f"false, or true with seed = tuning_seed = {conf.tuning_seed}",
    )


def _require_root(ok: bool, key: str, value: Any, allowed: str) -> None:
    if not ok:
        raise ConfigError(f"{key}={value!r} is invalid; allowed: {allowed}")
