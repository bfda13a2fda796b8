"""Client-side limits: a non-finite request writes nothing, bounds and the ramp clip, and the last check refuses
anything unsafe."""

import numpy as np
import pytest

from esdrl.plants.epics.limits import SetpointGuard, UnsafeWrite
from esdrl.plants.epics.pvmap import Limits

NAMES = ("A", "B", "C")


def test_nan_request_is_refused_whole():
    guard = SetpointGuard(Limits((0.0,) * 3, (6.0,) * 3), NAMES)
    setting, clipped = guard.safe(np.array([1.0, np.nan, 2.0]), np.ones(3))
    assert setting is None and clipped == 0
    assert guard.safe(np.array([1.0, np.inf, 2.0]), np.ones(3))[0] is None


def test_bounds_then_ramp():
    guard = SetpointGuard(Limits((0.0,) * 3, (6.0,) * 3, (0.5,) * 3), NAMES)
    setting, clipped = guard.safe(np.array([-3.0, 9.0, 1.2]), np.array([0.2, 5.9, 1.0]))
    np.testing.assert_allclose(setting, [0.0, 6.0, 1.2])
    assert clipped == 2
    setting, clipped = guard.safe(np.array([3.0, 3.0, 1.2]), np.array([0.2, 5.9, 1.0]))
    np.testing.assert_allclose(setting, [0.7, 5.4, 1.2])  # at most 0.5 per step
    assert clipped == 2


def test_check_refuses_unsafe_values_by_name():
    guard = SetpointGuard(Limits((0.0,) * 3, (6.0,) * 3, (0.5,) * 3), NAMES)
    guard.check(np.array([1.0, 2.0, 3.0]), np.array([1.0, 2.0, 3.0]))
    with pytest.raises(UnsafeWrite, match="'B'"):
        guard.check(np.array([1.0, 7.0, 3.0]), np.array([1.0, 6.0, 3.0]))
    with pytest.raises(UnsafeWrite, match="'C'.*ramp"):
        guard.check(np.array([1.0, 2.0, 4.0]), np.array([1.0, 2.0, 3.0]))
    with pytest.raises(UnsafeWrite, match="'A'"):
        guard.check(np.array([np.nan, 2.0, 3.0]), np.array([1.0, 2.0, 3.0]))
    guard.check(np.array([np.nan, 2.0, 3.0]), np.array([1.0, 2.0, 3.0]), rows=[1, 2])  # A is not written
