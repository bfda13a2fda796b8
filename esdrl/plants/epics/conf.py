"""Typed configs of the machine plant (``plant=epics``: :class:`EPICSPlantConf`, the schema of
``conf/plant/epics.yaml``, checked in ``__post_init__`` with a structured :class:`~esdrl.errors.ConfigError`, so
validation names ``plant.<field>``) and of the soft IOC (``conf/ioc/*.yaml``: :class:`IOCConf`, whose ``validate``
raises :class:`EPICSConfigError` naming the field and what is allowed). No torch here: the config package reads
the plant's schema from this module."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from esdrl.errors import ConfigError, require

ACTION_MODES = ("absolute", "relative")
REFERENCES = ("readback", "setpoint")
ON_DISCONNECT = ("wait", "raise")
HOSTILE = ("none", "nan_readback", "stuck_readback", "nan_objective", "nan_observation")


class EPICSConfigError(ConfigError):
    """An IOC config value (or the plant's batch) no run could honour, named by its field."""


def _require(ok: bool, where: str, name: str, value: Any, allowed: str) -> None:
    if not ok:
        raise EPICSConfigError(f"{where}.{name}={value!r} is invalid; allowed: {allowed}")


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


@dataclass
class EPICSPlantConf:
    """The machine plant (``esdrl.plants.epics.env.EPICSEnv`` arguments).

    ``pv_map`` is a PV-map file (an IOC config's ``pvs`` section is read) or an inline mapping; ``prefix`` replaces
    its prefix. ``address_list`` (``host[:port]`` entries) and ``server_port`` set ``EPICS_CA_ADDR_LIST`` (with
    ``EPICS_CA_AUTO_ADDR_LIST=NO``) and ``EPICS_CA_SERVER_PORT`` for this process; null keeps the environment's.
    """

    _target_: str = "esdrl.plants.epics.env.EPICSEnv"
    pv_map: Any = "conf/ioc/lebt.yaml"
    prefix: str | None = None
    address_list: list[str] | None = None
    server_port: int | None = None
    action_mode: str = "relative"  # relative: Q(t+1) = Q(0) + u, Q(0) read from the machine at reset
    relative_range: float = 1.0
    reference: str = "readback"  # Q(0): the readbacks (the field in force) or the setpoints at reset
    connect_timeout: float = 5.0  # s, to find and connect every PV
    io_timeout: float = 2.0  # s, for one batch of puts or gets (and a triggered measurement)
    reconnect_timeout: float = 30.0  # s to wait for a lost machine before giving up
    on_disconnect: str = "wait"  # wait: hold, wait up to reconnect_timeout, resume; raise: stop at once
    step_period: float = 0.0  # s, the least time between two control steps (0: as fast as the machine answers)
    failure_objective: float = -1.0  # the objective of a failed or faulty step (the worst)
    readback_tolerance: float | None = None  # |readback - setpoint| above this for stuck_steps steps: a fault
    stuck_steps: int = 3
    max_steps: int | None = None

    def __post_init__(self) -> None:
        where = "EPICSPlantConf"
        require(self.pv_map is not None, where, "pv_map", self.pv_map, "a PV-map file or a mapping")
        require(self.action_mode in ACTION_MODES, where, "action_mode", self.action_mode, str(ACTION_MODES))
        require(self.reference in REFERENCES, where, "reference", self.reference, str(REFERENCES))
        require(self.on_disconnect in ON_DISCONNECT, where, "on_disconnect", self.on_disconnect, str(ON_DISCONNECT))
        require(
            _finite(self.relative_range) and self.relative_range > 0,
            where,
            "relative_range",
            self.relative_range,
            "> 0",
        )
        for name in ("connect_timeout", "io_timeout"):
            value = getattr(self, name)
            require(_finite(value) and value > 0, where, name, value, "a time > 0 [s]")
        for name in ("reconnect_timeout", "step_period"):
            value = getattr(self, name)
            require(_finite(value) and value >= 0, where, name, value, "a time ≥ 0 [s]")
        require(_finite(self.failure_objective), where, "failure_objective", self.failure_objective, "finite")
        tol = self.readback_tolerance
        require(tol is None or (_finite(tol) and tol > 0), where, "readback_tolerance", tol, "> 0 or null")
        require(
            isinstance(self.stuck_steps, int) and self.stuck_steps >= 1,
            where,
            "stuck_steps",
            self.stuck_steps,
            "an integer ≥ 1",
        )
        require(self.max_steps is None or self.max_steps >= 1, where, "max_steps", self.max_steps, "≥ 1 or null")
        require(
            self.server_port is None or (isinstance(self.server_port, int) and 0 < self.server_port < 65536),
            where,
            "server_port",
            self.server_port,
            "a UDP port in [1, 65535] or null",
        )
        require(
            self.address_list is None or all(isinstance(a, str) and a for a in self.address_list),
            where,
            "address_list",
            self.address_list,
            "a list of host[:port] strings or null",
        )

    def validate(self) -> EPICSPlantConf:
        """The checks of ``__post_init__`` again (after fields were changed in place)."""
        self.__post_init__()
        return self


@dataclass
class MachineConf:
    """The simulated machine inside the soft IOC: a plant in absolute actions (``plant``, a ``_target_`` node,
    built with one env) and its time variation (``transforms``, ``_target_`` nodes in order), run by the IOC and
    invisible to the client.

    ``readback_key`` is the plant's key of the setting in force (served as the readbacks). ``lag`` ∈ [0, 1): the
    field follows the setpoint by a first-order lag, field ← field + (1 − lag)·(setpoint − field) per step (0: at
    once); ``noise``: N(0, noise) added to each readback (not to the field). ``period`` > 0: the machine measures on
    its own clock every ``period`` s (the trigger is then ignored); 0: one measurement per trigger write.
    ``hostile`` makes the IOC misbehave on purpose (tests of the client): ``nan_readback``, ``stuck_readback``
    (magnet ``hostile_magnet``'s readback frozen), ``nan_objective``, ``nan_observation``.
    """

    plant: dict[str, Any] = field(
        default_factory=lambda: {"_target_": "esdrl.plants.lebt.env.LEBTEnv", "action_mode": "absolute"}
    )
    transforms: dict[str, Any] = field(default_factory=dict)
    readback_key: str = "plant.setting"
    seed: int = 0
    lag: float = 0.0
    noise: float = 0.0
    period: float = 0.0
    hostile: str = "none"
    hostile_magnet: int = 1
    hostile_after: int = 0  # the misbehaviour starts after this many measurements

    def validate(self) -> MachineConf:
        where = "machine"
        _require(
            isinstance(self.plant, dict) and "_target_" in self.plant, where, "plant", self.plant, "a _target_ node"
        )
        _require(isinstance(self.transforms, dict), where, "transforms", self.transforms, "a mapping of _target_ nodes")
        for name, node in self.transforms.items():
            _require(
                isinstance(node, dict) and "_target_" in node, where, f"transforms.{name}", node, "a _target_ node"
            )
        _require(_finite(self.lag) and 0 <= self.lag < 1, where, "lag", self.lag, "a number in [0, 1)")
        _require(_finite(self.noise) and self.noise >= 0, where, "noise", self.noise, "a standard deviation ≥ 0")
        _require(_finite(self.period) and self.period >= 0, where, "period", self.period, "a time ≥ 0 [s]")
        _require(self.hostile in HOSTILE, where, "hostile", self.hostile, str(HOSTILE))
        _require(self.hostile_after >= 0, where, "hostile_after", self.hostile_after, "an integer ≥ 0")
        return self


@dataclass
class IOCConf:
    """A soft IOC's config file: the PV map it serves (``pvs``) and the machine behind it (``machine``)."""

    pvs: dict[str, Any]
    machine: MachineConf = field(default_factory=MachineConf)

    @classmethod
    def from_dict(cls, raw: dict[str, Any], where: str = "ioc") -> IOCConf:
        if not isinstance(raw, dict) or "pvs" not in raw:
            raise EPICSConfigError(f"{where}: an IOC config needs a pvs section (the PV map) and a machine section")
        unknown = sorted(set(raw) - {"pvs", "machine"})
        if unknown:
            raise EPICSConfigError(f"{where}.{unknown[0]} is not a field of an IOC config; allowed: pvs, machine")
        machine = dict(raw.get("machine") or {})
        names = {f.name for f in fields(MachineConf)}
        bad = sorted(set(machine) - names)
        if bad:
            raise EPICSConfigError(f"{where}.machine.{bad[0]} is not a field; allowed: {', '.join(sorted(names))}")
        return cls(pvs=dict(raw["pvs"]), machine=MachineConf(**machine).validate())

    @classmethod
    def load(cls, path: str | Path) -> IOCConf:
        path = Path(path)
        if not path.is_file():
            raise EPICSConfigError(f"ioc config {str(path)!r} is invalid; allowed: an existing YAML file")
        return cls.from_dict(yaml.safe_load(path.read_text()), where=str(path))
