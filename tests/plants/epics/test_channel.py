"""Channel Access for the machine plant against a soft IOC on localhost: batches of reads and writes, their
answers and the readings monitor's updates taken on caproto's receiving thread (never its pool of callback
threads), and a write left unanswered named, by a batch and by a monitor waiting on it."""

import threading
import time

import numpy as np
import pytest

from esdrl.plants.epics import channel
from esdrl.plants.epics.channel import Channels, PVFault, configure_environment
from tests.plants.epics.conftest import free_port

CALLBACK_POOL = "user-callback-executor"  # caproto's pool of callback threads (its thread names)


@pytest.fixture
def channels(serve):
    """``(ioc, Channels)`` over every PV of a fresh IOC; closed after the test."""
    ioc, port = serve()
    configure_environment([f"127.0.0.1:{port}"], port)
    made = Channels(ioc.ioc.pv_map.all_names(), connect_timeout=5.0, io_timeout=2.0)
    yield ioc, made
    made.close()


def test_batch_answers_arrive_together_off_the_callback_pool(channels, monkeypatch):
    ioc, ch = channels
    m = ioc.ioc.pv_map
    threads = []
    counted = channel._Countdown.set

    def record(self):
        threads.append(threading.current_thread().name)
        counted(self)

    monkeypatch.setattr(channel._Countdown, "set", record)
    pending = ch.send([(name, None) for name in m.reads()], write=False)
    values = pending.result()
    assert pending.done() and pending.completed()
    assert list(values) == list(m.reads())
    np.testing.assert_array_equal(values[m.readback_array], ioc.ioc.pvdb[m.readback_array].value)
    assert len(threads) == len(m.reads()) and not any(CALLBACK_POOL in name for name in threads)
    ch.write({m.setpoints[3]: [2.5]})  # a write waits for its completion
    assert ioc.ioc.writes[-1] == (m.setpoints[3], 2.5)


def test_refused_write_is_named(serve):
    """caproto's server answers a write it refuses with an error its threading client does not route back: the
    write goes unanswered, and the fault names its PV once the I/O timeout has passed."""
    ioc, port = serve()
    step = ioc.ioc.pv_map.step_array
    configure_environment([f"127.0.0.1:{port}"], port)
    ch = Channels((step,), connect_timeout=5.0, io_timeout=0.3)
    try:
        with pytest.raises(PVFault, match="no answer to a write within 0.3 s") as err:
            ch.write({step: np.zeros(5)})  # the IOC wants 22 settings and a request number
        assert err.value.pv == step
        assert not ch.send([(step, np.zeros(5))], write=True).completed()
    finally:
        ch.close()


def test_monitor_updates_are_taken_on_the_receiving_thread(channels, monkeypatch):
    ioc, ch = channels
    m = ioc.ioc.pv_map
    threads = []
    taken = channel.Monitor._on_value

    def record(self, sub, response):
        threads.append(threading.current_thread().name)
        taken(self, sub, response)

    monkeypatch.setattr(channel.Monitor, "_on_value", record)
    monitor = ch.monitor(m.readings)
    monitor.wait(lambda v: True, 2.0)  # the value at subscription
    setting = ioc.ioc.setpoints()
    pending = ch.send([(m.step_array, np.append(setting, 77.0))], write=True)
    packed = monitor.wait(lambda v: v[0] == 77.0, 2.0, pending)  # the request number leads the readings
    assert pending.completed() and packed[1] == ioc.ioc.machine.counter
    assert len(threads) >= 2 and not any(CALLBACK_POOL in name for name in threads)
    monitor.close()


def test_monitor_wait_names_the_write_that_got_no_answer(serve):
    ioc, port = serve()
    m = ioc.ioc.pv_map
    configure_environment([f"127.0.0.1:{port}"], port)
    ch = Channels((m.step_array, m.readings), connect_timeout=5.0, io_timeout=0.3)
    try:
        monitor = ch.monitor(m.readings)
        pending = ch.send([(m.step_array, np.zeros(5))], write=True)
        start = time.monotonic()
        with pytest.raises(PVFault, match="no answer to a write") as err:
            monitor.wait(lambda v: False, 0.3, pending)
        assert err.value.pv == m.step_array and time.monotonic() - start < 2.0
        monitor.close()
    finally:
        ch.close()


@pytest.mark.slow
def test_a_lost_circuit_ends_the_wait_at_once(tmp_path):
    """caproto wakes the requests of a circuit it loses, unanswered: the batch names its PV as disconnected then
    (the IOC's process killed), not after the I/O timeout."""
    from tests.plants.epics.test_ioc import start_ioc, stop

    port = free_port()
    proc = start_ioc(port, tmp_path / "writes.log")
    try:
        configure_environment([f"127.0.0.1:{port}"], port)
        step = "LEBT:Q:STEP"
        ch = Channels((step,), connect_timeout=5.0, io_timeout=10.0)
        pending = ch.send([(step, np.zeros(5))], write=True)  # refused: never answered
        time.sleep(0.2)
        start = time.monotonic()
        proc.kill()
        with pytest.raises(PVFault, match="disconnected before it answered a write") as err:
            pending.result()
        assert err.value.pv == step and time.monotonic() - start < 5.0
        ch.close()
    finally:
        stop(proc)
