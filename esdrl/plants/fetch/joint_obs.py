"""The robot's joint positions and velocities of a FetchPush observation, read from addresses found once.

gymnasium-robotics' ``mujoco_utils.robot_get_obs`` looks every robot joint up by name (``mj_name2id``) and copies
one slice per joint, twice per observation: a sizeable share of an env step beside its 20 ``mj_step``
(``scripts/bench_main_job.py`` prints a step against MuJoCo alone). For
joints of one degree of freedom (all of Fetch's) the same values are ``qpos[addresses]``: :class:`JointAddressUtils`
stands in for the module on one sim, answers ``robot_get_obs`` that way (bit for bit: the same float64 values in
the same order and shape; tests/plants/fetch/test_env.py compares whole steps with gym's own) and hands every
other function to the module.
"""

from __future__ import annotations

from types import ModuleType

import mujoco
import numpy as np


class JointAddressUtils:
    """``utils`` (gymnasium-robotics ``mujoco_utils``) with ``robot_get_obs`` for ``joint_names`` from precomputed
    addresses; any other call, other joint names, or a robot joint of more than one degree of freedom go to the
    module's own code."""

    def __init__(self, utils: ModuleType, model: mujoco.MjModel, joint_names):
        self._utils, self._names = utils, joint_names
        robot = [n for n in joint_names if n.startswith("robot")]
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot]
        scalar = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
        self._ok = bool(robot) and all(i >= 0 and model.jnt_type[i] in scalar for i in ids)
        self._qpos = np.asarray([model.jnt_qposadr[i] for i in ids], dtype=np.int64)
        self._qvel = np.asarray([model.jnt_dofadr[i] for i in ids], dtype=np.int64)

    def __getattr__(self, name):
        return getattr(self._utils, name)

    def robot_get_obs(self, model, data, joint_names):
        if not self._ok or joint_names is not self._names or data.qpos is None:
            return self._utils.robot_get_obs(model, data, joint_names)
        return np.squeeze(data.qpos[self._qpos][:, None]), np.squeeze(data.qvel[self._qvel][:, None])
