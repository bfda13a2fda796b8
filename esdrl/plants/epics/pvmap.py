"""The PV map: which process variables a machine plant writes (the magnet setpoints), which it reads (their
readbacks, the diagnostics it observes, the objective, a beam-loss status) and the limits every write must keep.

One file serves both ends: the soft IOC (:mod:`esdrl.plants.epics.ioc`) serves these names and the client plant
(:class:`esdrl.plants.epics.env.EPICSEnv`) reads and writes them, so pointing the plant at a real machine is a
new PV map, nothing else. A map is plain data (YAML or a dict)::

    prefix: "LEBT:"                      # prepended to every name below ("" for full names)
    magnets: 22                          # how many setpoints; "{i}" patterns count from 1
    setpoints: "Q{i:02d}:SET"            # a pattern or an explicit list of names
    readbacks: "Q{i:02d}:RBV"            # null: the plant reads the setpoints back
    setpoint_array: Q:SET_ALL            # optional: one waveform of every setpoint (one put instead of one each)
    readback_array: Q:RBV_ALL            # optional: one waveform of every readback (one get instead of one each)
    step_array: Q:STEP                   # optional: every setpoint and a request number; a write measures (below)
    readings: DIAG:READINGS              # optional: every reading of a measurement in one waveform (below)
    read_only: [0, 9]                    # magnets (0-based) another system owns: never written, still read
    observation: [DIAG:X, DIAG:Y, DIAG:XP, DIAG:YP]   # waveforms, stacked into "observation" (rows, points)
    objective: DIAG:REWARD               # what ES maximises ("diag", "objective")
    status: DIAG:BEAM_STATUS             # integer, 0 = beam transported; null: no status channel
    counter: DIAG:PULSE                  # increments with every new measurement (fresh data check); optional
    trigger: SIM:STEP                    # written to take one measurement (a triggered machine); optional
    reset: SIM:RESET                     # written to start an episode (simulated machines only); optional
    seed: SIM:SEED                       # the simulated machine's generator (simulated machines only); optional
    diagnostics: {diag.x_mean: DIAG:XMEAN}   # more tensordict keys (dotted) read every step
    limits: {low: 0.0, high: 6.0, ramp: null}   # per-magnet bounds (a number or one per magnet), max |step|

The array PVs, where the map names them, carry the magnets in the order of ``setpoints``: the client then writes
every setting in one put of ``setpoint_array`` (its read-only entries hold the setting read from the machine, and
the soft IOC ignores them) and reads the readbacks in one get of ``readback_array``; the scalar PVs stay in the
map (the client reads the setpoints from them at reset and after a reconnection).

The step exchange, where the map names ``step_array`` and ``readings``: ``step_array`` holds the magnets in the
order of ``setpoints`` and one more value, a request number; a write sets the writable magnets' setpoints
(read-only entries ignored) and, on a triggered machine, takes one measurement before it completes. A write of a
request number to ``trigger`` measures without a setpoint change. ``readings`` is one float64 waveform of every
reading of the latest measurement, laid out by :func:`readings_layout` (the request number the measurement
answers, the counter, the status, the objective, the readbacks, the diagnostics in map order, the observation rows);
the client subscribes to it, so one put and one monitor update carry a control step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from esdrl.errors import UserError

FIELDS = (
    "prefix",
    "magnets",
    "setpoints",
    "readbacks",
    "setpoint_array",
    "readback_array",
    "step_array",
    "readings",
    "read_only",
    "observation",
    "objective",
    "status",
    "counter",
    "trigger",
    "reset",
    "seed",
    "diagnostics",
    "limits",
)
LIMIT_FIELDS = ("low", "high", "ramp")


class PVMapError(UserError, ValueError):
    """A PV map that no plant could use (an unknown field, a duplicate name, bad limits), named by its field."""


@dataclass(frozen=True)
class Limits:
    """What any write to the magnets must keep: ``low[i] ≤ setpoint[i] ≤ high[i]`` and, with ``ramp``,
    ``|setpoint[i] − previous[i]| ≤ ramp[i]`` per control step (``None``: no ramp limit)."""

    low: tuple[float, ...]
    high: tuple[float, ...]
    ramp: tuple[float, ...] | None = None


@dataclass(frozen=True)
class PVMap:
    """A validated PV map (module docstring); every name here already carries the prefix."""

    setpoints: tuple[str, ...]
    readbacks: tuple[str, ...] | None
    observation: tuple[str, ...]
    objective: str
    limits: Limits
    read_only: tuple[int, ...] = ()
    status: str | None = None
    counter: str | None = None
    trigger: str | None = None
    reset: str | None = None
    seed: str | None = None
    diagnostics: dict[str, str] = field(default_factory=dict)
    prefix: str = ""
    setpoint_array: str | None = None
    readback_array: str | None = None
    step_array: str | None = None
    readings: str | None = None

    @property
    def n_magnets(self) -> int:
        return len(self.setpoints)

    @property
    def writable(self) -> tuple[int, ...]:
        """The magnets the plant writes (all but ``read_only``)."""
        return tuple(i for i in range(self.n_magnets) if i not in self.read_only)

    def reads(self) -> tuple[str, ...]:
        """Every PV read each step, in a fixed order (the readback array instead of the readbacks, if named)."""
        names = [self.readback_array] if self.readback_array else list(self.readbacks or self.setpoints)
        names += list(self.observation) + [self.objective]
        names += [n for n in (self.status, self.counter) if n] + list(self.diagnostics.values())
        return tuple(names)

    def all_names(self) -> tuple[str, ...]:
        """Every PV the map names (each once)."""
        extra = [
            n for n in (self.trigger, self.reset, self.seed, self.setpoint_array, self.step_array, self.readings) if n
        ]
        return tuple(dict.fromkeys((*self.setpoints, *self.reads(), *extra)))

    def with_prefix(self, prefix: str) -> PVMap:
        """The same map under another prefix (several IOCs side by side)."""
        return build_pv_map({**self.raw(), "prefix": prefix})

    def raw(self) -> dict[str, Any]:
        """The map as plain data without its prefix (``build_pv_map(raw())`` is this map)."""
        strip = lambda name: name[len(self.prefix) :] if name is not None else None  # noqa: E731
        return {
            "prefix": self.prefix,
            "magnets": self.n_magnets,
            "setpoints": [strip(n) for n in self.setpoints],
            "readbacks": None if self.readbacks is None else [strip(n) for n in self.readbacks],
            "setpoint_array": strip(self.setpoint_array),
            "readback_array": strip(self.readback_array),
            "step_array": strip(self.step_array),
            "readings": strip(self.readings),
            "read_only": list(self.read_only),
            "observation": [strip(n) for n in self.observation],
            "objective": strip(self.objective),
            "status": strip(self.status),
            "counter": strip(self.counter),
            "trigger": strip(self.trigger),
            "reset": strip(self.reset),
            "seed": strip(self.seed),
            "diagnostics": {k: strip(v) for k, v in self.diagnostics.items()},
            "limits": {
                "low": list(self.limits.low),
                "high": list(self.limits.high),
                "ramp": None if self.limits.ramp is None else list(self.limits.ramp),
            },
        }


def _fail(name: str, value: Any, allowed: str) -> PVMapError:
    return PVMapError(f"pv_map.{name}={value!r} is invalid; allowed: {allowed}")


def _names(raw: dict, name: str, count: int | None, prefix: str) -> tuple[str, ...]:
    value = raw.get(name)
    if isinstance(value, str) and "{i" in value:
        if count is None:
            raise _fail(name, value, "a list of names, or a pattern with pv_map.magnets set")
        try:
            names = [value.format(i=i) for i in range(1, count + 1)]
        except (KeyError, ValueError, IndexError) as err:
            raise _fail(name, value, f"a str.format pattern of {{i}} (Q{{i:02d}}:SET) ({err})") from None
    elif isinstance(value, (list, tuple)) and value and all(isinstance(v, str) and v for v in value):
        names = list(value)
    else:
        raise _fail(name, value, "a non-empty list of PV names or a pattern with {i}")
    if count is not None and len(names) != count:
        raise _fail(name, value, f"{count} names (pv_map.magnets)")
    return tuple(prefix + n for n in names)


def _one(raw: dict, name: str, prefix: str, required: bool = False) -> str | None:
    value = raw.get(name)
    if value is None and not required:
        return None
    if not isinstance(value, str) or not value:
        raise _fail(name, value, "a PV name" + ("" if required else " or null"))
    return prefix + value


def _per_magnet(value: Any, name: str, n: int, positive: bool = False) -> tuple[float, ...]:
    values = list(value) if isinstance(value, (list, tuple)) else [value] * n
    ok = len(values) == n and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values
    )
    if not ok or (positive and any(v <= 0 for v in values)):
        allowed = "a finite number" + (" > 0" if positive else "") + f" or a list of {n} of them"
        raise _fail(f"limits.{name}", value, allowed)
    return tuple(float(v) for v in values)


def build_pv_map(raw: dict[str, Any]) -> PVMap:
    """Check ``raw`` (module docstring) and return its :class:`PVMap`; a :class:`PVMapError` names the first bad
    field: an unknown field, a missing or duplicate name, a length that does not match ``magnets``, limits that
    are not finite or not ``low < high``, a ramp ≤ 0, a read-only index outside the magnets."""
    if not isinstance(raw, dict):
        raise PVMapError(f"pv_map={raw!r} is invalid; allowed: a mapping with fields {', '.join(FIELDS)}")
    unknown = sorted(set(raw) - set(FIELDS))
    if unknown:
        raise PVMapError(f"pv_map.{unknown[0]} is not a field of a PV map; allowed: {', '.join(FIELDS)}")
    prefix = raw.get("prefix") or ""
    if not isinstance(prefix, str):
        raise _fail("prefix", prefix, "a string")
    count = raw.get("magnets")
    if count is not None and (not isinstance(count, int) or isinstance(count, bool) or count < 1):
        raise _fail("magnets", count, "an integer ≥ 1")
    setpoints = _names(raw, "setpoints", count, prefix)
    n = len(setpoints)
    readbacks = None if raw.get("readbacks") is None else _names(raw, "readbacks", n, prefix)
    observation = _names(raw, "observation", None, prefix)
    read_only = raw.get("read_only") or []
    if not isinstance(read_only, (list, tuple)) or any(
        not isinstance(i, int) or isinstance(i, bool) or not 0 <= i < n for i in read_only
    ):
        raise _fail("read_only", read_only, f"a list of magnet indices in [0, {n})")
    if len(set(read_only)) != len(read_only) or len(read_only) == n:
        raise _fail("read_only", read_only, "distinct indices leaving at least one magnet to write")
    diagnostics = raw.get("diagnostics") or {}
    if not isinstance(diagnostics, dict):
        raise _fail("diagnostics", diagnostics, "a mapping of tensordict keys (diag.x_mean) to PV names")
    for key, value in diagnostics.items():
        parts = str(key).split(".")
        if not all(p.isidentifier() for p in parts):
            raise _fail(f"diagnostics.{key}", value, "a dotted tensordict key of identifiers (diag.x_mean)")
        if not isinstance(value, str) or not value:
            raise _fail(f"diagnostics.{key}", value, "a PV name")
    limits = raw.get("limits")
    if not isinstance(limits, dict) or "low" not in limits or "high" not in limits:
        raise _fail("limits", limits, "a mapping with low, high (and optionally ramp)")
    bad = sorted(set(limits) - set(LIMIT_FIELDS))
    if bad:
        raise PVMapError(f"pv_map.limits.{bad[0]} is not a field of the limits; allowed: {', '.join(LIMIT_FIELDS)}")
    low, high = _per_magnet(limits["low"], "low", n), _per_magnet(limits["high"], "high", n)
    for i, (lo, hi) in enumerate(zip(low, high)):
        if not lo < hi:
            raise _fail("limits", {"low": lo, "high": hi}, f"low < high for every magnet (magnet {i}: {setpoints[i]})")
    ramp = None if limits.get("ramp") is None else _per_magnet(limits["ramp"], "ramp", n, positive=True)
    pv_map = PVMap(
        setpoints=setpoints,
        readbacks=readbacks,
        observation=observation,
        objective=_one(raw, "objective", prefix, required=True),
        limits=Limits(low, high, ramp),
        read_only=tuple(read_only),
        status=_one(raw, "status", prefix),
        counter=_one(raw, "counter", prefix),
        trigger=_one(raw, "trigger", prefix),
        reset=_one(raw, "reset", prefix),
        seed=_one(raw, "seed", prefix),
        diagnostics={str(k): prefix + v for k, v in diagnostics.items()},
        prefix=prefix,
        setpoint_array=_one(raw, "setpoint_array", prefix),
        readback_array=_one(raw, "readback_array", prefix),
        step_array=_one(raw, "step_array", prefix),
        readings=_one(raw, "readings", prefix),
    )
    if (pv_map.step_array is None) != (pv_map.readings is None):
        named = "step_array" if pv_map.step_array else "readings"
        raise _fail(named, getattr(pv_map, named), "named together with pv_map.step_array and pv_map.readings")
    roles = [
        *(("setpoints", s) for s in setpoints),
        *(("readbacks", s) for s in readbacks or ()),
        *(("observation", s) for s in observation),
        *(
            (role, getattr(pv_map, role))
            for role in (
                "setpoint_array",
                "readback_array",
                "step_array",
                "readings",
                "objective",
                "status",
                "counter",
                "trigger",
                "reset",
                "seed",
            )
        ),
        *((f"diagnostics.{k}", v) for k, v in pv_map.diagnostics.items()),
    ]
    seen: dict[str, str] = {}
    for role, name in roles:
        if name is None:
            continue
        if name in seen:
            raise _fail(role, name, f"a name not used elsewhere in the map (also pv_map.{seen[name]})")
        seen[name] = role
    return pv_map


READINGS_HEADER = ("request", "counter", "status", "objective")


def readings_layout(pv_map: PVMap, points: int, sizes: dict[str, int]) -> dict[str, slice]:
    """Where each reading lies in the ``readings`` waveform: the header (:data:`READINGS_HEADER`, one value each),
    ``"readback"`` (one per magnet), each diagnostic key (``sizes[key]`` values) and each observation PV
    (``points`` values), in that order."""
    out, at = {}, 0
    parts = [(name, 1) for name in READINGS_HEADER] + [("readback", pv_map.n_magnets)]
    parts += [(key, int(sizes[key])) for key in pv_map.diagnostics] + [
        (name, int(points)) for name in pv_map.observation
    ]
    for name, size in parts:
        out[name] = slice(at, at + size)
        at += size
    return out


def load_pv_map(source: str | Path | dict | PVMap, prefix: str | None = None) -> PVMap:
    """A :class:`PVMap` from a YAML file (its ``pvs`` section if it has one: an IOC config file), a mapping or a
    map; ``prefix`` (if not None) replaces the map's prefix."""
    if isinstance(source, PVMap):
        pv_map = source
    else:
        if isinstance(source, (str, Path)):
            path = Path(source)
            if not path.is_file():
                raise PVMapError(f"pv_map={str(source)!r} is invalid; allowed: an existing YAML file or a mapping")
            try:
                raw = yaml.safe_load(path.read_text())
            except yaml.YAMLError as err:
                raise PVMapError(f"pv_map={str(source)!r}: not valid YAML ({err})") from None
        else:
            raw = dict(source)
        if isinstance(raw, dict) and "pvs" in raw:
            raw = raw["pvs"]
        pv_map = build_pv_map(dict(raw) if isinstance(raw, dict) else raw)
    return pv_map if prefix is None else pv_map.with_prefix(prefix)
