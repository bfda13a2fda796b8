"""``esdrl-ioc``: a soft IOC (caproto, EPICS Channel Access) that behaves like the LEBT.

It serves the PV map of its config file (``conf/ioc/lebt.yaml``: 22 quadrupole setpoints and readbacks, each set
also as one waveform where the map names array PVs, the beam diagnostics X, Y, X', Y' as waveforms at the plant's
observation resolution, the reward, a beam-loss status, a measurement counter, and for the simulation a trigger, a
reset and a seed) in front of a
:class:`~esdrl.plants.epics.machine.SimulatedMachine`: the in-process LEBT with its own time variation (the
magnet perturbation and the drift schedules) running inside, invisible to the client.

A measurement happens on each write to the trigger PV or to the step array (the write completes once every
diagnostic and the readings waveform are updated) or, with ``machine.period`` > 0, on the IOC's own clock; the
value written to the trigger, or the step array's last entry, is the request number the readings waveform echoes.
Every setpoint write the IOC receives is recorded (``SoftIOC.writes``, and with ``--write-log`` one line per write
in a file), so tests can check what a client ever sent. ``--prefix`` renames every PV so several IOCs run side by side.

    esdrl-ioc --config conf/ioc/lebt.yaml --prefix LEBT2: --port 5096
"""

from __future__ import annotations

import argparse
import asyncio
import os
import socket
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from caproto import ChannelDouble, ChannelFloat, ChannelInteger, ChannelType, TimeStamp, timestamp_to_epics

from esdrl.errors import UserError
from esdrl.plants.epics.conf import HOSTILE, IOCConf
from esdrl.plants.epics.machine import Reading, SimulatedMachine
from esdrl.plants.epics.pvmap import READINGS_HEADER, load_pv_map, readings_layout
from esdrl.resources import CONF_DIR

DEFAULT_CONFIG = CONF_DIR / "ioc" / "lebt.yaml"
ADVANCE_TURNS = 8  # turns of the event loop after a measurement before the machine moves on (its readings leave)


def _now() -> tuple[int, int]:
    """The EPICS timestamp (seconds, nanoseconds) of now: one per measurement, shared by every PV it updates."""
    return tuple(timestamp_to_epics(time.time()))


def _subscribed(channel) -> bool:
    """Whether any client subscribes to ``channel`` (caproto's record of its subscription queues)."""
    return any(specs for syncs in channel._queues.values() for types in syncs.values() for specs in types.values())


async def _post(channel, value, stamp: tuple[int, int]) -> None:
    """The IOC's own update of ``channel``: no client-write checks on it. With subscribers (or caproto's
    snapshots pending) caproto's write posts it to them; without, the value and timestamp are stored as that write
    stores them and its cache of converted values dropped (the same reads after, a tenth of the time: most of the
    IOC's 50-odd updates per measurement have no subscriber)."""
    if channel._fill_at_next_write or _subscribed(channel):
        await channel.write(value, verify_value=False, timestamp=stamp)
        return
    channel._data["value"] = channel.preprocess_value(value)
    channel._data["timestamp"] = TimeStamp(*stamp)
    channel._content.clear()


class _Setpoint(ChannelDouble):
    def __init__(self, ioc: SoftIOC, name: str, **kwargs):
        super().__init__(**kwargs)
        self._ioc, self._name = ioc, name

    async def verify_value(self, data):
        self._ioc.record_write(self._name, data)
        return data


class _SetpointArray(ChannelDouble):
    """Every setpoint in one waveform: a client write sets the scalar setpoint PVs of the writable magnets (the
    read-only entries are ignored) before it completes."""

    def __init__(self, ioc: SoftIOC, **kwargs):
        super().__init__(**kwargs)
        self._ioc = ioc

    async def verify_value(self, data):
        values = np.asarray(data, dtype=np.float64).reshape(-1)
        m = self._ioc.pv_map
        if values.size != m.n_magnets:
            raise ValueError(f"{values.size} values; {m.n_magnets} magnets")
        stamp = _now()
        for i in m.writable:
            self._ioc.record_write(m.setpoints[i], values[i])
            await _post(self._ioc.pvdb[m.setpoints[i]], float(values[i]), stamp)
        return data


class _StepArray(ChannelDouble):
    """Every setpoint and a request number in one waveform: a client write sets the scalar setpoint PVs of the
    writable magnets (the read-only entries are ignored), records the request number and, on a triggered machine,
    takes one measurement, all before it completes."""

    def __init__(self, ioc: SoftIOC, **kwargs):
        super().__init__(**kwargs)
        self._ioc = ioc

    async def verify_value(self, data):
        values = np.asarray(data, dtype=np.float64).reshape(-1)
        ioc, m = self._ioc, self._ioc.pv_map
        if values.size != m.n_magnets + 1:
            raise ValueError(f"{values.size} values; {m.n_magnets} magnets and a request number")
        stamp = _now()
        for i in m.writable:
            ioc.record_write(m.setpoints[i], values[i])
            await _post(ioc.pvdb[m.setpoints[i]], float(values[i]), stamp)
        if m.setpoint_array:
            await _post(ioc.pvdb[m.setpoint_array], ioc.setpoints(), stamp)
        await ioc.request(values[-1])
        return data


