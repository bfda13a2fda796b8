"""FetchPushEnv: specs, keys, seeding, truncation, partial reset, goal input, faithfulness to gym's own step."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs, step_mdp

from esdrl.plants.fetch.env import (
    CONTACT_KEY,
    GOAL_SLICE,
    GYM_ID,
    FetchPushEnv,
    env_seeds,
    make_fetch_env,
    make_sims,
    table_top_bounds,
)

N = 3


@pytest.fixture(scope="module")
def env():
    env = FetchPushEnv(num_envs=N, max_steps=5)
    yield env
    env.close()


def fixed_actions(steps: int, n: int, seed: int = 0) -> torch.Tensor:
    return torch.rand(steps, n, 4, generator=torch.Generator().manual_seed(seed)) * 2 - 1


def run(env, seed: int, actions: torch.Tensor):
    """Seeded reset, then one step per action row; returns the stacked rollout."""
    env.set_seed(seed)
    td = env.reset()
    out = []
    for action in actions:
        td["action"] = action
        td = env.step(td)
        out.append(td.clone())
        td = step_mdp(td)
    return torch.stack(out)


def test_check_env_specs(env):
    check_env_specs(env)


def test_keys_shapes_and_dtypes(env):
    td = env.reset()
    assert env.batch_size == (N,)
    assert td["observation"].shape == (N, 28) and td["observation"].dtype == torch.float32
    for key in ("contact", "success"):
        assert td["diag", key].shape == (N, 1) and td["diag", key].dtype == torch.bool
    for key in ("d1", "d2"):
        assert td["diag", key].shape == (N, 1)
    for key in ("grip_pos", "block_pos"):
        assert td["diag", key].shape == (N, 3)
    assert td["plant", "goal"].shape == (N, 3)
    assert td["plant", "step"].dtype == torch.int64 and not td["plant", "step"].any()
    assert td["diag", "status"].dtype == torch.int64 and not td["diag", "status"].any()
    assert td["diag", "objective"].shape == (N, 1)
    assert torch.equal(td["observation"][:, GOAL_SLICE], td["plant", "goal"])
    low, high = env.action_spec.space.low, env.action_spec.space.high
    assert env.action_spec.shape == (N, 4) and (low == -1).all() and (high == 1).all()
    assert ("plant", "goal") in env.state_spec.keys(True)


def test_same_seed_same_numbers_and_stationary_goal(env):
    actions = fixed_actions(4, N)
    a, b, c = run(env, 7, actions), run(env, 7, actions), run(env, 8, actions)
    assert torch.equal(a["next", "observation"], b["next", "observation"])
    assert not torch.equal(a["next", "observation"], c["next", "observation"])
    assert not torch.equal(a["observation"][0, 0], a["observation"][0, 1]), "envs of one batch must differ"
    assert (a["next", "plant", "goal"] == a["plant", "goal"][:1]).all(), "without a transform the goal stays put"


def test_truncated_at_max_steps(env):
    rollout = run(env, 0, fixed_actions(6, N))
    truncated = rollout["next", "truncated"].squeeze(-1)
    assert truncated.tolist() == [[False] * N] * 4 + [[True] * N] * 2
    assert torch.equal(rollout["next", "done"], rollout["next", "truncated"])
    assert not rollout["next", "terminated"].any()
    assert rollout["next", "plant", "step"][:, 0, 0].tolist() == [1, 2, 3, 4, 5, 6]


def test_outputs_do_not_alias_internal_state(env):
    td = env.reset()
    td["action"] = torch.zeros(N, 4)
    first = env.step(td)["next"]
    kept = first.clone()
    later = step_mdp(td)
    later["action"] = torch.ones(N, 4)
    env.step(later)
    assert (first == kept).all()


def test_partial_reset_touches_only_masked_envs(env):
    env.set_seed(1)
    td = env.reset()
    for action in fixed_actions(3, N):
        td["action"] = action
        td = step_mdp(env.step(td))
    before = td.clone()
    td["_reset"] = torch.tensor([[True], [False], [False]])
    after = env.reset(td)
    assert after["plant", "step"].squeeze(-1).tolist() == [0, 3, 3]
    assert torch.equal(after["observation"][1:], before["observation"][1:])
    assert not torch.equal(after["observation"][0], before["observation"][0])


def test_step_uses_the_goal_of_the_input(env):
    td = env.reset()
    goal = td["diag", "block_pos"].clone()
    goal[0, 0] += 0.2  # env 0 far from its goal, the others on it
    td["plant", "goal"] = goal
    td["action"] = torch.zeros(N, 4)
    nxt = env.step(td)["next"]
    assert torch.equal(nxt["plant", "goal"], goal)
    assert torch.equal(nxt["observation"][:, GOAL_SLICE], goal)
    np.testing.assert_array_equal(env.sims[0].goal, goal[0].double().numpy())
    assert nxt["diag", "success"].squeeze(-1).tolist() == [False, True, True]


def test_stepping_is_bit_identical_to_gym_step_and_reward_matches_positions():
    """Our own substep loop reproduces gym's ``env.step`` exactly (same seed, same actions, beyond-bound included),
    in the first sim (gym's own) and in the copies of it."""
    n, seed = 3, 123
    env = FetchPushEnv(num_envs=n, max_steps=100)
    refs = [gym.make(GYM_ID, max_episode_steps=-1) for _ in range(n)]
    env.set_seed(seed)
    td = env.reset()
    for sim, ref, s in zip(env.sims, refs, env_seeds(seed, n)):
        ref_obs, _ = ref.reset(seed=s)
        np.testing.assert_array_equal(sim._get_obs()["observation"], ref_obs["observation"])
        np.testing.assert_array_equal(sim.goal, ref_obs["desired_goal"])
    rng = np.random.default_rng(0)
    for _ in range(20):
        actions = rng.uniform(-1.5, 1.5, size=(n, 4)).astype(np.float32)
        td["action"] = torch.from_numpy(actions)
        td = env.step(td)
        for i, (sim, ref) in enumerate(zip(env.sims, refs)):
            ref_obs, _, _, _, info = ref.step(actions[i])
            np.testing.assert_array_equal(sim._get_obs()["observation"], ref_obs["observation"])
            np.testing.assert_array_equal(sim.data.qpos, ref.unwrapped.data.qpos)
            np.testing.assert_array_equal(sim.data.qvel, ref.unwrapped.data.qvel)
            grip, block, goal = ref_obs["observation"][0:3], ref_obs["observation"][3:6], ref_obs["desired_goal"]
            d2 = np.linalg.norm(block - goal)
            expected = -(np.linalg.norm(grip - block) + d2) + 2.0 * (d2 < 0.05)
            assert td["next", "reward"][i].item() == pytest.approx(expected, abs=1e-5)
            assert td["next", "diag", "success"][i].item() == bool(info["is_success"])
            assert td["next", "diag", "objective"][i].item() == td["next", "reward"][i].item()
        td = step_mdp(td)
    for ref in refs:
        ref.close()
    env.close()


def full_state(sim) -> np.ndarray:
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS | mujoco.mjtState.mjSTATE_WARMSTART
    state = np.empty(mujoco.mj_stateSize(sim.model, spec))
    mujoco.mj_getState(sim.model, sim.data, state, spec)
    return state


def test_a_copied_sim_is_a_fresh_gym_sim_of_its_own():
    sims = make_sims(3)
    fresh = gym.make(GYM_ID, max_episode_steps=-1).unwrapped
    for sim in sims:
        np.testing.assert_array_equal(full_state(sim), full_state(fresh))
        np.testing.assert_array_equal(sim.data.site_xpos, fresh.data.site_xpos)
        assert sim.model is sims[0].model and sim.mujoco_renderer.data is sim.data
    first, copy = sims[0], sims[1]
    assert copy.data is not first.data and copy.goal is not first.goal
    assert copy.action_space is not first.action_space and copy.observation_space is not first.observation_space
    before = full_state(copy)
    mujoco.mj_step(first.model, first.data)
    np.testing.assert_array_equal(full_state(copy), before)
    assert not np.array_equal(full_state(first), before)
    fresh.close()


def test_table_top_bounds_from_model():
    assert table_top_bounds() == pytest.approx((1.05, 1.55, 0.40, 1.10))


def test_env_seeds_are_deterministic_and_distinct():
    assert env_seeds(5, 4) == env_seeds(5, 4)
    assert len(set(env_seeds(5, 4))) == 4
    with pytest.raises(ValueError, match="seed=-1"):
        env_seeds(-1, 2)


@pytest.mark.slow  # ~17 s on 2 cores: each worker is a spawned process importing torch, torchrl and MuJoCo
def test_parallel_env_of_batched_envs():
    penv = make_fetch_env(num_envs=2, num_workers=2, max_steps=3)
    try:
        assert penv.batch_size == (2, 1)
        check_env_specs(penv)
        rollout = penv.rollout(4, break_when_any_done=False)
        assert rollout["next", "diag", "contact"].shape == (2, 1, 4, 1)  # time follows the batch dims
        assert rollout["next", "plant", "step"][..., -1, 0].tolist() == [[1], [1]]  # truncated at 3, reset, 1 step
    finally:
        penv.close()


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"num_envs": 3, "num_workers": 2}, "num_envs=3"), ({"num_envs": 2, "num_workers": 0}, "num_workers=0")],
)
def test_make_fetch_env_rejects_bad_layout(kwargs, field):
    with pytest.raises(ValueError, match=field):
        make_fetch_env(**kwargs)


