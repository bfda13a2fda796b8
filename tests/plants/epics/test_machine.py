"""The simulated machine behind the soft IOC: moving on from a step's output (``advance``) whenever the IOC gets to
it gives the same measurements, bit for bit, as moving on at once, as a rollout does."""

import numpy as np

from esdrl.plants.epics.machine import SimulatedMachine
from esdrl.plants.epics.pvmap import load_pv_map
from tests.plants.epics.conftest import ioc_conf


def test_advance_later_or_at_once_measures_the_same():
    conf = ioc_conf(seed=3)
    pv_map = load_pv_map(conf.pvs)
    at_once, later = SimulatedMachine(conf.machine, pv_map), SimulatedMachine(conf.machine, pv_map)
    first = [machine.reset() for machine in (at_once, later)]
    np.testing.assert_array_equal(first[0].observation, first[1].observation)
    rng = np.random.default_rng(0)
    setting = first[0].readback.copy()
    for step in range(8):
        setting = np.clip(setting + 0.2 * rng.standard_normal(setting.size), 0.0, 6.0)
        a = at_once.step(setting)
        at_once.advance()
        b = later.step(setting)  # advances itself first, from the step before
        assert later._last_out is not None  # not moved on yet: the IOC does it once the readings have left
        for field in ("readback", "observation"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=f"{step} {field}")
        assert (a.objective, a.status, a.counter) == (b.objective, b.status, b.counter)
        for key in a.diagnostics:
            np.testing.assert_array_equal(a.diagnostics[key], b.diagnostics[key])
    later.advance()
    later.advance()  # once only: nothing left to move on from
    assert later._last_out is None
