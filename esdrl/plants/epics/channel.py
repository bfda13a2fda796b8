"""Channel Access for the machine plant: connect to named PVs, read and write them in batches with timeouts, and
name the PV whenever something fails (caproto's threading client; a lost server is searched for again by caproto,
so the same PV objects reconnect when the IOC returns).

Latency. Every answer is taken on caproto's receiving thread, which hands it straight to the waiting caller (one
thread switch): a batch's answers are counted there and the caller wakes once, when the last is in, and a
monitor's values are stored there, instead of each going through caproto's pool of callback threads first (a
second switch per answer, the larger part of a put-and-monitor round trip on a busy machine).
"""

from __future__ import annotations

import os
import threading
import time

import numpy as np

from esdrl.errors import UserError


class PVFault(UserError, RuntimeError):
    """A PV that did not connect, answer or accept a write in time; ``pv`` names it."""

    def __init__(self, pv: str, what: str):
        super().__init__(f"EPICS PV {pv!r}: {what}")
        self.pv, self.what = pv, what


def configure_environment(address_list: list[str] | None, server_port: int | None) -> None:
    """Point Channel Access at ``address_list`` only (no broadcast beyond it) and ``server_port``, for this
    process; ``None`` keeps the environment's values."""
    if address_list is not None:
        os.environ["EPICS_CA_AUTO_ADDR_LIST"] = "NO"
        os.environ["EPICS_CA_ADDR_LIST"] = " ".join(address_list)
    if server_port is not None:
        os.environ["EPICS_CA_SERVER_PORT"] = str(int(server_port))


class _Countdown:
    """Stands in for the ``threading.Event`` caproto sets when the answer to one request arrives (on its
    receiving thread, the answer already stored with the request): it counts a batch's answers and sets its event,
    and runs the callbacks added, once the last one is in."""

    def __init__(self, count: int):
        self._left = int(count)
        self._lock = threading.Lock()
        self._callbacks: list | None = []
        self.event = threading.Event()

    def set(self) -> None:
        with self._lock:
            self._left -= 1
            if self._left > 0 or self._callbacks is None:
                return
            callbacks, self._callbacks = self._callbacks, None
        self.event.set()
        for callback in callbacks:
            callback()

    def add_done_callback(self, callback) -> None:
        """``callback()`` once every answer is in (at once if they are)."""
        with self._lock:
            if self._callbacks is not None:
                self._callbacks.append(callback)
                return
        callback()


class Pending:
    """A batch of reads or writes sent, its answers on their way (:meth:`Channels.send`)."""

    def __init__(self, requests: list[tuple[str, dict]], countdown: _Countdown, write: bool, timeout: float):
        self._requests, self._countdown, self.write, self.timeout = requests, countdown, write, timeout

    def done(self) -> bool:
        """Whether every answer is in."""
        return self._countdown.event.is_set()

    def add_done_callback(self, callback) -> None:
        self._countdown.add_done_callback(callback)

    def completed(self) -> bool:
        """Whether every answer is in and, for writes, every write was accepted."""
        if not self.done():
            return False
        try:
            self.result(0)
        except PVFault:
            return False
        return True

    def result(self, timeout: float | None = None) -> dict[str, np.ndarray]:
        """The values read (``{}`` for writes) once every answer is in, within ``timeout`` s (default: the
        channels' I/O timeout); a :class:`PVFault` names the first PV that did not answer or refused a write."""
        what = "write" if self.write else "read"
        if not self._countdown.event.wait(self.timeout if timeout is None else max(float(timeout), 0.0)):
            missing = [name for name, info in self._requests if "response" not in info]
            raise PVFault((missing or [self._requests[0][0]])[0], f"no answer to a {what} within {self.timeout:g} s")
        out = {}
        for name, info in self._requests:
            if "response" not in info:  # caproto sets a lost circuit's pending events, unanswered
                raise PVFault(name, f"disconnected before it answered a {what}")
            response = info["response"]
            if self.write:
                if getattr(response, "status", None) is not None and response.status.success != 1:
                    raise PVFault(name, f"write refused ({response.status.name})")
            else:
                out[name] = np.asarray(response.data)
        return out


