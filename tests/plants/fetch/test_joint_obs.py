"""The robot's joint readings by address equal gymnasium-robotics' lookup by name, bit for bit."""

import gymnasium as gym
import numpy as np
from gymnasium_robotics.utils import mujoco_utils

from esdrl.plants.fetch.env import GYM_ID
from esdrl.plants.fetch.joint_obs import JointAddressUtils


def test_robot_joints_by_address_equal_the_lookup_by_name():
    sim = gym.make(GYM_ID, max_episode_steps=-1).unwrapped
    sim.reset(seed=3)
    names = sim._model_names.joint_names
    fast = JointAddressUtils(mujoco_utils, sim.model, names)
    for action in np.random.default_rng(0).uniform(-1, 1, size=(5, 4)):
        sim.step(action)
        for mine, theirs in zip(
            fast.robot_get_obs(sim.model, sim.data, names), mujoco_utils.robot_get_obs(sim.model, sim.data, names)
        ):
            assert mine.dtype == theirs.dtype and mine.shape == theirs.shape
            np.testing.assert_array_equal(mine, theirs)
    assert fast.get_site_xpos is mujoco_utils.get_site_xpos  # everything else is the module's
    other = [n for n in names if n.startswith("robot")][:2]
    np.testing.assert_array_equal(
        fast.robot_get_obs(sim.model, sim.data, other)[0], mujoco_utils.robot_get_obs(sim.model, sim.data, other)[0]
    )
    sim.close()