@pytest.mark.parametrize(("kwargs", "field"), [({"num_envs": 0}, "num_envs=0"), ({"max_steps": 0}, "max_steps=0")])
def test_constructor_rejects_bad_sizes(kwargs, field):
    with pytest.raises(ValueError, match=field):
        FetchPushEnv(**kwargs)


def test_plant_state_carries_a_run_on_in_another_env_bit_for_bit():
    first, second = FetchPushEnv(2, max_steps=10, seed=3), FetchPushEnv(2, max_steps=10, seed=99)
    generator = torch.Generator().manual_seed(0)

    def act(td):
        td["action"] = torch.rand(2, 4, generator=generator) * 2 - 1
        return td

    td = first.reset()
    for _ in range(7):
        _, td = first.step_and_maybe_reset(act(td))
    second.reset()
    second.load_plant_state(first.plant_state())
    other = td.clone()
    for _ in range(12):  # past the step limit: the resets draw from the carried-over generators
        out, td = first.step_and_maybe_reset(act(td))
        other["action"] = td["action"].clone()
        out_other, other = second.step_and_maybe_reset(other)
        assert torch.equal(out["next", "observation"], out_other["next", "observation"])
        assert torch.equal(out["next", *CONTACT_KEY], out_other["next", *CONTACT_KEY])


