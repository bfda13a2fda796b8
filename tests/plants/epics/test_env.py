"""The machine plant against a soft IOC on localhost: the plant contract, the in-process LEBT's numbers over the
wire, the client's limits before any write, and every fault (hostile readings, a stuck readback, a lost IOC)."""

import math

import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from torchrl.envs import Compose, TransformedEnv, step_mdp

from esdrl import keys
from esdrl.plants.contract import resume_state_holder
from esdrl.plants.epics.env import (
    STATUS_BAD_READING,
    STATUS_NONFINITE_ACTION,
    STATUS_STUCK_READBACK,
    MachineLost,
)
from esdrl.plants.lebt.env import LEBTEnv
from tests.plants.epics.conftest import ioc_conf

SETTING = ("plant", "setting")
FAST_DRIFT = {  # the robustness study's schedules, compressed so a short run sees them move
    "magnets": {
        "_target_": "esdrl.transforms.magnet.MagnetPerturbation",
        "magnets": [0, 9],
        "setpoints": [1.21, 3.5],
        "nu": 0.6,
        "amplitude_steps": [2, 20],
        "amplitude_values": [0.25, 0.75],
    },
    "geometric": {
        "_target_": "esdrl.transforms.geometric.GeometricDrift",
        "magnet": 9,
        "steps": [2, 8, 12, 20],
        "shifts_m": [0.0, 0.15, 0.15, 0.0],
    },
}


def in_process(seed, transforms=FAST_DRIFT):
    """The in-process LEBT the IOC serves: relative actions, a random beam, the same time variation."""
    plant = LEBTEnv(batch_size=1, seed=seed, initial_condition="random", max_steps=None)
    return TransformedEnv(plant, Compose(*[instantiate(t) for t in transforms.values()]))


def test_contract(serve, client):
    _, port = serve()
    env = client(port, seed=0)
    td = env.reset()
    for key in (keys.OBSERVATION, keys.OBJECTIVE, keys.STATUS):
        assert td.get(key).shape[0] == 1, key
    assert td.get(keys.STATUS).dtype == torch.int64
    assert td.get(keys.OBSERVATION).shape == (1, 4, 4000)
    out = env.step(td.set(keys.ACTION, env.action_spec.zero()))["next"]
    for key in (keys.OBSERVATION, keys.REWARD, keys.OBJECTIVE, keys.STATUS, "done", "terminated", "truncated"):
        assert out.get(key).shape[0] == 1, key
    assert torch.isfinite(out.get(keys.OBJECTIVE)).all()
    again = env.reset(out.clone().set("_reset", torch.tensor([[False]])))
    assert again.get(keys.OBSERVATION).shape[0] == 1
    assert resume_state_holder(env) == "plant_state"
    env.rollout(3)  # TorchRL's own loop runs it


def array_map():
    """The shipped PV map without the step exchange: setpoint and readback arrays, a trigger, one get per PV."""
    from esdrl.plants.epics.pvmap import load_pv_map

    return {**load_pv_map(ioc_conf().pvs).raw(), "step_array": None, "readings": None}


def scalar_map():
    """The shipped PV map without its array PVs: one PV per setpoint and per readback."""
    return {**array_map(), "setpoint_array": None, "readback_array": None}


@pytest.mark.parametrize("pvs", ["step", "arrays", "scalars"])
def test_wire_equals_in_process(serve, client, pvs):
    """Same seed, same actions: observation, objective, status and setting equal bit for bit, step after step,
    under the machine's own drift (invisible to the client), through the step exchange (the shipped map), the
    array PVs or one PV per magnet."""
    ioc, port = serve(transforms=FAST_DRIFT, seed=5)
    pv_map = {"step": {}, "arrays": {"pv_map": array_map()}, "scalars": {"pv_map": scalar_map()}}[pvs]
    wire, local = client(port, seed=5, **pv_map), in_process(5)
    assert bool(wire.pv_map.setpoint_array) == (pvs != "scalars")
    assert (wire.monitor is not None) == (pvs == "step")
    tw, tl = wire.reset(), local.reset()
    assert torch.equal(tw[keys.OBSERVATION], tl[keys.OBSERVATION])
    assert torch.equal(tw[("plant", "initial_setting")], tl[("plant", "initial_setting")])
    g = torch.Generator().manual_seed(0)
    failures = 0
    for step in range(24):
        action = 0.3 * torch.randn(1, 22, generator=g)
        ow = wire.step(tw.set(keys.ACTION, action.clone()))
        ol = local.step(tl.set(keys.ACTION, action.clone()))
        nw, nl = ow["next"], ol["next"]
        for key in (keys.OBSERVATION, keys.OBJECTIVE, keys.STATUS, SETTING, ("plant", "applied_action")):
            assert torch.equal(nw[key], nl[key]), (step, key)
        for key in (("diag", "x_mean"), ("diag", "y_mean"), ("plant", "quad_shift")):
            assert torch.equal(nw[key], nl[key].float()), (step, key)
        failures += int(nw[keys.STATUS].item() != 0)
        tw, tl = step_mdp(ow, keep_other=True), step_mdp(ol, keep_other=True)
    assert nl[("plant", "quad_shift")].abs().max() == 0.0  # the drift went out and back
    assert ioc.ioc.steps == 24
    written = {name for name, _ in ioc.ioc.writes}
    assert written == {wire.pv_map.setpoints[i] for i in wire.pv_map.writable}  # never a read-only magnet


