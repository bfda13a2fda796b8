"""AttributeDrift: a named attribute of the unwrapped Gymnasium env follows its schedule in steps, across
resets, and changes what the plant does."""

import math

import pytest
import torch

from esdrl import keys
from esdrl.plants.gym_plant import GymPlant, unwrapped_envs
from esdrl.transforms.attribute_drift import AttributeDrift


def test_gravity_follows_the_schedule():
    env = GymPlant("Pendulum-v1", batch_size=2, seed=0)
    drift = AttributeDrift("g", steps=[0, 10], values=[0.0, 5.0])
    env.append_transform(drift)
    env.rollout(5, break_when_any_done=False)
    assert [e.g for e in unwrapped_envs(env)] == [pytest.approx(10.0 + 5.0 * 4 / 10)] * 2  # set before step 5
    env.reset()  # the machine's time runs on
    env.rollout(10, break_when_any_done=False)
    assert unwrapped_envs(env)[0].g == pytest.approx(15.0)
    assert drift.value(3) == pytest.approx(11.5)


def test_sinusoid_and_the_drift_changes_the_dynamics():
    def run(transform):
        env = GymPlant("Pendulum-v1", batch_size=1, seed=3)
        if transform is not None:
            env.append_transform(transform)
        return env.rollout(20, lambda td: td.set(keys.ACTION, torch.zeros(1, 1)))[keys.OBSERVATION]

    still = run(None)
    assert torch.equal(still, run(AttributeDrift("g")))  # a zero drift changes nothing
    assert not torch.equal(still, run(AttributeDrift("g", amplitude=4.0, nu=math.pi / 10)))
    assert AttributeDrift("m", base=1.0, amplitude=0.5, nu=math.pi / 2).value(1) == pytest.approx(1.5)


def test_bad_attribute_is_named():
    env = GymPlant("Pendulum-v1", batch_size=1, seed=0)
    env.append_transform(AttributeDrift("gravity"))
    with pytest.raises(AttributeError, match="attribute='gravity' is invalid"):
        env.reset()
    with pytest.raises(ValueError, match="attribute='1g'"):
        AttributeDrift("1g")
