"""Schemas of the experiment group (``conf/experiment/``): one per study, each checking its own fields."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from esdrl.config.checks import _require, _require_fresh
from esdrl.hparams import TrainConfig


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
    training: LEBTTrainExperimentConf = field(default_factory=lambda: LEBTTrainExperimentConf())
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
        _require(  # that each is a study is checked against the table of studies (esdrl.config.validate)
            len(self.studies) >= 1 and len(set(self.studies)) == len(self.studies),
            where,
            "studies",
            list(self.studies),
            "one or more distinct names of studies",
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
class LEBTEvalConf:
    """``beams`` drawn from ``seed``; the optimiser's budget (``generations`` of ``lam`` candidates per beam)."""

    beams: int = 100
    seed: int = 2024
    generations: int = 300
    lam: int = 64
    optimiser_seed: int = 0
    closed_loop_steps: int = 10


@dataclass
class LEBTEvalExperimentConf(LEBTEvalConf):
    """``esdrl experiment=lebt_eval``: the ``actor`` checkpoint measured as :class:`LEBTEvalConf` says."""

    name: str = "lebt_eval"
    actor: str = "checkpoints/lebt/actor.pt"


@dataclass
class CurriculumConf:
    groups: list[list[int]] = field(default_factory=list)
    budgets: dict[str, Any] = field(default_factory=dict)  # {I|II|III: {min_episodes, max_episodes}}
    saturation: dict[str, float] = field(default_factory=lambda: {"window": 200, "epsilon": 0.002})
    max_wall_s: float | None = None


@dataclass
class LEBTTrainExperimentConf:
    """``esdrl experiment=lebt_train`` (conf/experiment/lebt_train.yaml states each value and why)."""

    name: str = "lebt_train"
    seed: int = 0
    train_envs: int = 16
    episode_steps: int = 3
    decimation: int = 40
    stats_beams: int = 1024
    failure_reward: float | None = None  # the training env's penalty for a failed solve; None = the plant's
    curriculum: CurriculumConf = field(default_factory=CurriculumConf)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: LEBTEvalConf = field(default_factory=LEBTEvalConf)
    ship_to: str | None = None
    ship_note: str | None = None


@dataclass
class GymDriftExperimentConf:
    """Pendulum-v1 (plant=gym) with a drifting g: DDPG, ES tuning a feedback law's gains, ES-DRL (the DDPG action
    plus ES's bounded residual), the law at its nominal gains and the do-nothing policy on the same episodes
    (esdrl.experiments.gym_drift)."""

    name: str = "gym_drift"
    seed: int = 0  # episode i starts from the plant's reset seeded seed + i
    tuning_seed: int = 1000  # the episodes the gains and ES values were chosen on: never reported
    tuning: bool = False  # true: run on tuning_seed, the study refuses it otherwise
    episodes: int = 20
    steps: int = 200
    controllers: list[str] = field(default_factory=lambda: ["drl", "es", "esdrl"])
    law: list[str] = field(default_factory=lambda: ["es"])  # controllers whose ES output is the law's gain offsets
    law_gains: list[float] = field(default_factory=lambda: [0.2, 10.0, 2.0])  # nominal (k_E, k_P, k_D)
    cos_switch: float = 0.8  # the law holds (PD) where cos φ ≥ this, pumps energy elsewhere
    pairs: list[list[str]] = field(
        default_factory=lambda: [
            ["es", "do_nothing"],
            ["esdrl", "do_nothing"],
            ["esdrl", "drl"],
            ["esdrl", "es"],
            ["es", "law"],
            ["drl", "do_nothing"],
        ]
    )
    actor: str = "checkpoints/gym/actor.pt"
    retrain: bool = False  # train the DDPG actor now (with ``train``) instead of loading ``actor``
    ship_to: str | None = None  # with retrain: save the actor and a manifest into this folder
    train_seed: int = 100
    train_envs: int = 4
    train: TrainConfig = field(default_factory=TrainConfig)

    def __post_init__(self):
        where = "GymDriftExperimentConf"
        _require(self.episodes >= 2, where, "episodes", self.episodes, "an integer ≥ 2 (intervals over episodes)")
        _require(self.steps >= 1, where, "steps", self.steps, "an integer ≥ 1")
        _require(len(self.controllers) >= 1, where, "controllers", list(self.controllers), "one or more names")
        _require(all(n in self.controllers for n in self.law), where, "law", list(self.law), "names of controllers")
        _require(len(self.law_gains) == 3, where, "law_gains", list(self.law_gains), "three gains (k_E, k_P, k_D)")
        _require(-1 < self.cos_switch < 1, where, "cos_switch", self.cos_switch, "a number in (-1, 1)")
        _require(all(len(p) == 2 for p in self.pairs), where, "pairs", list(self.pairs), "[a, b] name pairs")
        _require(self.train_envs >= 1, where, "train_envs", self.train_envs, "an integer ≥ 1")
        _require_fresh(self, where, "episodes", "experiment.tuning=true")
        _require(
            self.tuning or abs(self.seed - self.tuning_seed) >= self.episodes,
            where,
            "seed",
            self.seed,
            f"a seed whose episodes seed..seed+{self.episodes - 1} miss the tuning episodes "
            f"{self.tuning_seed}..{self.tuning_seed + self.episodes - 1}",
        )
