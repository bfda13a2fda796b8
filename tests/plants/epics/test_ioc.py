"""The ``esdrl-ioc`` server: its PV database, what it records, and (slow) the IOC as a separate process killed,
restarted and paused under a running client, which holds its last good setting, names the PV and resumes."""

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import torch
from torchrl.envs import step_mdp

from esdrl import keys
from esdrl.plants.epics.channel import Channels
from esdrl.plants.epics.ioc import DEFAULT_CONFIG, SoftIOC, main
from esdrl.plants.lebt.lattice import DEFAULT_LATTICE_PATH as LATTICE
from tests.plants.epics.conftest import free_port, ioc_conf


def test_database_serves_the_map():
    ioc = SoftIOC(ioc_conf(), prefix="LEBT7:")
    names = set(ioc.pvdb)
    assert {"LEBT7:Q01:SET", "LEBT7:Q22:RBV", "LEBT7:DIAG:X", "LEBT7:DIAG:REWARD", "LEBT7:SIM:STEP"} <= names
    assert len(names) == 22 * 2 + 2 + 2 + 4 + 3 + 4 + 3  # magnets, their arrays, step + readings, waveforms, ...
    assert ioc.pvdb["LEBT7:Q:SET_ALL"].max_length == 22 and ioc.pvdb["LEBT7:Q:RBV_ALL"].max_length == 22
    assert ioc.pvdb["LEBT7:Q:STEP"].max_length == 23
    assert ioc.pvdb["LEBT7:DIAG:READINGS"].max_length == 4 + 22 + 3 + 22 + 4 * 4000  # header, readbacks, diag, obs
    assert ioc.pvdb["LEBT7:DIAG:X"].max_length == 4000
    np.testing.assert_allclose(ioc.setpoints()[:3], ioc.machine.setpoint[:3])