class _Command(ChannelInteger):
    """An integer PV whose client write runs ``action(value)`` before the write completes."""

    def __init__(self, action, **kwargs):
        super().__init__(**kwargs)
        self._action = action

    async def verify_value(self, data):
        await self._action(data)
        return data


class SoftIOC:
    """The PV database of ``conf.pvs`` (under ``prefix``) in front of the simulated machine of ``conf.machine``."""

    def __init__(self, conf: IOCConf, prefix: str | None = None, write_log: str | Path | None = None):
        self.conf = conf
        self.pv_map = load_pv_map(conf.pvs, prefix)
        self.machine = SimulatedMachine(conf.machine, self.pv_map)
        first = self.machine.reset()
        self.machine.seed(conf.machine.seed)  # the client's first reset draws the seed's first episode
        self.writes: list[tuple[str, float]] = []
        self.write_log = None if write_log is None else open(write_log, "a", buffering=1)  # noqa: SIM115
        self.steps = 0
        self.request_number = 0.0  # the request the next measurement answers (echoed in the readings PV)
        self._layout = readings_layout(
            self.pv_map, first.observation.shape[-1], {k: v.size for k, v in first.diagnostics.items()}
        )
        self.pvdb = self._database(first)

    # --- the database ---------------------------------------------------------------------------------------
    def _database(self, first: Reading) -> dict:
        m = self.pv_map
        db: dict = {}
        low, high = m.limits.low, m.limits.high
        for i, name in enumerate(m.setpoints):
            db[name] = _Setpoint(
                self,
                name,
                value=float(first.readback[i]),
                precision=5,
                units="T/m",
                upper_disp_limit=high[i],
                lower_disp_limit=low[i],
            )
        for i, name in enumerate(m.readbacks or ()):
            db[name] = ChannelDouble(value=float(first.readback[i]), precision=5, units="T/m")
        n = m.n_magnets
        if m.setpoint_array:
            db[m.setpoint_array] = _SetpointArray(self, value=first.readback.copy(), max_length=n, units="T/m")
        if m.readback_array:
            db[m.readback_array] = ChannelDouble(value=first.readback.copy(), max_length=n, units="T/m")
        for row, name in enumerate(m.observation):
            db[name] = ChannelFloat(value=first.observation[row].copy(), max_length=first.observation.shape[-1])
        db[m.objective] = ChannelDouble(value=first.objective, precision=6)
        if m.status:
            db[m.status] = ChannelInteger(value=first.status)
        if m.counter:
            db[m.counter] = ChannelInteger(value=first.counter)
        for key, name in m.diagnostics.items():
            value = first.diagnostics[key]
            db[name] = ChannelDouble(value=float(value[0]) if value.size == 1 else value.copy(), max_length=value.size)
        if m.step_array:
            db[m.step_array] = _StepArray(self, value=np.append(first.readback, 0.0), max_length=n + 1)
        if m.readings:
            packed = self.pack(first)
            db[m.readings] = ChannelDouble(value=packed, max_length=packed.size)
        if m.trigger:
            db[m.trigger] = _Command(self._on_trigger, value=0)
        if m.reset:
            db[m.reset] = _Command(self._on_reset, value=0)
        if m.seed:
            db[m.seed] = _Command(self._on_seed, value=int(self.conf.machine.seed))
        return db

    def record_write(self, name: str, value) -> None:
        value = float(np.asarray(value).reshape(-1)[0])
        self.writes.append((name, value))
        if self.write_log is not None:
            self.write_log.write(f"{name} {value!r}\n")

    def setpoints(self) -> np.ndarray:
        return np.array([float(np.asarray(self.pvdb[n].value).reshape(-1)[0]) for n in self.pv_map.setpoints])

    def pack(self, reading: Reading) -> np.ndarray:
        """``reading`` as the readings waveform (:func:`~esdrl.plants.epics.pvmap.readings_layout`), float64."""
        out = np.empty(next(reversed(self._layout.values())).stop, dtype=np.float64)
        header = (self.request_number, reading.counter, reading.status, reading.objective)
        for name, value in zip(READINGS_HEADER, header):
            out[self._layout[name]] = value
        out[self._layout["readback"]] = reading.readback
        for key in self.pv_map.diagnostics:
            out[self._layout[key]] = reading.diagnostics[key]
        for row, name in enumerate(self.pv_map.observation):
            out[self._layout[name]] = reading.observation[row]
        return out

    async def publish(self, reading: Reading, setpoints: np.ndarray | None = None) -> None:
        """Write one measurement into the database, every PV with the same timestamp (the counter, then the
        readings waveform last: a client that sees either change sees the rest)."""
        m, db, stamp = self.pv_map, self.pvdb, _now()
        if setpoints is not None:
            for name, value in zip(m.setpoints, setpoints):
                await _post(db[name], float(value), stamp)
        if setpoints is not None and m.setpoint_array:
            await _post(db[m.setpoint_array], np.asarray(setpoints, dtype=np.float64), stamp)
        for name, value in zip(m.readbacks or (), reading.readback):
            await _post(db[name], float(value), stamp)
        if m.readback_array:
            await _post(db[m.readback_array], np.asarray(reading.readback, dtype=np.float64), stamp)
        for row, name in enumerate(m.observation):
            await _post(db[name], reading.observation[row], stamp)
        await _post(db[m.objective], reading.objective, stamp)
        if m.status:
            await _post(db[m.status], reading.status, stamp)
        for key, name in m.diagnostics.items():
            value = reading.diagnostics[key]
            await _post(db[name], float(value[0]) if value.size == 1 else value, stamp)
        if m.counter:
            await _post(db[m.counter], reading.counter, stamp)
        if m.readings:
            await _post(db[m.readings], self.pack(reading), stamp)

    async def measure(self) -> None:
        """One machine step under the setpoints now in the database; the machine moves on to its next input
        (:meth:`SimulatedMachine.advance`) shortly after, once the readings are on their way (or at its next
        step, if that comes first)."""
        self.steps += 1
        await self.publish(self.machine.step(self.setpoints()))
        self._advance_after(asyncio.get_running_loop(), ADVANCE_TURNS, self.steps)

    def _advance_after(self, loop, turns: int, step: int) -> None:
        """The machine's advance after ``turns`` more turns of ``loop`` (the answer and the readings leave
        first), unless a later measurement came first (its own turns then count)."""
        if turns > 0:
            loop.call_soon(self._advance_after, loop, turns - 1, step)
        elif step == self.steps:
            self.machine.advance()

    async def request(self, number) -> None:
        """Request number ``number``: the next measurement answers it (at once on a triggered machine)."""
        self.request_number = float(np.asarray(number, dtype=np.float64).reshape(-1)[0])
        if self.conf.machine.period == 0:
            await self.measure()

    async def _on_trigger(self, value) -> None:
        await self.request(value)

    async def _on_reset(self, value) -> None:
        reading = self.machine.reset()
        await self.publish(reading, setpoints=self.machine.setpoint)

    async def _on_seed(self, value) -> None:
        self.machine.seed(int(np.asarray(value).reshape(-1)[0]))

    async def clock(self, async_lib) -> None:
        """The free-running machine: one measurement every ``machine.period`` s (startup hook)."""
        period = self.conf.machine.period
        while period > 0:
            await asyncio.sleep(period)
            await self.measure()

    def close(self) -> None:
        if self.write_log is not None:
            self.write_log.close()
            self.write_log = None


