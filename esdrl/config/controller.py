"""Schema of the controller group (``conf/controller/``): bounded ES's parameters and the named supervisors that make
the paper's controllers, with the one table of supervisor kinds."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING

from esdrl import keys
from esdrl.config.checks import _require
from esdrl.hparams import ES_WHEN, HANDBACKS, MIXES, ESConfig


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
