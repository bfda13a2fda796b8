"""Block–gripper contact flag c_t of the supervisor (paper eq. fetch_switch), seen at every MuJoCo substep.

One FetchPush step is ``n_substeps`` = 20 calls of ``mj_step``; the gripper can touch the block and bounce off
within them, so a check only after the step misses most contacts of a slow push. :func:`step_detecting_contact`
therefore runs the substeps itself, replicating gymnasium-robotics ``BaseRobotEnv.step`` /
``MujocoRobotEnv._mujoco_step`` (gymnasium_robotics 1.4.2, ``envs/robot_env.py``): clip the action,
``_set_action``, ``n_substeps`` × ``mj_step``, ``_step_callback``, ``_get_obs`` — with a contact check after each
substep. The states it produces are bit-identical to ``env.step`` (tests/plants/fetch/test_env.py).

"Contact" is MuJoCo's own: a pair in ``data.contact`` (the robot geoms carry a 1 mm margin, inside which MuJoCo
already generates the contact constraint).
"""

import mujoco
import numpy as np

BLOCK_GEOM = "object0"
GRIPPER_GEOMS = ("robot0:gripper_link", "robot0:r_gripper_finger_link", "robot0:l_gripper_finger_link")


class BlockContact:
    """Tells whether ``data.contact`` holds a block–gripper/finger pair; geom ids resolved once by name."""

    def __init__(self, model: mujoco.MjModel):
        block = _geom_id(model, BLOCK_GEOM)
        gripper = [_geom_id(model, name) for name in GRIPPER_GEOMS]
        self._pairs = {(block, g) for g in gripper} | {(g, block) for g in gripper}  # either order in data.contact

    def __call__(self, data: mujoco.MjData) -> bool:
        """True if the block touches the gripper link or a finger in the contacts of the last collision pass."""
        return not self._pairs.isdisjoint(map(tuple, data.contact.geom.tolist()))


def step_detecting_contact(sim, action: np.ndarray, contact: BlockContact) -> tuple[dict, bool]:
    """One gym step of the unwrapped FetchPush ``sim``; returns (gym observation dict, block touched).

    The flag is the OR over the collision passes of the 20 substeps (the states q_0..q_19 whose contact forces
    act during this step) and over the final state q_20 after ``_step_callback`` (what a check only at step end
    sees), so it is never False where an end-of-step check would say True.
    """
    action = np.clip(action, sim.action_space.low, sim.action_space.high)
    sim._set_action(action)
    touched = False
    for _ in range(sim.n_substeps):
        mujoco.mj_step(sim.model, sim.data)
        touched = touched or contact(sim.data)
    sim._step_callback()
    touched = touched or contact(sim.data)
    return sim._get_obs(), touched


def _geom_id(model: mujoco.MjModel, name: str) -> int:
    geom_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
    if geom_id < 0:
        raise ValueError(f"geom {name!r} not found in the MuJoCo model; expected the FetchPush model's geoms")
    return geom_id