def server_context(pvdb: dict, interfaces):
    """caproto's asyncio server context for ``pvdb``, with ``TCP_NODELAY`` on every client connection: several
    answers to one batch of requests then leave at once, instead of each waiting for the client's delayed
    acknowledgement of the one before (Nagle's algorithm), as the EPICS C servers do.

    Monitor updates leave as soon as they are posted: caproto's server otherwise holds each one back for up to
    ``HIGH_LOAD_TIMEOUT`` (10 ms, and longer while updates keep coming) to batch it with the next, unless the
    batch already passes 64 kB; one measurement's readings are one update, so a map whose readings are smaller
    (fewer points) would wait 10 ms or more each step (caproto reads the setting from its module at every
    update: it is set for this process's servers)."""
    import caproto.server.common
    from caproto.asyncio.server import Context

    caproto.server.common.HIGH_LOAD_TIMEOUT = 0.0

    class NoDelayContext(Context):
        async def tcp_handler(self, client, addr):
            sock = client.writer.get_extra_info("socket")
            if sock is not None:
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            return await super().tcp_handler(client, addr)

    return NoDelayContext(pvdb, list(interfaces))


class ThreadedIOC:
    """Serves a :class:`SoftIOC` from a thread of this process (tests, benchmarks): UDP search port ``port`` on
    ``interfaces``. ``EPICS_CA_SERVER_PORT`` is set to ``port`` in this process (caproto reads it)."""

    def __init__(self, ioc: SoftIOC, port: int, interfaces=("127.0.0.1",)):
        self.ioc, self.port, self.interfaces = ioc, int(port), list(interfaces)
        self._ready = threading.Event()
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task = None
        self.error: BaseException | None = None

    def start(self, timeout: float = 10.0) -> ThreadedIOC:
        os.environ["EPICS_CA_SERVER_PORT"] = str(self.port)

        async def ready(async_lib):
            self._ready.set()
            await self.ioc.clock(async_lib)

        def serve():
            self._loop = asyncio.new_event_loop()
            asyncio.set_event_loop(self._loop)

            async def run():
                await server_context(self.ioc.pvdb, self.interfaces).run(startup_hook=ready)

            try:
                self._task = self._loop.create_task(run())
                self._loop.run_until_complete(self._task)
            except asyncio.CancelledError:
                pass
            except BaseException as err:  # reported by start()
                self.error = err
                self._ready.set()
            finally:
                self._loop.close()

        self._thread = threading.Thread(target=serve, daemon=True, name="esdrl-ioc")
        self._thread.start()
        if not self._ready.wait(timeout) or self.error is not None:
            raise RuntimeError(f"the soft IOC did not start on port {self.port}: {self.error!r}")
        return self

    def call(self, coroutine, timeout: float = 10.0):
        """Run ``coroutine`` on the IOC's loop (a test changing the machine while it serves)."""
        return asyncio.run_coroutine_threadsafe(coroutine, self._loop).result(timeout)

    def stop(self) -> None:
        if self._loop is not None and self._task is not None and not self._loop.is_closed():
            self._loop.call_soon_threadsafe(self._task.cancel)
        if self._thread is not None:
            self._thread.join(10)
        self.ioc.close()

    def __enter__(self) -> ThreadedIOC:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="esdrl-ioc", description="A soft IOC (EPICS Channel Access) serving the LEBT.")
    p.add_argument("--config", default=str(DEFAULT_CONFIG), help="IOC config file (pvs + machine)")
    p.add_argument("--prefix", default=None, help="replaces the PV map's prefix")
    p.add_argument("--port", type=int, default=None, help="UDP search port (EPICS_CA_SERVER_PORT)")
    p.add_argument("--interfaces", nargs="+", default=["127.0.0.1"], help="interfaces to serve on")
    p.add_argument("--seed", type=int, default=None, help="the machine's seed (its beams)")
    p.add_argument("--lag", type=float, default=None, help="first-order lag of the field behind the setpoint")
    p.add_argument("--noise", type=float, default=None, help="readback noise, standard deviation [T/m]")
    p.add_argument("--period", type=float, default=None, help="free-running measurement period [s] (0: triggered)")
    p.add_argument("--hostile", choices=HOSTILE, default=None, help="misbehave on purpose (client tests)")
    p.add_argument("--hostile-after", type=int, default=None, help="misbehave after this many measurements")
    p.add_argument("--write-log", default=None, help="append every setpoint write received to this file")
    p.add_argument("--threads", type=int, default=1, help="torch threads of the machine's solve (default 1)")
    p.add_argument("--list-pvs", action="store_true", help="print the PV names and exit")
    return p.parse_args(argv)