def test_plant_state_of_another_size_is_rejected():
    with pytest.raises(ValueError, match="num_envs=1"):
        FetchPushEnv(1).load_plant_state(FetchPushEnv(2).plant_state())


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_a_nonfinite_action_holds_the_sim_and_fails_the_env_with_the_worst_reward(bad):
    """MuJoCo would reset the sim on a NaN (the gripper jumps) and np.clip makes inf a valid action."""
    from esdrl import keys
    from esdrl.plants.fetch.env import FAILURE_REWARD, GRIP_KEY, SUCCESS_KEY, FetchStatus

    env = FetchPushEnv(num_envs=2, seed=0)
    td = env.reset()
    action = torch.zeros(2, 4)
    action[1, 0] = bad
    td.set(keys.ACTION, action)
    out = env.step(td)["next"]
    assert out[keys.STATUS][:, 0].tolist() == [FetchStatus.OK, FetchStatus.NONFINITE_ACTION]
    assert out[keys.REWARD][1, 0] == FAILURE_REWARD == out[keys.OBJECTIVE][1, 0] and not out[SUCCESS_KEY][1, 0]
    assert out[keys.REWARD][0, 0] > FAILURE_REWARD
    assert out["terminated"][:, 0].tolist() == [False, True] and out["done"][1, 0]
    assert torch.equal(out[GRIP_KEY][1], td[GRIP_KEY][1])  # held, not reset by MuJoCo
    assert torch.isfinite(out[keys.OBSERVATION]).all()


def test_a_mujoco_warning_in_the_step_sets_sim_warning_for_that_sim_only():
    from esdrl import keys
    from esdrl.plants.fetch.env import FetchStatus

    env = FetchPushEnv(num_envs=2, seed=0)
    td = env.reset()
    env.sims[1].data.qvel[:] = 1e30  # MuJoCo warns (huge velocity) and resets that sim
    td.set(keys.ACTION, torch.zeros(2, 4))
    td = step_mdp(env.step(td))
    assert td[keys.STATUS][:, 0].tolist() == [FetchStatus.OK, FetchStatus.SIM_WARNING]
    td.set(keys.ACTION, torch.zeros(2, 4))
    assert env.step(td)["next", *keys.STATUS][:, 0].tolist() == [FetchStatus.OK, FetchStatus.OK]
    env.close()