def test_nan_action_writes_nothing(serve, client):
    ioc, port = serve()
    env = client(port, seed=1)
    td = env.reset()
    before = len(ioc.ioc.writes)
    action = env.action_spec.zero()
    action[0, 3] = float("nan")
    out = env.step(td.set(keys.ACTION, action))["next"]
    assert len(ioc.ioc.writes) == before  # not one setpoint written
    assert out[keys.STATUS].item() == STATUS_NONFINITE_ACTION
    assert out[keys.OBJECTIVE].item() == -1.0 and out["terminated"].item()
    assert torch.isfinite(out[keys.OBSERVATION]).all()


def test_limit_violating_request_is_clipped_before_the_wire(serve, client):
    ioc, port = serve()
    env = client(port, seed=1, action_mode="absolute", pv_map=ramped_map(0.25))
    td = env.reset()
    start = env.last_written.copy()
    request = torch.full((1, 22), 1e6)
    request[0, 5] = -1e6
    for _ in range(3):
        td = step_mdp(env.step(td.set(keys.ACTION, request.clone())), keep_other=True)
    values = {}
    for name, value in ioc.ioc.writes:
        assert math.isfinite(value) and 0.0 <= value <= 6.0, (name, value)
        i = env.pv_map.setpoints.index(name)
        previous = values.get(name, start[i])
        assert abs(value - previous) <= 0.25 + 1e-9, (name, value, previous)  # never faster than the ramp
        values[name] = value
    assert {n for n, _ in ioc.ioc.writes}.isdisjoint({env.pv_map.setpoints[0], env.pv_map.setpoints[9]})  # read-only


def ramped_map(ramp):
    raw = ioc_conf().pvs
    return {**raw, "limits": {**raw["limits"], "ramp": ramp}}


@pytest.mark.parametrize("hostile", ["nan_readback", "nan_objective", "nan_observation"])
def test_hostile_readings_never_pass_on(serve, client, hostile):
    ioc, port = serve(hostile=hostile, hostile_after=3)  # readings 1, 2: start-up, reset
    env = client(port, seed=2)
    td = env.reset()
    statuses = []
    for _ in range(4):
        out = env.step(td.set(keys.ACTION, 0.05 * torch.ones(1, 22)))
        nxt = out["next"]
        for key in nxt.keys(True, True):
            value = nxt.get(key)
            if value.is_floating_point():
                assert torch.isfinite(value).all(), (hostile, key)
        statuses.append(nxt[keys.STATUS].item())
        td = step_mdp(out, keep_other=True)
    assert statuses[0] == 0 and statuses[-1] == STATUS_BAD_READING
    assert nxt[keys.OBJECTIVE].item() == -1.0
    assert any("non-finite reading" in e for e in env.events)
    assert all(math.isfinite(v) and 0.0 <= v <= 6.0 for _, v in ioc.ioc.writes)


def test_stuck_readback_holds_the_setting(serve, client):
    ioc, port = serve(hostile="stuck_readback", hostile_magnet=3)
    env = client(port, seed=2, readback_tolerance=1e-3, stuck_steps=2)
    td = env.reset()
    statuses, writes = [], []
    for k in range(5):
        out = env.step(td.set(keys.ACTION, 0.02 * (k + 1) * torch.ones(1, 22)))
        statuses.append(out["next", keys.STATUS].item())
        writes.append(len(ioc.ioc.writes))
        td = step_mdp(out, keep_other=True)
    assert statuses[:1] == [0] and statuses[2:] == [STATUS_STUCK_READBACK] * 3
    assert writes[2] == writes[3] == writes[4]  # nothing new written while the magnet does not follow
    assert any("LEBT:Q04:RBV" in e for e in env.events)


def test_lost_ioc_stops_cleanly_naming_the_pv(serve, client):
    ioc, port = serve()
    env = client(port, seed=0, io_timeout=0.5, reconnect_timeout=1.0)
    td = env.reset()
    td = step_mdp(env.step(td.set(keys.ACTION, env.action_spec.zero())), keep_other=True)
    held = np.array([v for _, v in ioc.ioc.writes[-20:]])
    ioc.stop()
    with pytest.raises(MachineLost, match=r"PV 'LEBT:.*not back within 1 s: stopped"):
        env.step(td.set(keys.ACTION, 0.1 * torch.ones(1, 22)))
    assert "holding the last good setting" in env.events[0]
    assert np.array_equal(held, [v for _, v in ioc.ioc.writes[-20:]])  # nothing more was written


def test_batch_must_be_one(serve):
    from esdrl.plants.epics.conf import EPICSConfigError
    from esdrl.plants.epics.env import EPICSEnv

    with pytest.raises(EPICSConfigError, match="plant.batch_size=3"):
        EPICSEnv(batch_size=3)
