"""Channel Access for the machine plant: connect to named PVs, read and write them in batches with timeouts, and
name the PV whenever something fails (caproto's threading client; a lost server is searched for again by caproto,
so the same PV objects reconnect when the IOC returns)."""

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

    def _batch(self, items, write: bool) -> dict[str, np.ndarray]:
        from caproto.threading.client import Batch

        lost = self.disconnected([name for name, _ in items])
        if lost:
            raise PVFault(lost[0], "disconnected")
        results: dict[str, object] = {}
        done = threading.Event()
        lock = threading.Lock()

        def answer(name):
            def callback(response):
                with lock:
                    results[name] = response
                    if len(results) == len(items):
                        done.set()

            return callback

        try:
            with Batch(timeout=self.io_timeout) as batch:
                for name, value in items:
                    if write:
                        batch.write(self.pvs[name], value, callback=answer(name))
                    else:
                        batch.read(self.pvs[name], answer(name))
        except Exception as err:  # a circuit lost between the check and the send
            raise PVFault(items[0][0], f"{'write' if write else 'read'} failed ({type(err).__name__}: {err})") from None
        if not done.wait(self.io_timeout):
            with lock:
                missing = [name for name, _ in items if name not in results]
            raise PVFault(missing[0], f"no answer to a {'write' if write else 'read'} within {self.io_timeout:g} s")
        out = {}
        for name, _ in items:
            response = results[name]
            if write:
                if getattr(response, "status", None) is not None and response.status.success != 1:
                    raise PVFault(name, f"write refused ({response.status.name})")
            else:
                out[name] = np.asarray(response.data)
        return out

    def read(self, names) -> dict[str, np.ndarray]:
        """Fresh values of ``names`` (one batch, one round trip)."""
        return self._batch([(name, None) for name in names], write=False)

    def write(self, values: dict[str, object]) -> None:
        """Write every ``name: value`` (one batch) and wait until the IOC has completed each."""
        if values:
            self._batch(list(values.items()), write=True)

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
        self._sub.add_callback(self._on_value)  # caproto holds callbacks weakly: the bound method lives with self

    def _on_value(self, sub, response) -> None:
        if self._closed:
            return
        value = np.asarray(response.data)
        with self._cond:
            self._value = value
            self._cond.notify_all()

    def wait(self, accept, timeout: float) -> np.ndarray:
        """The first value (the latest one included) for which ``accept(value)`` is true, within ``timeout`` s."""
        deadline = time.monotonic() + float(timeout)
        with self._cond:
            while self._value is None or not accept(self._value):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise PVFault(self.name, f"no new measurement within {timeout:g} s")
                self._cond.wait(left)
            return self._value

    def close(self) -> None:
        """Stop taking values; the context's disconnect ends the subscription with the circuit (cancelling it
        first would race the disconnect)."""
        self._closed = True
