"""PushStepper steps and observes a FetchPush sim bit for bit as gym's ``env.step`` / ``_get_obs`` do, and flags
contact at every substep as gym's own pieces with a check after each ``mj_step`` would."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium_robotics.utils import rotations

from esdrl.plants.fetch.contact import BlockContact
from esdrl.plants.fetch.env import GYM_ID
from esdrl.plants.fetch.stepper import EPS4, GYM_OBS_DIM, PushStepper, mat2euler, substep_timer

SEED = 5


def make_sim():
    sim = gym.make(GYM_ID, max_episode_steps=-1).unwrapped
    sim.reset(seed=SEED)
    return sim


def gym_pieces_step(sim, action, contact: BlockContact) -> bool:
    """The reference flag: gym's own ``_set_action``, ``mj_step`` × n_substeps with a check after each,
    ``_step_callback``, and a check of the final state."""
    sim._set_action(np.clip(action, sim.action_space.low, sim.action_space.high))
    touched = False
    for _ in range(sim.n_substeps):
        mujoco.mj_step(sim.model, sim.data)
        touched = contact(sim.data) or touched
    sim._step_callback()
    return contact(sim.data) or touched


def integration_state(sim) -> np.ndarray:
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(sim.model, spec))
    mujoco.mj_getState(sim.model, sim.data, state, spec)
    return state


def gym_row(obs: dict) -> np.ndarray:
    return np.concatenate([obs["observation"], obs["desired_goal"]])


def push_plan(block: np.ndarray) -> list[tuple[np.ndarray, float, int]]:
    """(target, speed, steps): above the point behind the block (actions beyond the bounds, clipped), down to it,
    then through the block towards the table's mid-line (y = 0.75), so the gripper pushes it for many steps."""
    direction = np.array([0.0, -np.sign(block[1] - 0.75), 0.0])
    behind = block - 0.07 * direction
    return [(behind + np.array([0.0, 0.0, 0.1]), 1.5, 10), (behind, 0.5, 15), (block + 0.15 * direction, 0.3, 35)]


@pytest.fixture(scope="module")
def lockstep():
    """Mine, gym's ``env.step`` and gym's pieces stepped with the same actions; per step the three states, the
    observations and the two flags."""
    mine, ref, pieces = make_sim(), make_sim(), make_sim()
    contact = BlockContact(mine.model)
    stepper = PushStepper(mine, contact)
    row = np.zeros(GYM_OBS_DIM + 3)
    stepper.observe(row)
    records = [(row.copy(), gym_row(ref._get_obs()), None, None, None)]
    rng = np.random.default_rng(0)
    for target, speed, steps in push_plan(row[3:6].copy()):
        for _ in range(steps):
            action = np.zeros(4, dtype=np.float32)
            action[:3] = np.clip((target - row[0:3]) / 0.05, -speed, speed) + rng.normal(0.0, 0.1, 3)
            action[3] = rng.uniform(-1.5, 1.5)
            touched = stepper.step(action)
            stepper.observe(row)
            ref_obs = ref.step(action)[0]
            expected_touch = gym_pieces_step(pieces, action, contact)
            states = [integration_state(s) for s in (mine, ref, pieces)]
            records.append((row.copy(), gym_row(ref_obs), touched, expected_touch, states))
    yield records
    for sim in (mine, ref, pieces):
        sim.close()


def test_observation_is_gyms_bit_for_bit(lockstep):
    for mine, gyms, *_ in lockstep:
        assert mine.dtype == gyms.dtype == np.float64
        np.testing.assert_array_equal(mine, gyms)


def test_state_is_gyms_bit_for_bit(lockstep):
    for *_, states in lockstep[1:]:
        np.testing.assert_array_equal(states[0], states[1])
        np.testing.assert_array_equal(states[0], states[2])


def test_contact_flag_is_the_substep_check_of_gyms_pieces(lockstep):
    flags = [(touched, expected) for *_, touched, expected, _ in lockstep[1:]]
    assert [t for t, _ in flags] == [e for _, e in flags]
    assert sum(t for t, _ in flags) >= 15, "the gripper must push the block for the test to mean anything"
    assert not all(t for t, _ in flags)


def test_a_model_that_is_not_fetch_push_is_refused():
    sim = gym.make("FetchPickAndPlace-v4", max_episode_steps=-1).unwrapped
    with pytest.raises(ValueError, match="block_gripper=False"):
        PushStepper(sim, BlockContact(sim.model))
    sim.close()


def test_a_wrong_action_shape_is_refused():
    sim = make_sim()
    with pytest.raises(ValueError, match=r"\(3,\)"):
        PushStepper(sim, BlockContact(sim.model)).step(np.zeros(3, dtype=np.float32))
    sim.close()


def test_mj_forward_writes_no_integration_state():
    """Why the step may run only the stages of the final ``mj_forward`` that something reads: the rest leaves
    the state the next ``mj_step`` starts from (its warm start included) as it was."""
    sim = make_sim()
    stepper = PushStepper(sim, BlockContact(sim.model))
    for _ in range(3):
        stepper.step(np.array([0.3, -0.2, -0.5, 0.0], dtype=np.float32))
    before = integration_state(sim)
    mujoco.mj_forward(sim.model, sim.data)
    np.testing.assert_array_equal(integration_state(sim), before)
    sim.close()


def test_substep_timer_times_each_substep_and_only_while_inside():
    sim = make_sim()
    stepper = PushStepper(sim, BlockContact(sim.model))
    original = mujoco.mj_step
    with substep_timer() as spent:
        for _ in range(3):
            stepper.step(np.zeros(4, dtype=np.float32))
        mujoco.mj_step(sim.model, sim.data, nstep=5)  # a multi-step call (gym's set-up): not a substep
    assert spent["calls"] == 3 * sim.n_substeps and spent["seconds"] > 0.0
    assert mujoco.mj_step is original
    stepper.step(np.zeros(4, dtype=np.float32))
    assert spent["calls"] == 3 * sim.n_substeps
    sim.close()


def test_mat2euler_is_gyms_bit_for_bit():
    rng = np.random.default_rng(0)
    quats = rng.normal(size=(5000, 4))
    mats = list(rotations.quat2mat(quats / np.linalg.norm(quats, axis=-1, keepdims=True)))
    eulers = rng.uniform(-np.pi, np.pi, size=(200, 3))
    eulers[:, 1] = rng.choice([np.pi / 2, -np.pi / 2], size=200)  # gimbal lock: gym's other branch
    mats += list(rotations.euler2mat(eulers))
    branches = set()
    for mat in mats:
        mat = np.ascontiguousarray(mat)
        branches.add(bool(np.sqrt(mat[2, 2] ** 2 + mat[1, 2] ** 2) > EPS4))
        np.testing.assert_array_equal(np.array(mat2euler(mat)), rotations.mat2euler(mat))
    assert branches == {True, False}