def test_list_pvs(capsys):
    assert main(["--config", str(DEFAULT_CONFIG), "--list-pvs", "--prefix", "A:"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "A:Q01:SET DOUBLE[1]" in out and "A:DIAG:YP FLOAT[4000]" in out


def test_bad_config_is_one_line(tmp_path, capsys):
    bad = tmp_path / "ioc.yaml"
    bad.write_text("pvs: {}\nmachine: {lag: 2.0}\n")
    assert main(["--config", str(bad)]) == 2
    assert "machine.lag=2.0 is invalid" in capsys.readouterr().err


def test_small_readings_leave_at_once(tmp_path, serve, client):
    """A readings waveform under caproto's batching threshold (64 kB: here 400 points) is not held back for the
    next update (10 ms or more per step before)."""
    lattice = tmp_path / "lattice.yaml"
    lattice.write_text(LATTICE.read_text().replace("n_points: 4000", "n_points: 400"))
    plant = {"_target_": "esdrl.plants.lebt.env.LEBTEnv", "action_mode": "absolute", "lattice": str(lattice)}
    _, port = serve(plant=plant)
    env = client(port, seed=0)
    td = env.reset()
    assert td[keys.OBSERVATION].shape == (1, 4, 400) and env.monitor is not None
    for _ in range(15):
        td = step_mdp(env.step(td.set(keys.ACTION, torch.zeros(1, 22))), keep_other=True)
    assert min(env.latencies) < 0.008, env.latency_summary()


def test_a_measurement_updates_every_pv_with_one_timestamp(serve, client):
    ioc, port = serve()
    m = ioc.ioc.pv_map
    env = client(port, seed=0)
    watch = Channels((m.counter, m.diagnostics["diag.x_mean"]), connect_timeout=5.0, io_timeout=2.0)
    try:
        counter = watch.monitor(m.counter)  # a subscriber: caproto's write posts to it
        td = env.reset()
        out = env.step(td.set(keys.ACTION, torch.zeros(1, 22)))["next"]
        count = ioc.ioc.machine.counter
        assert counter.wait(lambda v: int(v[0]) == count, 2.0)[0] == count
        x_mean = watch.read([m.diagnostics["diag.x_mean"]])[m.diagnostics["diag.x_mean"]]  # no subscriber
        assert torch.equal(out["diag", "x_mean"], torch.tensor([[float(x_mean[0])]], dtype=torch.float32))
        names = [*m.readbacks, m.readback_array, *m.observation, m.objective, m.status, m.counter, m.readings]
        stamps = {ioc.ioc.pvdb[name].timestamp for name in [*names, *m.diagnostics.values()]}
        assert len(stamps) == 1, stamps
        packed = ioc.ioc.pvdb[m.readings].value
        np.testing.assert_array_equal(ioc.ioc.pvdb[m.readback_array].value, packed[4:26])
        counter.close()
    finally:
        watch.close()


def test_the_machine_moves_on_once_it_has_answered(serve, client):
    ioc, port = serve()
    env = client(port, seed=0)
    td = env.reset()
    env.step(td.set(keys.ACTION, torch.zeros(1, 22)))
    deadline = time.monotonic() + 2.0
    while ioc.ioc.machine._last_out is not None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert ioc.ioc.machine._last_out is None  # moved on without waiting for the next step


def start_ioc(port, log, *extra):
    """``esdrl-ioc`` as a process on ``port``, once it serves (its start-up line)."""
    env = {**os.environ, "EPICS_CA_AUTO_ADDR_LIST": "NO", "EPICS_CA_ADDR_LIST": "127.0.0.1"}
    cmd = [sys.executable, "-m", "esdrl.plants.epics.ioc", "--port", str(port), "--write-log", str(log), *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True)
    line = proc.stdout.readline()
    assert "esdrl-ioc: serving" in line, line
    return proc


def stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGCONT)
        proc.kill()
    proc.wait(10)


def logged_writes(log):
    return [float(line.split()[1]) for line in log.read_text().splitlines()]


@pytest.mark.slow
def test_killed_ioc_restarted_client_resumes(tmp_path, client):
    port, log = free_port(), tmp_path / "writes.log"
    procs = [start_ioc(port, log)]
    try:
        env = client(port, seed=0, io_timeout=0.5, reconnect_timeout=60.0)
        td = env.reset()
        td = step_mdp(env.step(td.set(keys.ACTION, 0.05 * torch.ones(1, 22))), keep_other=True)
        writes_before = len(logged_writes(log))
        procs[0].kill()
        procs[0].wait(10)
        restart = threading.Timer(1.0, lambda: procs.append(start_ioc(port, log)))
        restart.start()
        out = env.step(td.set(keys.ACTION, 0.06 * torch.ones(1, 22)))["next"]  # waits, then resumes
        restart.join()
        assert out[keys.STATUS].item() == 0 and torch.isfinite(out[keys.OBJECTIVE]).all()
        assert "holding the last good setting" in env.events[0] and "LEBT:" in env.events[0]
        assert "answers again" in env.events[-1]
        values = logged_writes(log)
        assert len(values) > writes_before and all(np.isfinite(values)) and 0 <= min(values) and max(values) <= 6
    finally:
        for proc in procs:
            stop(proc)


@pytest.mark.slow
def test_paused_ioc_client_holds_then_resumes(tmp_path, client):
    port, log = free_port(), tmp_path / "writes.log"
    proc = start_ioc(port, log)
    try:
        env = client(port, seed=0, io_timeout=0.3, reconnect_timeout=30.0)
        td = env.reset()
        td = step_mdp(env.step(td.set(keys.ACTION, 0.05 * torch.ones(1, 22))), keep_other=True)
        proc.send_signal(signal.SIGSTOP)
        resume = threading.Timer(1.5, lambda: proc.send_signal(signal.SIGCONT))
        resume.start()
        start = time.monotonic()
        out = env.step(td.set(keys.ACTION, 0.06 * torch.ones(1, 22)))["next"]
        resume.join()
        assert time.monotonic() - start >= 1.0
        assert out[keys.STATUS].item() == 0
        assert "no answer" in env.events[0] and "answers again" in env.events[-1]
    finally:
        stop(proc)


@pytest.mark.slow
def test_paused_ioc_past_the_timeout_stops(tmp_path, client):
    from esdrl.plants.epics.env import MachineLost

    port, log = free_port(), tmp_path / "writes.log"
    proc = start_ioc(port, log)
    try:
        env = client(port, seed=0, io_timeout=0.3, reconnect_timeout=1.0)
        td = env.reset()
        proc.send_signal(signal.SIGSTOP)
        with pytest.raises(MachineLost, match="not back within 1 s"):
            env.step(td.set(keys.ACTION, 0.06 * torch.ones(1, 22)))
    finally:
        stop(proc)