class Channels:
    """The PVs ``names``, connected within ``connect_timeout`` s; batched reads and writes within ``io_timeout`` s."""

    def __init__(self, names: tuple[str, ...], connect_timeout: float, io_timeout: float):
        from caproto.threading.client import Context, SharedBroadcaster

        self.names, self.io_timeout = tuple(names), float(io_timeout)
        self._broadcaster = SharedBroadcaster()
        self._context = Context(self._broadcaster)
        self.pvs = dict(zip(self.names, self._context.get_pvs(*self.names, timeout=float(connect_timeout))))
        self.wait_connected(self.names, connect_timeout)

    def wait_connected(self, names, timeout: float) -> None:
        deadline = time.monotonic() + float(timeout)
        for name in names:
            try:
                self.pvs[name].wait_for_connection(timeout=max(deadline - time.monotonic(), 1e-3))
            except TimeoutError:
                raise PVFault(name, f"not connected within {timeout:g} s") from None

    def disconnected(self, names=None) -> list[str]:
        return [n for n in (names or self.names) if not self.pvs[n].connected]

    def send(self, items, write: bool) -> Pending:
        """Send one batch of reads (``items``: ``(name, None)``) or writes with completion (``(name, value)``), one
        message per circuit, without waiting for the answers: :meth:`Pending.result` waits."""
        items = list(items)
        lost = self.disconnected([name for name, _ in items])
        if lost:
            raise PVFault(lost[0], "disconnected")
        countdown = _Countdown(len(items))
        deadline = time.monotonic() + self.io_timeout  # caproto drops (and logs) an answer that comes later
        requests, commands = [], {}
        try:
            for name, value in items:
                pv = self.pvs[name]
                manager = pv.circuit_manager
                ioid = manager._ioid_counter()
                if write:
                    command = pv.channel.write(data=value, ioid=ioid, notify=True)
                else:
                    command = pv.channel.read(ioid=ioid, notify=True)
                # what caproto's own blocking read and write register: it stores the answer here and sets "event"
                info = {"event": countdown, "pv": pv, "request": command, "deadline": deadline}
                manager.ioids[ioid] = info
                requests.append((name, info))
                commands.setdefault(manager, []).append(command)
            for manager, batch in commands.items():
                manager.send(*batch)
        except Exception as err:  # a circuit lost between the check and the send
            raise PVFault(items[0][0], f"{'write' if write else 'read'} failed ({type(err).__name__}: {err})") from None
        return Pending(requests, countdown, write, self.io_timeout)

    def read(self, names) -> dict[str, np.ndarray]:
        """Fresh values of ``names`` (one batch, one round trip)."""
        return self.send([(name, None) for name in names], write=False).result()

    def write(self, values: dict[str, object]) -> None:
        """Write every ``name: value`` (one batch) and wait until the IOC has completed each."""
        if values:
            self.send(values.items(), write=True).result()

    def monitor(self, name: str) -> Monitor:
        """A subscription to ``name``: its latest value, delivered by the IOC on every change (and again after a
        reconnection, caproto subscribing anew)."""
        return Monitor(name, self.pvs[name])

    def close(self) -> None:
        try:
            self._context.disconnect()
        finally:
            self._broadcaster.disconnect()


class Monitor:
    """The latest value of one subscribed PV; :meth:`wait` blocks until a value passes a test."""

    def __init__(self, name: str, pv):
        self.name = name
        self._cond = threading.Condition()
        self._value: np.ndarray | None = None
        self._sub = pv.subscribe(data_type="native")
        self._closed = False
        # Each update is taken on caproto's receiving thread (module docstring): the subscription's dispatch to its
        # pool of callback threads is replaced by a direct call. The callback is still added, as caproto
        # subscribes (and, after a reconnection, subscribes anew) only while a subscription has one; it holds
        # callbacks weakly: the bound method lives with self.
        self._sub.process = self._process
        self._sub.add_callback(self._on_value)

    def _process(self, command) -> None:
        self._sub.most_recent_response = command
        self._on_value(self._sub, command)

    def _on_value(self, sub, response) -> None:
        if self._closed:
            return
        value = np.asarray(response.data)
        with self._cond:
            self._value = value
            self._cond.notify_all()

    def _wake(self) -> None:
        with self._cond:
            self._cond.notify_all()

    def wait(self, accept, timeout: float, pending: Pending | None = None) -> np.ndarray:
        """The first value (the latest one included) for which ``accept(value)`` is true, within ``timeout`` s.
        With ``pending`` (the writes that make the value), a refused or unanswered write raises its
        :class:`PVFault` at once, and the value is returned only once every write has completed."""
        deadline = time.monotonic() + float(timeout)
        if pending is not None:  # woken by a refusal only: an accepted write leaves the wait for the value alone
            pending.add_done_callback(lambda: None if pending.completed() else self._wake())
        with self._cond:
            while self._value is None or not accept(self._value):
                if pending is not None and pending.done():
                    pending.result(0)  # raises if a write was refused
                left = deadline - time.monotonic()
                if left <= 0:
                    if pending is not None:
                        pending.result(0)  # a write not answered: it names the PV
                    raise PVFault(self.name, f"no new measurement within {timeout:g} s")
                self._cond.wait(left)
            value = self._value
        if pending is not None:
            pending.result(deadline - time.monotonic())
        return value

    def close(self) -> None:
        """Stop taking values; the context's disconnect ends the subscription with the circuit (cancelling it
        first would race the disconnect)."""
        self._closed = True
