"""One FetchPush-v4 step of an unwrapped gymnasium-robotics sim in lean code, with the contact flag c_t of the
supervisor (paper eq. fetch_switch) seen at every MuJoCo substep.

:class:`PushStepper` replicates ``BaseRobotEnv.step`` for ``MujocoFetchEnv`` with FetchPush's settings
(gymnasium_robotics 1.4.2, ``envs/robot_env.py`` and ``envs/fetch/fetch_env.py``): clip the action to the action
space; ``_set_action`` (the mocap welded to the gripper put on the gripper body, moved by 0.05·a[:3] — computed in
the action's dtype, as gym does — and its quaternion offset by (1, 0, 1, 0); the gripper command is dropped, as
``block_gripper`` does); ``n_substeps`` × ``mj_step`` with a :class:`~esdrl.plants.fetch.contact.BlockContact`
check after each; ``_step_callback`` (both finger joints set to 0, then the stages of ``mj_forward`` named below);
and ``_get_obs``'s 25-dim observation. What gym looks up by name at every call (``mj_name2id`` for each site and
joint, a fresh Jacobian array per velocity) is resolved once, and the MjData arrays read are held as views (MjData's
buffers never move). The same operations on the same float64 values in the same order: the states and observations are
bit-identical to ``env.step`` (tests/plants/fetch/test_stepper.py, test_env.py).

Of the ``mj_forward`` after ``_step_callback`` only the stages something reads are run: the kinematics and the
centre-of-mass frames (``mj_kinematics``, ``mj_comPos``: positions, orientations and site Jacobians for the
observation, the gripper body's pose for the next ``_set_action``) and, while the flag is still False, the collision
pass of the final state (``mj_collision``). The rest (mass matrix, constraints, forces, accelerations) feeds nothing:
the next ``mj_step`` computes it afresh from the integration state, which ``mj_forward`` does not write (its warm
start included). So after a step MjData's accelerations and constraint forces are those of the last substep, not
of the final state, and ``data.contact`` is the final state's only while no contact was seen earlier in the step.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

import mujoco
import numpy as np

from esdrl.plants.fetch.contact import BlockContact, model_id

GRIP_SITE, BLOCK_SITE = "robot0:grip", "object0"
FINGER_JOINTS = ("robot0:l_gripper_finger_joint", "robot0:r_gripper_finger_joint")
"""The joints FetchPush's ``_step_callback`` holds at 0 (``block_gripper``)."""
MOCAP_QUAT_DELTA = np.array([1.0, 0.0, 1.0, 0.0])
"""What ``_set_action`` adds to the mocap's quaternion every step (gym's fixed ``rot_ctrl``)."""
EPS4 = np.finfo(np.float64).eps * 4.0
"""Below this ``cos(pitch)`` gym's ``mat2euler`` takes its gimbal-lock branch (its ``_EPS4``)."""
POSITION_SCALE = 0.05
"""Gym's bound on the gripper's displacement per step [m] (``pos_ctrl *= 0.05``)."""
GYM_OBS_DIM = 25
"""Length of gym's ``observation``."""


