"""Contact flag c_t on a scripted push: False far away, True while pushing, and seen at substeps an end check misses."""

import mujoco
import pytest
import torch
from torchrl.envs.utils import step_mdp

from esdrl.plants.fetch.contact import BlockContact
from esdrl.plants.fetch.env import FetchPushEnv

SEED = 1
FAR = 0.08  # m; gripper–block distance beyond which nothing can touch (block half-size 2.5 cm, fingers ~4 cm)
PRESSED = 0.045  # m; while pushing, the gripper sits ~4.1 cm from the block centre


def scripted_push(env: FetchPushEnv) -> tuple[list[dict], float]:
    """Lift, move behind the block, descend, push it towards the table's mid-line.

    Returns one record per step and how far (m) the block moved.
    """
    env.set_seed(SEED)
    td = env.reset()
    end_check = BlockContact(env.sims[0].model)
    block = td["diag", "block_pos"][0].clone()
    push_dir = torch.tensor([0.0, -float(torch.sign(block[1] - 0.75)), 0.0])  # the table's mid-line is y = 0.75
    behind = block - 0.07 * push_dir

    def above(p: torch.Tensor) -> torch.Tensor:
        return torch.stack([p[0], p[1], block[2] + 0.1])

    grip0 = td["diag", "grip_pos"][0].clone()
    plan = [
        (above(grip0), 1.0, 10, "lift"),
        (above(behind), 1.0, 15, "over"),
        (behind, 0.5, 15, "down"),
        (block + 0.12 * push_dir, 0.3, 20, "push"),
    ]
    records = []
    for target, speed, steps, phase in plan:
        for _ in range(steps):
            action = torch.zeros(1, 4)
            action[0, :3] = ((target - td["diag", "grip_pos"][0]) / 0.05).clamp(-speed, speed)
            td["action"] = action
            td = env.step(td)
            nxt = td["next"]
            sim = env.sims[0]
            mujoco.mj_collision(sim.model, sim.data)  # the final state's contacts (the step skips them once touched)
            records.append(
                {
                    "phase": phase,
                    "substep": nxt["diag", "contact"].item(),
                    "end": end_check(sim.data),  # what a check only after the step would see
                    "d1": nxt["diag", "d1"].item(),
                }
            )
            td = step_mdp(td)
    return records, (td["diag", "block_pos"][0] - block).abs().max().item()


@pytest.fixture(scope="module")
def push():
    env = FetchPushEnv(num_envs=1, max_steps=200)
    yield scripted_push(env)
    env.close()


@pytest.fixture(scope="module")
def records(push):
    return push[0]


def test_no_contact_while_far(records):
    far = [r for r in records if r["d1"] > FAR]
    assert len(far) >= 25
    assert not any(r["substep"] for r in far)
    assert not any(r["substep"] for r in records if r["phase"] != "push")


def test_contact_while_pressed_against_the_block(push):
    records, block_moved = push
    pressed = [r for r in records if r["phase"] == "push" and r["d1"] < PRESSED]
    assert len(pressed) >= 15
    assert all(r["substep"] for r in pressed)
    assert block_moved > 0.1


def test_substep_detection_catches_what_an_end_check_misses(records):
    substep = sum(r["substep"] for r in records)
    end = sum(r["end"] for r in records)
    print(
        f"\nscripted push (seed {SEED}, {len(records)} steps): contact at any substep in {substep} steps, "
        f"at step end in {end}"
    )
    assert all(r["substep"] for r in records if r["end"]), "the substep flag must include the end-of-step state"
    assert substep > end


def test_missing_geom_is_named():
    xml = "<mujoco><worldbody><geom name='floor' size='1 1 1' type='plane'/></worldbody></mujoco>"
    model = mujoco.MjModel.from_xml_string(xml)
    with pytest.raises(ValueError, match="object0"):
        BlockContact(model)
