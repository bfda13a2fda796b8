"""A machine over EPICS Channel Access as a TorchRL env (``plant=epics``): one machine (batch 1), driven through
the PVs of a PV map (:mod:`esdrl.plants.epics.pvmap`).

One control step writes the magnet setpoints, takes one measurement (a write to the trigger PV, or the next
change of the measurement counter on a free-running machine), and reads the readbacks, the diagnostics it
observes, the objective and the beam-loss status in one batch. It keeps the plant contract
(``esdrl/plants/contract.py``): ``"observation"`` (the diagnostic waveforms stacked, rows × points),
``("diag", "objective")``, ``("diag", "status")``, ``("plant", "setting")`` (the readbacks: the field in force),
``("plant", "applied_action")`` (the action that reproduces it) and ``("plant", "initial_setting")`` Q(0).
Where the PV map names array PVs (``setpoint_array``, ``readback_array``) the setpoints go out in one put and the
readbacks come back in one get, instead of one PV per magnet.

Actions are absolute setpoints or, as the LEBT's, relative to the setting read from the machine at reset:
Q(t+1) = Q(0) + û (the paper's runtime law). Before anything is written the request goes through the client's
limits (:class:`~esdrl.plants.epics.limits.SetpointGuard`): a non-finite action writes nothing (status 4, the
last good setting stays in force), every magnet is clipped into its limits and, with a ramp limit, each change to
±ramp per step. Read-only magnets (another system's) are read, never written.

Faults. A PV that does not answer in ``io_timeout`` or disconnects (the IOC killed or paused) stops the step
before anything more is written: the machine keeps the last good setting, one warning names the PV, and with
``on_disconnect="wait"`` the step resumes when the machine answers again (within ``reconnect_timeout``), else
:class:`MachineLost` stops the run. A non-finite readback, objective or observation is a faulty reading
(status 10, the worst objective, the observation's non-finite points zeroed): nothing non-finite leaves the plant.
With ``readback_tolerance`` a readback that stays further than that from its setpoint for ``stuck_steps`` steps
is a stuck magnet (status 11): the plant writes nothing new until it follows again.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from esdrl import keys
from esdrl.errors import UserError
from esdrl.plants.batching import done_specs, keep_unreset, reset_mask
from esdrl.plants.epics.channel import Channels, PVFault, configure_environment
from esdrl.plants.epics.conf import EPICSConfigError, EPICSPlantConf
from esdrl.plants.epics.limits import SetpointGuard
from esdrl.plants.epics.pvmap import PVMap, load_pv_map, readings_layout
from esdrl.resources import package_path

log = logging.getLogger(__name__)

SETTING_KEY = ("plant", "setting")
INITIAL_SETTING_KEY = ("plant", "initial_setting")
APPLIED_ACTION_KEY = ("plant", "applied_action")
CLIPPED_KEY = ("diag", "action_clipped")

STATUS_NONFINITE_ACTION = 4  # the LEBT's code for the same event (KVStatus.NONFINITE_ACTION)
STATUS_BAD_READING = 10  # a non-finite readback, objective, observation or diagnostic
STATUS_STUCK_READBACK = 11  # a readback that does not follow its setpoint


class MachineLost(UserError, RuntimeError):
    """The machine stopped answering and did not come back in time; ``pv`` names the PV that failed."""

    def __init__(self, pv: str, message: str):
        super().__init__(message)
        self.pv = pv


def _resolve(source):
    if isinstance(source, DictConfig):
        return OmegaConf.to_container(source, resolve=True)
    if isinstance(source, (str, Path)):
        return package_path(source)
    return source


class EPICSEnv(EnvBase):
    """The machine behind ``pv_map`` as a plant (module docstring); arguments as :class:`EPICSPlantConf`."""

    def __init__(
        self,
        pv_map="conf/ioc/lebt.yaml",
        prefix: str | None = None,
        address_list: list[str] | None = None,
        server_port: int | None = None,
        action_mode: str = "relative",
        relative_range: float = 1.0,
        reference: str = "readback",
        connect_timeout: float = 5.0,
        io_timeout: float = 2.0,
        reconnect_timeout: float = 30.0,
        on_disconnect: str = "wait",
        step_period: float = 0.0,
        failure_objective: float = -1.0,
        readback_tolerance: float | None = None,
        stuck_steps: int = 3,
        max_steps: int | None = None,
        batch_size: int = 1,
        seed: int | None = None,
        device: str = "cpu",
    ):
        if int(batch_size) != 1:
            raise EPICSConfigError(
                f"plant.batch_size={batch_size!r} is invalid; allowed: 1 (one machine; run several IOCs for more)"
            )
        conf = EPICSPlantConf(
            pv_map=pv_map,
            prefix=prefix,
            address_list=None if address_list is None else list(address_list),
            server_port=server_port,
            action_mode=action_mode,
            relative_range=relative_range,
            reference=reference,
            connect_timeout=connect_timeout,
            io_timeout=io_timeout,
            reconnect_timeout=reconnect_timeout,
            on_disconnect=on_disconnect,
            step_period=step_period,
            failure_objective=failure_objective,
            readback_tolerance=readback_tolerance,
            stuck_steps=stuck_steps,
            max_steps=max_steps,
        ).validate()
        super().__init__(device=device, batch_size=torch.Size([1]))
        self.conf = conf
        self.pv_map: PVMap = load_pv_map(_resolve(pv_map), prefix)
        self.action_mode, self.relative_range, self.max_steps = action_mode, float(relative_range), max_steps
        m = self.pv_map
        self.guard = SetpointGuard(m.limits, m.setpoints)
        self.writable = np.array(m.writable)
        self._writable_mask = np.isin(np.arange(m.n_magnets), self.writable)
        self.events: list[str] = []  # one line per fault, disconnect and recovery
        self.latencies: list[float] = []  # wall time of each step's I/O (write, measure, read) [s]
        configure_environment(address_list, server_port)
        self.channels = Channels(m.all_names(), conf.connect_timeout, conf.io_timeout)
        first = self.channels.read(m.reads())
        self._shapes = {
            "points": int(np.asarray(first[m.observation[0]]).size),
            **{key: int(np.asarray(first[name]).size) for key, name in m.diagnostics.items()},
        }
        self._layout = readings_layout(m, self._shapes["points"], self._shapes)
        self._request = int(np.random.default_rng().integers(1, 2**30))  # request numbers of the step exchange
        self.monitor = self.channels.monitor(m.readings) if m.readings else None
        self.reference = np.zeros(m.n_magnets)
        self.last_written = self._read_setpoints()
        self.step_count = 0
        self.counter: int | None = None
        self.stuck = np.zeros(m.n_magnets, dtype=np.int64)
        self._last_good_diag: dict[str, np.ndarray] = {}
        self._next_time = 0.0
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    # --- specs ----------------------------------------------------------------------------------------------
    def _make_specs(self) -> None:
        m, n = self.pv_map, self.batch_size
        nq = m.n_magnets
        vec = lambda shape=(*n, 1), dtype=torch.float32: Unbounded(shape=shape, dtype=dtype)  # noqa: E731
        specs = {
            keys.OBSERVATION: vec((*n, len(m.observation), self._shapes["points"])),
            keys.OBJECTIVE: vec(),
            keys.STATUS: vec(dtype=torch.int64),
            keys.PLANT_STEP: vec(dtype=torch.int64),
            CLIPPED_KEY: vec(dtype=torch.int64),
            SETTING_KEY: vec((*n, nq)),
            APPLIED_ACTION_KEY: vec((*n, nq)),
            INITIAL_SETTING_KEY: vec((*n, nq)),
        }
        for key in m.diagnostics:
            specs[tuple(key.split("."))] = vec((*n, self._shapes[key]))
        self.observation_spec = Composite(specs, shape=n)
        self._limit_low = np.asarray(m.limits.low, dtype=np.float32)  # the limits in float32, as the request is made
        self._limit_high = np.asarray(m.limits.high, dtype=np.float32)
        low = torch.tensor(m.limits.low, dtype=torch.float32).expand(*n, nq)
        high = torch.tensor(m.limits.high, dtype=torch.float32).expand(*n, nq)
        if self.action_mode == "absolute":
            self.action_spec = Bounded(low, high, shape=(*n, nq), dtype=torch.float32)
        else:
            r = self.relative_range
            self.action_spec = Bounded(-r, r, shape=(*n, nq), dtype=torch.float32)
        self._action_low = self.action_spec.space.low.reshape(-1).numpy().copy()
        self._action_high = self.action_spec.space.high.reshape(-1).numpy().copy()
        self.reward_spec = Unbounded(shape=(*n, 1), dtype=torch.float32)
        self.full_done_spec = done_specs(n)

    # --- I/O with recovery ------------------------------------------------------------------------------------
    def _read_setpoints(self) -> np.ndarray:
        values = self.channels.read(self.pv_map.setpoints)
        return np.array([float(values[n].reshape(-1)[0]) for n in self.pv_map.setpoints])

    def _with_recovery(self, attempt, what: str):
        """``attempt()``; on a PV fault hold (write nothing more), wait for the machine and try again
        (``on_disconnect="wait"``), or stop with :class:`MachineLost`."""
        deadline = None
        while True:
            try:
                return attempt()
            except PVFault as err:
                now = time.monotonic()
                if self.conf.on_disconnect == "raise" or (deadline is not None and now > deadline):
                    waited = "" if deadline is None else f"; not back within {self.conf.reconnect_timeout:g} s"
                    message = (
                        f"EPICS plant: PV {err.pv!r} {err.what} during {what}{waited}: stopped; the machine keeps "
                        "the last good setting"
                    )
                    self.events.append(message)
                    raise MachineLost(err.pv, message) from None
                if deadline is None:
                    deadline = now + self.conf.reconnect_timeout
                    lost_at = now
                    message = (
                        f"EPICS plant: PV {err.pv!r} {err.what} during {what}; holding the last good setting, "
                        f"waiting up to {self.conf.reconnect_timeout:g} s for the machine"
                    )
                    self.events.append(message)
                    log.warning(message)
                self._wait_for_machine(deadline)
                if not self.channels.disconnected():
                    back = f"EPICS plant: the machine answers again after {time.monotonic() - lost_at:.1f} s; resuming"
                    if self.events[-1] != back:
                        self.events.append(back)
                        log.warning(back)

    def _wait_for_machine(self, deadline: float) -> None:
        while time.monotonic() < deadline:
            lost = self.channels.disconnected()
            if not lost:
                try:
                    self.last_written = self._read_setpoints()  # what the machine holds now (a restarted IOC: its own)
                    return
                except PVFault:
                    pass
            time.sleep(0.05)

    # --- EnvBase --------------------------------------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        mask = reset_mask(tensordict, self.batch_size)
        if mask is not None and not bool(mask.any()):
            return tensordict.exclude("_reset") if tensordict is not None else tensordict

        def attempt():
            if self.pv_map.reset:
                self.channels.write({self.pv_map.reset: [1]})
            values = self.channels.read(self.pv_map.reads())
            return values, self._read_setpoints()

        values, setpoints = self._with_recovery(attempt, "reset")
        self.last_written = setpoints
        reading = self._parse(values)
        readback = reading["readback"]
        ref = readback if self.conf.reference == "readback" else setpoints
        if not np.isfinite(ref).all():
            ref = np.where(np.isfinite(ref), ref, setpoints)
        if not np.isfinite(ref).all():
            raise MachineLost(self.pv_map.setpoints[0], "EPICS plant: non-finite setpoints at reset: refusing to start")
        self.reference = np.asarray(torch.tensor(ref, dtype=torch.float32).double())
        self.step_count = 0
        self.stuck[:] = 0
        self.counter = reading["counter"]
        status = reading["status"]
        fresh = self._output(reading, status, clipped=0)
        return keep_unreset(fresh, tensordict, mask)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        # float32 arithmetic in numpy, as the tensors' would be (the same numbers, bit for bit, without torch's
        # per-operation overhead on every control step)
        action = tensordict.get(keys.ACTION).detach().reshape(-1).float().cpu().numpy()
        low, high = self._action_low, self._action_high
        finite_mask = np.isfinite(action)
        finite = bool(finite_mask.all())
        clipped = int(np.count_nonzero(finite_mask & ((action < low) | (action > high))))
        if finite:
            safe_action = np.minimum(np.maximum(action, low), high)
            request = safe_action if self.action_mode == "absolute" else self.reference.astype(np.float32) + safe_action
            request = np.minimum(np.maximum(request, self._limit_low), self._limit_high).astype(np.float64)
        else:
            request = np.full(self.pv_map.n_magnets, np.nan)
        hold = bool((self.stuck >= self.conf.stuck_steps).any())
        previous = self.last_written.copy()

        def attempt():
            nonlocal previous
            if not np.array_equal(previous, self.last_written):  # the machine came back holding another setting
                previous = self.last_written.copy()
            start = time.perf_counter()
            if self.conf.step_period > 0:
                time.sleep(max(0.0, self._next_time - time.monotonic()))
                self._next_time = time.monotonic() + self.conf.step_period
            setting, _ = self.guard.safe(request, previous) if not hold else (None, 0)
            number, pending = None, None
            if setting is not None:
                setting = np.where(self._writable_mask, setting, previous)
                self.guard.check(setting, previous, self.writable)
                if self.pv_map.step_array:  # one put of every setting and a request number; the IOC measures
                    number = self._next_request()
                    packet = np.append(np.asarray(setting, dtype=np.float64), float(number))
                    pending = self.channels.send([(self.pv_map.step_array, packet)], write=True)
                elif self.pv_map.setpoint_array:  # one put of every setting (read-only entries: what the machine holds)
                    self.channels.write({self.pv_map.setpoint_array: np.asarray(setting, dtype=np.float64)})
                    self.last_written = setting
                else:
                    self.channels.write({self.pv_map.setpoints[i]: [float(setting[i])] for i in self.writable})
                    self.last_written = setting
            try:
                values = self._measure(number, pending)
            finally:
                if pending is not None and pending.completed():  # the machine holds the setting
                    self.last_written = setting
            self.latencies.append(time.perf_counter() - start)
            return values

        values = self._with_recovery(attempt, "a control step")
        reading = self._parse(values)
        status = reading["status"]
        if not finite:
            status = STATUS_NONFINITE_ACTION
        self._track_stuck(reading["readback"])
        if (self.stuck >= self.conf.stuck_steps).any():
            i = int(np.flatnonzero(self.stuck >= self.conf.stuck_steps)[0])
            status = STATUS_STUCK_READBACK
            message = (
                f"EPICS plant: readback {self._readback_name(i)!r} does not follow its setpoint: holding the setting"
            )
            if not self.events or self.events[-1] != message:
                self.events.append(message)
                log.warning(message)
        self.step_count += 1
        failed = status != 0
        truncated = self.max_steps is not None and self.step_count >= self.max_steps
        objective = reading["objective"] if status == 0 else self.conf.failure_objective
        flags = {
            keys.REWARD: torch.tensor([[objective]], dtype=torch.float32),
            "terminated": torch.tensor([[failed]]),
            "truncated": torch.tensor([[truncated and not failed]]),
            "done": torch.tensor([[failed or truncated]]),
        }
        return self._output(reading, status, clipped, flags)

    def _next_request(self) -> int:
        self._request = self._request + 1 if self._request < 2**31 - 2 else 1  # the trigger PV is a 32-bit integer
        return self._request

    def _measure(self, number: int | None = None, pending=None) -> dict:
        """One measurement after the writes: the trigger (its write completes once the machine has measured), or
        the counter's next change; then every reading in one batch. With the step exchange (``number``: the
        request the step's write sent, ``pending`` that write; else a write of a new number to the trigger) the
        readings come from the readings PV's monitor, the first update that answers the request, taken once the
        write has completed."""
        m = self.pv_map
        if self.monitor is not None:
            return self._measure_by_monitor(number, pending)
        if m.trigger:
            self.channels.write({m.trigger: [1]})
        elif m.counter:
            deadline = time.monotonic() + self.conf.io_timeout
            while int(self.channels.read([m.counter])[m.counter].reshape(-1)[0]) == self.counter:
                if time.monotonic() > deadline:
                    raise PVFault(m.counter, f"no new measurement within {self.conf.io_timeout:g} s")
                time.sleep(5e-4)
        values = self.channels.read(m.reads())
        if m.counter and m.trigger:
            count = int(values[m.counter].reshape(-1)[0])
            if count == self.counter:
                raise PVFault(m.counter, "did not advance after the trigger (no new measurement)")
        return values

    def _measure_by_monitor(self, number: int | None, pending=None) -> dict:
        m, layout = self.pv_map, self._layout
        if number is None and m.trigger:
            number = self._next_request()
            pending = self.channels.send([(m.trigger, [number])], write=True)
        size = next(reversed(layout.values())).stop
        request, counter = layout["request"].start, layout["counter"].start
        if number is not None:
            accept = lambda v: v.size != size or v[request] == number  # noqa: E731
        else:  # a free-running machine without a trigger: its next measurement
            accept = lambda v: v.size != size or int(v[counter]) != self.counter  # noqa: E731
        packed = self.monitor.wait(accept, self.conf.io_timeout, pending)
        packed = np.asarray(packed, dtype=np.float64).reshape(-1)
        if packed.size != size:
            raise PVFault(m.readings, f"{packed.size} values; the PV map's readings have {size}")
        values = {m.objective: packed[layout["objective"]]}
        if m.status:
            values[m.status] = packed[layout["status"]]
        if m.counter:
            values[m.counter] = packed[layout["counter"]]
            if int(packed[counter]) == self.counter:
                raise PVFault(m.counter, "did not advance with the step (no new measurement)")
        readback = packed[layout["readback"]]
        if m.readback_array:
            values[m.readback_array] = readback
        else:
            values.update({name: readback[i : i + 1] for i, name in enumerate(m.readbacks or m.setpoints)})
        values.update({name: packed[layout[key]] for key, name in m.diagnostics.items()})
        values.update({name: packed[layout[name]] for name in m.observation})
        return values

    def _readback_name(self, i: int) -> str:
        return (self.pv_map.readbacks or self.pv_map.setpoints)[i]

    def _track_stuck(self, readback: np.ndarray) -> None:
        tol = self.conf.readback_tolerance
        if tol is None:
            return
        off = np.zeros(self.pv_map.n_magnets, dtype=bool)
        off[self.writable] = ~(np.abs(readback - self.last_written) <= tol)[self.writable]
        self.stuck = np.where(off, self.stuck + 1, 0)

    def _parse(self, values: dict) -> dict:
        """The readings as numbers, every non-finite value replaced (and flagged as a bad reading)."""
        m = self.pv_map
        bad: list[str] = []
        if m.readback_array:
            readback = np.asarray(values[m.readback_array], dtype=np.float64).reshape(-1)
            if readback.size != m.n_magnets:
                raise PVFault(m.readback_array, f"{readback.size} values; the PV map has {m.n_magnets} magnets")
        else:
            readback = np.array([float(values[n].reshape(-1)[0]) for n in (m.readbacks or m.setpoints)])
        if not np.isfinite(readback).all():
            bad.append(self._readback_name(int(np.flatnonzero(~np.isfinite(readback))[0])))
            readback = np.where(np.isfinite(readback), readback, self.last_written)
        obs = np.stack([np.asarray(values[n], dtype=np.float32).reshape(-1) for n in m.observation])
        if not np.isfinite(obs).all():
            bad.append(m.observation[int(np.flatnonzero(~np.isfinite(obs).all(-1))[0])])
            obs = np.where(np.isfinite(obs), obs, 0.0).astype(np.float32)
        objective = float(values[m.objective].reshape(-1)[0])
        if not np.isfinite(objective):
            bad.append(m.objective)
        status = int(values[m.status].reshape(-1)[0]) if m.status else 0
        diagnostics = {}
        for key, name in m.diagnostics.items():
            value = np.asarray(values[name], dtype=np.float64).reshape(-1)
            if not np.isfinite(value).all():
                bad.append(name)
                value = self._last_good_diag.get(key, np.zeros_like(value))
            self._last_good_diag[key] = value
            diagnostics[key] = value
        if bad:
            status = STATUS_BAD_READING
            message = f"EPICS plant: non-finite reading from {bad[0]!r}: a faulty step, nothing non-finite passed on"
            if not self.events or self.events[-1] != message:
                self.events.append(message)
                log.warning(message)
        counter = int(values[m.counter].reshape(-1)[0]) if m.counter else None
        if counter is not None:
            self.counter = counter
        return {
            "readback": readback,
            "observation": obs,
            "objective": objective,
            "status": status,
            "diagnostics": diagnostics,
            "counter": counter,
        }

    def _output(self, reading: dict, status: int, clipped: int, flags: dict | None = None) -> TensorDict:
        """The plant's tensordict of ``reading`` (and the ``flags``: reward, done flags), built from nested
        mappings in one go."""
        f32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32).reshape(1, -1)  # noqa: E731
        objective = reading["objective"] if status == 0 else self.conf.failure_objective
        setting = f32(reading["readback"])
        reference = f32(self.reference)
        applied = setting if self.action_mode == "absolute" else setting - reference
        out: dict = {}
        entries = [
            (keys.OBSERVATION, torch.from_numpy(reading["observation"]).unsqueeze(0)),
            (keys.OBJECTIVE, torch.tensor([[objective]], dtype=torch.float32)),
            (keys.STATUS, torch.tensor([[status]], dtype=torch.int64)),
            (keys.PLANT_STEP, torch.tensor([[self.step_count]], dtype=torch.int64)),
            (CLIPPED_KEY, torch.tensor([[clipped]], dtype=torch.int64)),
            (SETTING_KEY, setting),
            (APPLIED_ACTION_KEY, applied),
            (INITIAL_SETTING_KEY, reference),
            *((tuple(key.split(".")), f32(value)) for key, value in reading["diagnostics"].items()),
            *(flags or {}).items(),
        ]
        for key, value in entries:
            *path, last = (key,) if isinstance(key, str) else key
            node = out
            for part in path:
                node = node.setdefault(part, {})
            node[last] = value
        # every entry is a CPU tensor of batch 1 made just above: TensorDict's checks of each would find nothing
        return TensorDict._new_unsafe(out, batch_size=self.batch_size, device=self.device)

    def plant_state(self) -> dict:
        """What the client's next step depends on outside the tensordict (the machine's own state is the
        machine's): Q(0), the last setting written and the step counter."""
        return {"reference": self.reference.copy(), "last_written": self.last_written.copy(), "step": self.step_count}

    def load_plant_state(self, state: dict) -> None:
        self.reference = np.asarray(state["reference"], dtype=np.float64).copy()
        self.step_count = int(state["step"])

    def latency_summary(self) -> dict:
        """Per-step I/O wall time (write, measurement, read) over the steps so far, in ms."""
        t = np.asarray(self.latencies) * 1e3
        if t.size == 0:
            return {"steps": 0}
        return {"steps": int(t.size), "mean_ms": float(t.mean()), "median_ms": float(np.median(t)),
                "p95_ms": float(np.percentile(t, 95)), "max_ms": float(t.max())}  # fmt: skip

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None and self.pv_map.seed:
            self._with_recovery(lambda: self.channels.write({self.pv_map.seed: [int(seed)]}), "seeding")

    def close(self, *, raise_if_closed: bool = True) -> None:
        channels = getattr(self, "channels", None)
        if getattr(self, "monitor", None) is not None:
            self.monitor.close()
            self.monitor = None
        if channels is not None:
            channels.close()
            self.channels = None
        try:
            super().close(raise_if_closed=raise_if_closed)
        except TypeError:
            super().close()