class PushStepper:
    """Steps and observes one unwrapped FetchPush sim (``gym.make("FetchPush-v4").unwrapped``) as its ``step`` and
    ``_get_obs`` do; ``contact`` tells block–gripper contact in a collision pass."""

    def __init__(self, sim, contact: BlockContact):
        model, data = sim.model, sim.data
        welds = [i for i in range(model.neq) if model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD]
        if not (sim.block_gripper and sim.has_object and model.nu == 0 and model.nmocap == 1 and len(welds) == 1):
            raise ValueError(
                "PushStepper replicates FetchPush-v4: a blocked gripper, an object, no actuators, one mocap welded "
                f"to the gripper; got block_gripper={sim.block_gripper}, has_object={sim.has_object}, "
                f"nu={model.nu}, nmocap={model.nmocap}, welds={len(welds)}"
            )
        self.sim, self.model, self.data, self.contact = sim, model, data, contact
        self.low, self.high = sim.action_space.low, sim.action_space.high
        self.n_substeps, self.dt = sim.n_substeps, sim.n_substeps * model.opt.timestep  # gym's dt, same product
        # the body the mocap is welded to, found as gym's reset_mocap2body_xpos finds it
        obj1, obj2 = model.eq_obj1id[welds[0]], model.eq_obj2id[welds[0]]
        body = obj2 if model.body_mocapid[obj1] != -1 else obj1
        self.body_xpos, self.body_xquat = data.xpos[body], data.xquat[body]
        self.mocap_pos, self.mocap_quat = data.mocap_pos[0], data.mocap_quat[0]
        grip, block = (model_id(model, mujoco.mjtObj.mjOBJ_SITE, name) for name in (GRIP_SITE, BLOCK_SITE))
        self.grip, self.block = grip, block
        self.grip_xpos, self.block_xpos = data.site_xpos[grip], data.site_xpos[block]
        self.block_xmat = data.site_xmat[block].reshape(3, 3)
        joint = mujoco.mjtObj.mjOBJ_JOINT
        self.finger_qpos = [model.jnt_qposadr[model_id(model, joint, n)] for n in FINGER_JOINTS]
        # gripper_state / gripper_vel: the last two robot joints of gym's robot_get_obs, in its order
        robot = [model_id(model, joint, n) for n in sim._model_names.joint_names if n.startswith("robot")]
        self.gripper_qpos = np.asarray([model.jnt_qposadr[j] for j in robot[-2:]])
        self.gripper_qvel = np.asarray([model.jnt_dofadr[j] for j in robot[-2:]])
        self.jacp_grip, self.jacp_block, self.jacr_block = (np.zeros((3, model.nv)) for _ in range(3))
        self.warnings = data.warning.number

    def step(self, action: np.ndarray) -> bool:
        """One gym step with ``action`` (4,); the contact flag c_t of eq. fetch_switch: True if the block touched the
        gripper link or a finger.

        The flag is the OR over the collision passes of the 20 substeps (the states q_0..q_19 whose contact forces
        act during this step) and over the final state q_20 after ``_step_callback`` (what a check only at step end
        sees), so it is never False where an end-of-step check would say True.
        """
        model, data = self.model, self.data
        action = np.clip(action, self.low, self.high)
        if action.shape != (4,):
            raise ValueError(f"PushStepper.step: action of shape {action.shape}; expected (4,)")
        self.mocap_pos[:] = self.body_xpos + action[:3] * POSITION_SCALE
        self.mocap_quat[:] = self.body_xquat + MOCAP_QUAT_DELTA
        touched = False
        for _ in range(self.n_substeps):
            mujoco.mj_step(model, data)
            touched = touched or self.contact(data)
        for address in self.finger_qpos:
            data.qpos[address] = 0.0
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        if touched:
            return True
        mujoco.mj_collision(model, data)
        return self.contact(data)

    def warning_count(self) -> int:
        """MuJoCo's warnings raised in this sim so far, all kinds together."""
        return sum(self.warnings.tolist())  # a Python sum: a tenth of numpy's on these 8 counters

    def observe(self, out: np.ndarray) -> None:
        """Write gym's 25-dim ``observation`` of the current state, then the sim's goal, into ``out`` (28,):
        gripper position, block position, block − gripper, finger positions, block Euler angles, block velocity
        relative to the gripper's, block angular velocity, gripper velocity, finger velocities (per step: × dt)."""
        model, data, dt = self.model, self.data, self.dt
        mujoco.mj_jacSite(model, data, self.jacp_grip, None, self.grip)
        mujoco.mj_jacSite(model, data, self.jacp_block, self.jacr_block, self.block)
        qvel = data.qvel
        grip_velp = (self.jacp_grip @ qvel) * dt
        out[0:3] = self.grip_xpos
        out[3:6] = self.block_xpos
        out[6:9] = self.block_xpos - self.grip_xpos
        out[9:11] = data.qpos[self.gripper_qpos]
        out[11:14] = mat2euler(self.block_xmat)
        out[14:17] = (self.jacp_block @ qvel) * dt - grip_velp
        out[17:20] = (self.jacr_block @ qvel) * dt
        out[20:23] = grip_velp
        out[23:25] = qvel[self.gripper_qvel] * dt
        out[GYM_OBS_DIM:] = self.sim.goal


def mat2euler(mat: np.ndarray) -> tuple:
    """Euler angles of the rotation matrix ``mat`` (3, 3) as gymnasium-robotics' ``rotations.mat2euler`` gives them,
    for one matrix: the same numpy calls on the same 0-d operands (so the same ``arctan2`` loop, vectorised or not,
    and the same float64 values), only the branch its ``np.where`` keeps evaluated."""
    cy = np.sqrt(mat[..., 2, 2] * mat[..., 2, 2] + mat[..., 1, 2] * mat[..., 1, 2])
    pitch = -np.arctan2(-mat[..., 0, 2], cy)
    if cy > EPS4:
        return -np.arctan2(mat[..., 1, 2], mat[..., 2, 2]), pitch, -np.arctan2(mat[..., 0, 1], mat[..., 0, 0])
    return 0.0, pitch, -np.arctan2(-mat[..., 1, 0], mat[..., 1, 1])


@contextmanager
def substep_timer() -> Iterator[dict]:
    """While inside, every single ``mujoco.mj_step`` call (the substeps of :meth:`PushStepper.step`) is timed:
    yields ``{"seconds": ..., "calls": ...}``, their total time and count so far — MuJoCo's own cost of the steps,
    which scripts/bench_main_job.py and scripts/bench_fetch.py set a rollout against. Gym's multi-step calls (``nstep``:
    setting a sim up) are not counted."""
    original, spent = mujoco.mj_step, {"seconds": 0.0, "calls": 0}

    def timed(model, data, *args, **kwargs):
        if args or kwargs:
            return original(model, data, *args, **kwargs)
        start = time.perf_counter()
        original(model, data)
        spent["seconds"] += time.perf_counter() - start
        spent["calls"] += 1

    mujoco.mj_step = timed
    try:
        yield spent
    finally:
        mujoco.mj_step = original