def build(args: argparse.Namespace) -> SoftIOC:
    conf = IOCConf.load(args.config)
    changes = {
        name: getattr(args, arg)
        for name, arg in (
            ("seed", "seed"),
            ("lag", "lag"),
            ("noise", "noise"),
            ("period", "period"),
            ("hostile", "hostile"),
            ("hostile_after", "hostile_after"),
        )
        if getattr(args, arg) is not None
    }
    conf = replace(conf, machine=replace(conf.machine, **changes).validate())
    return SoftIOC(conf, prefix=args.prefix, write_log=args.write_log)


def main(argv=None) -> int:
    """The ``esdrl-ioc`` console script."""
    args = parse_args(argv)
    import torch

    torch.set_num_threads(max(1, int(args.threads)))  # one small solve per measurement: no thread pool to wake
    try:
        if args.port is not None:
            os.environ["EPICS_CA_SERVER_PORT"] = str(args.port)
        ioc = build(args)
    except (UserError, ValueError) as err:
        print(f"esdrl-ioc: {err}", file=sys.stderr)
        return 2
    if args.list_pvs:
        for name, channel in ioc.pvdb.items():
            kind = ChannelType(channel.data_type).name
            print(f"{name} {kind}[{channel.max_length}]")
        return 0
    port = os.environ.get("EPICS_CA_SERVER_PORT", "5064")

    async def ready(async_lib):
        print(f"esdrl-ioc: serving {len(ioc.pvdb)} PVs (prefix {ioc.pv_map.prefix!r}) on port {port}", flush=True)
        await ioc.clock(async_lib)

    async def serve():
        await server_context(ioc.pvdb, args.interfaces).run(startup_hook=ready)

    try:
        asyncio.run(serve())
    except KeyboardInterrupt:
        pass
    finally:
        ioc.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
