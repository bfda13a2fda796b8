"""Hyperparameter dataclasses of the runtime objects (bounded ES, networks, DDPG, replay, training loop).

They hold and check plain values only, so this module imports neither torch nor TensorDict/TorchRL: the Hydra
schemas in :mod:`esdrl.config` extend them, and the CLI composes a config (``esdrl --help``, ``--cfg job``)
without paying for those imports. The modules that use them re-export them under their old names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING

from esdrl.errors import ConfigError

FORMS = ("feedback", "parameter")
NONFINITE_POLICIES = ("raise", "hold")
COST_NORMS = ("fixed", "running")
AMPLITUDES = ("constant", "adaptive", "decay")
AMP_GAINS = (0.0, 0.5, 1.0)  # exponents p of the gain schedule k·A^p: A^p exactly (√ is correctly rounded)


@dataclass
class ESConfig:
    """Parameters of bounded ES (paper notation).

    Attributes:
        n_params: number of tuned parameters / control inputs.
        alpha: dither amplitude parameter α > 0.
        omega: base dither frequency ω [rad/s] > 0.
        k: feedback gain k > 0.
        dt: control interval Δt [s] > 0 (the dither clock is t = n·Δt).
        form: ``"feedback"`` or ``"parameter"``.
        maximize: climb the cost (s = −1) instead of descending it.
        ratios: explicit r_i, or ``None`` for :func:`esdrl.control.es.dither_ratios` with ``spread``, ``r_min``,
        ``r_max``.
        low, high: per-parameter (or scalar) bounds on θ / u; ``None`` for unbounded.
        cost_offset, cost_scale: the cost is normalised as y = (cost − offset) / scale before use.
        on_nonfinite: ``"raise"`` (default) or ``"hold"`` — keep θ (feedback form: u = 0) for envs whose cost
            is not finite, and flag them in ``("es", "cost_ok")``.

    Options beyond the paper's rule (their defaults give the paper's rule; see :mod:`esdrl.control.es_adaptive`):
        alpha_scale: one factor per parameter, α_i = α·alpha_scale[i]; ``None`` for all 1.
        normalize: measure each step in units of the parameter's half-range (high − low)/2 (finite bounds).
        alpha_total: α is the dither power of all n parameters together, α_i = α·alpha_scale[i]/n: the dither's
            loss near the optimum (∝ Σ_i α_i) and each tuned value then carry over to another number of parameters.
        cost_norm: ``"fixed"`` (cost_offset, cost_scale) or ``"running"`` — y = (cost − m)/max(s, cost_scale_min)
            with m, s running mean and mean absolute deviation of the cost at rate ``cost_rate``.
        amplitude: ``"constant"``, ``"adaptive"`` (amp_min + (amp_max − amp_min)·σ(amp_sensitivity·(|c̄ −
            amp_target| − amp_midpoint)), c̄ the cost averaged at rate ``amp_rate``) or ``"decay"``
            (amp_max·amp_decay^n, floored at amp_min): a factor on the dither, always in [amp_min, amp_max].
        amp_gain: exponent p ∈ {0, ½, 1} of a gain schedule that follows the amplitude factor — the phase gain
            becomes k·A(t)^p (0: k constant, the default): with p > 0 the gain falls with the dither near the
            target and the noise-driven wander about the optimum falls with it (its variance grows with k). Where
            A(t)^p > 1 (far from the target, amp_max > 1) the gain is above k: on a noisier plant than the one k was
            tuned on this can lose the optimum, and ``amp_gain: 0`` is the safer choice there. With
            ``amplitude: adaptive`` and ``amp_rate`` near 1 the phase k·y·A(c)^p can stop rising before the target,
            and ES settles there (BoundedES warns); ``cost_offset: amp_target`` keeps it rising.
    """

    n_params: int = MISSING
    alpha: float = 1.0
    omega: float = 400.0
    k: float = 5.0
    dt: float = 1e-3
    form: str = "feedback"
    maximize: bool = True
    ratios: list[float] | None = None
    spread: str = "linear"
    r_min: float = 1.0
    r_max: float = 1.75
    low: Any = None  # a scalar or one value per parameter
    high: Any = None
    cost_offset: float = 0.0
    cost_scale: float = 1.0
    on_nonfinite: str = "raise"
    alpha_scale: list[float] | None = None
    normalize: bool = False
    alpha_total: bool = False
    cost_norm: str = "fixed"
    cost_rate: float = 0.01
    cost_scale_min: float = 1e-6
    amplitude: str = "constant"
    amp_min: float = 0.1
    amp_max: float = 1.0
    amp_target: float = 0.0
    amp_midpoint: float = 0.3
    amp_sensitivity: float = 7.0
    amp_rate: float = 1.0
    amp_decay: float = 0.999
    amp_gain: float = 0.0

    def __post_init__(self):
        def need(ok: bool, field: str, allowed: str):
            if not ok:
                raise ConfigError(owner="BoundedES", field=field, value=getattr(self, field), allowed=f"{allowed}")

        need(int(self.n_params) >= 1, "n_params", "an integer ≥ 1")
        for name in ("alpha", "omega", "k", "dt", "cost_scale"):
            value = getattr(self, name)
            need(isinstance(value, (int, float)) and math.isfinite(value) and value > 0, name, "a finite number > 0")
        need(self.form in FORMS, "form", f"one of {FORMS}")
        need(self.on_nonfinite in NONFINITE_POLICIES, "on_nonfinite", f"one of {NONFINITE_POLICIES}")
        need(math.isfinite(self.cost_offset), "cost_offset", "a finite number")
        if self.ratios is not None:
            r = list(self.ratios)
            need(len(r) == self.n_params, "ratios", f"{self.n_params} values")
            need(all(x > 0 for x in r), "ratios", "positive values")
            need(len(set(r)) == len(r), "ratios", "pairwise distinct values (ω_i ≠ ω_j)")
        if self.alpha_scale is not None:
            a = list(self.alpha_scale)
            need(
                len(a) == self.n_params and all(math.isfinite(x) and x > 0 for x in a),
                "alpha_scale",
                f"{self.n_params} finite values > 0, or None",
            )
        need(self.cost_norm in COST_NORMS, "cost_norm", f"one of {COST_NORMS}")
        need(self.amplitude in AMPLITUDES, "amplitude", f"one of {AMPLITUDES}")
        for name in ("cost_rate", "amp_rate", "amp_decay"):
            need(0 < getattr(self, name) <= 1, name, "a number in (0, 1]")
        for name in ("cost_scale_min", "amp_min", "amp_sensitivity"):
            need(math.isfinite(getattr(self, name)) and getattr(self, name) > 0, name, "a finite number > 0")
        need(
            math.isfinite(self.amp_max) and self.amp_max >= self.amp_min,
            "amp_max",
            f"a finite number ≥ amp_min={self.amp_min}",
        )
        for name in ("amp_target", "amp_midpoint"):
            need(math.isfinite(getattr(self, name)), name, "a finite number")
        need(self.amp_gain in AMP_GAINS, "amp_gain", f"one of {AMP_GAINS}")
        need(
            self.amp_gain == 0 or self.amplitude != "constant",
            "amp_gain",
            "0 with amplitude='constant' (the gain follows an amplitude schedule)",
        )


HIDDEN_DTYPES = ("float32", "bfloat16")


@dataclass
class NetworkConfig:
    """Hidden layers: ``depth`` × ``width`` units, each followed by LayerNorm (the paper's; ``layer_norm=False``
    gives the plain Linear → ReLU MLP of e.g. stable-baselines3) and ReLU.

    ``hidden_dtype``: ``"float32"`` (default) or ``"bfloat16"`` — the hidden layers' matrix products run in
    bfloat16 under CPU autocast (about half the time on a CPU with AVX512-BF16) while the weights, the
    optimiser and the output head stay float32, so Q and the action keep float32 resolution.
    """

    width: int = 512
    depth: int = 3
    layer_norm: bool = True
    hidden_dtype: str = "float32"

    def __post_init__(self):
        for name in ("width", "depth"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(
                    owner="NetworkConfig", field=name, value=getattr(self, name), allowed="an integer ≥ 1"
                )
        if self.hidden_dtype not in HIDDEN_DTYPES:
            raise ConfigError(
                owner="NetworkConfig", field="hidden_dtype", value=self.hidden_dtype, allowed=f"{HIDDEN_DTYPES}"
            )


@dataclass
class DDPGConfig:
    """The paper's "DDPG training hyperparameters" table (presets in ``conf/agent/``).

    ``noise_sigma`` is the std of the Gaussian exploration noise N(0, σ) per action, in units of the action's
    half-range (the actor's tanh output), so σ = 0.1 means 10 % of each actuator's range / 2.
    ``action_l2`` (not in the paper; 0 = plain DDPG) adds λ·mean(tanh output²) to the actor loss, as OpenAI
    baselines' DDPG for the Fetch tasks does (λ = 1): it keeps the actor off the tanh bounds, where the critic
    extrapolates and overestimates.
    ``held_l2`` (not in the paper; 0 = off) adds λ_h·mean over batch and components of 1[i held]·(tanh output_i)² for
    the action components the env currently holds (Phase I's held quads, :attr:`DDPGAgent.active_actions`): the env
    overrides them, so the critic never sees the actor's value there and, unpenalised, those outputs drift anywhere
    and are applied as they are once the hold lifts (Phase II).
    ``obs_norm`` (not in the paper): actor and critic see s normalised by running statistics of the stored
    observations and clipped to ±``obs_clip`` (:mod:`esdrl.training.normalization`); ``random_eps`` (not in the
    paper): probability of a uniformly random exploratory action (:mod:`esdrl.training.exploration`). Both are
    the HER recipe for the Fetch tasks (baselines: clip 5, ε = 0.3); 0/false is the paper's DDPG.
    """

    gamma: float = 0.99
    actor_lr: float = 1e-5
    critic_lr: float = 1e-4
    batch_size: int = 128
    tau: float = 0.005
    noise_sigma: float = 0.1
    action_l2: float = 0.0
    held_l2: float = 0.0
    obs_norm: bool = False
    obs_clip: float = 5.0
    random_eps: float = 0.0
    network: NetworkConfig = field(default_factory=NetworkConfig)

    def __post_init__(self):
        checks = {
            "gamma": 0 <= self.gamma < 1,
            "actor_lr": self.actor_lr > 0,
            "critic_lr": self.critic_lr > 0,
            "batch_size": int(self.batch_size) >= 1,
            "tau": 0 < self.tau <= 1,
            "noise_sigma": self.noise_sigma >= 0 and math.isfinite(self.noise_sigma),
            "action_l2": self.action_l2 >= 0 and math.isfinite(self.action_l2),
            "held_l2": self.held_l2 >= 0 and math.isfinite(self.held_l2),
            "obs_clip": self.obs_clip > 0 and math.isfinite(self.obs_clip),
            "random_eps": 0 <= self.random_eps <= 1,
        }
        allowed = {
            "gamma": "[0, 1)",
            "tau": "(0, 1]",
            "noise_sigma": "≥ 0",
            "batch_size": "≥ 1",
            "action_l2": "≥ 0",
            "held_l2": "≥ 0",
            "obs_clip": "a finite number > 0",
            "random_eps": "[0, 1]",
        }
        for name, ok in checks.items():
            if not ok:
                raise ConfigError(
                    owner="DDPGConfig", field=name, value=getattr(self, name), allowed=f"{allowed.get(name, '> 0')}"
                )


STORAGES = ("tensor", "memmap")
HER_STRATEGIES = ("future", "final", "episode", "random")


@dataclass
class ReplayConfig:
    """``storage``: ``"tensor"`` (RAM, ``LazyTensorStorage``) or ``"memmap"`` (disk-backed, ``LazyMemmapStorage``).

    ``her_ratio``: fraction of each sampled batch whose goal is replaced by one the episode achieved (0: plain
    uniform replay, the paper's DDPG); ``her_strategy``: where that goal comes from (TorchRL's strategies).
    """

    size: int = 1_000_000
    storage: str = "tensor"
    her_ratio: float = 0.0
    her_strategy: str = "future"

    def __post_init__(self):
        if int(self.size) < 1:
            raise ConfigError(owner="ReplayConfig", field="size", value=self.size, allowed="an integer ≥ 1")
        if self.storage not in STORAGES:
            raise ConfigError(owner="ReplayConfig", field="storage", value=self.storage, allowed=f"one of {STORAGES}")
        if not 0.0 <= self.her_ratio <= 1.0:
            raise ConfigError(
                owner="ReplayConfig", field="her_ratio", value=self.her_ratio, allowed="a number in [0, 1]"
            )
        if self.her_strategy not in HER_STRATEGIES:
            raise ConfigError(
                owner="ReplayConfig", field="her_strategy", value=self.her_strategy, allowed=f"one of {HER_STRATEGIES}"
            )


COLLECTIONS = ("sync", "pipelined")

ES_WHEN = ("above", "below")
"""When a threshold supervisor (:class:`esdrl.control.supervisors.Threshold`) hands over to ES: a watched value
at or above its threshold, or at or below it."""
MIXES = ("switch", "residual")
"""How a hybrid combines RL's and ES's actions (``esdrl.control.hybrid.Mixer``): the paper's switch (eq. ESRL), or
ES as a bounded residual on RL where the supervisor hands over."""
HANDBACKS = ("safe", "better")
"""How the predictive supervisor returns from ES to RL (``Predictive``): as soon as u_RL is predicted safe, or
only once it is also predicted better than the setting in force."""


@dataclass
class TrainConfig:
    """Budget and cadence of one training run (frames are env steps summed over the batch of envs).

    ``updates_per_batch``: gradient updates after each collected batch; ``None`` means one per env step.
    ``checkpoint_every``: frames between checkpoints (0: only at the end).
    ``collection``: ``"sync"`` or ``"pipelined"`` (module docstring; pipelined needs an env factory).
    """

    total_frames: int = 20_000
    frames_per_batch: int = 100
    init_random_frames: int = 1_000
    updates_per_batch: int | None = None
    checkpoint_every: int = 5_000
    progress: bool = True
    collection: str = "sync"

    def __post_init__(self):
        for name, low in (
            ("total_frames", 1),
            ("frames_per_batch", 1),
            ("init_random_frames", 0),
            ("checkpoint_every", 0),
        ):
            if int(getattr(self, name)) < low:
                raise ConfigError(
                    owner="TrainConfig", field=name, value=getattr(self, name), allowed=f"an integer ≥ {low}"
                )
        if int(self.init_random_frames) >= int(self.total_frames):
            raise ConfigError(
                owner="TrainConfig",
                field="init_random_frames",
                value=self.init_random_frames,
                allowed=f"fewer than total_frames = {self.total_frames} (the random warm-up would take the whole "
                "budget, no gradient update would run and an untrained actor would be reported)",
            )
        if self.collection not in COLLECTIONS:
            raise ConfigError(owner="TrainConfig", field="collection", value=self.collection, allowed=f"{COLLECTIONS}")
        if self.updates_per_batch is not None and int(self.updates_per_batch) < 0:
            raise ConfigError(
                owner="TrainConfig", field="updates_per_batch", value=self.updates_per_batch, allowed="≥ 0 or null"
            )
