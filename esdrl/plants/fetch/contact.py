"""Block–gripper contact flag c_t of the supervisor (paper eq. fetch_switch), seen at every MuJoCo substep.

One FetchPush step is ``n_substeps`` = 20 calls of ``mj_step``; the gripper can touch the block and bounce off
within them, so a check only after the step misses most contacts of a slow push.
:class:`~esdrl.plants.fetch.stepper.PushStepper` therefore runs the substeps itself and asks :class:`BlockContact`
after each.

"Contact" is MuJoCo's own: a pair in ``data.contact`` (the robot geoms carry a 1 mm margin, inside which MuJoCo
already generates the contact constraint).
"""

import mujoco

BLOCK_GEOM = "object0"
GRIPPER_GEOMS = ("robot0:gripper_link", "robot0:r_gripper_finger_link", "robot0:l_gripper_finger_link")


class BlockContact:
    """Tells whether ``data.contact`` holds a block–gripper/finger pair; geom ids resolved once by name."""

    def __init__(self, model: mujoco.MjModel):
        block = model_id(model, mujoco.mjtObj.mjOBJ_GEOM, BLOCK_GEOM)
        gripper = [model_id(model, mujoco.mjtObj.mjOBJ_GEOM, name) for name in GRIPPER_GEOMS]
        self._pairs = {(block, g) for g in gripper} | {(g, block) for g in gripper}  # either order in data.contact

    def __call__(self, data: mujoco.MjData) -> bool:
        """True if the block touches the gripper link or a finger in the contacts of the last collision pass."""
        return not self._pairs.isdisjoint(map(tuple, data.contact.geom.tolist()))


def model_id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    """The id of the ``kind`` object ``name`` (a geom, site, joint...) in ``model``; ValueError naming it if absent."""
    found = mujoco.mj_name2id(model, kind, name)
    if found < 0:
        raise ValueError(f"{kind.name} {name!r} not found in the MuJoCo model; expected the FetchPush model's")
    return found
