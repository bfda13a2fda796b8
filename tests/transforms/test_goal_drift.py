"""GoalDrift: g_x = g_x0 + R sin(2πt/T), g_y = g_y0 + R cos(2πt/T); observation, reward and success follow it."""

import math

import numpy as np
import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

from esdrl.plants.fetch.env import FetchPushEnv
from esdrl.transforms.goal_drift import GoalDrift, circle_goal_xy

R, T = 0.10, 200
CX, CY = 1.30, 0.75  # default centre: middle of the table top x ∈ [1.05, 1.55], y ∈ [0.40, 1.10]
# t: expected (g_x, g_y) at the quarter points of the circle
QUARTERS = {0: (CX, CY + R), 50: (CX + R, CY), 100: (CX, CY - R), 150: (CX - R, CY), 200: (CX, CY + R)}


@pytest.fixture(scope="module")
def base():
    env = FetchPushEnv(num_envs=2, max_steps=250)
    yield env
    env.close()


@pytest.fixture(scope="module")
def rollout(base):
    env = TransformedEnv(base, GoalDrift())
    env.set_seed(3)
    torch.manual_seed(0)
    return env.rollout(200, break_when_any_done=False)


def hand_terms(observation: torch.Tensor):
    """d2, success and reward r = −(d1 + d2) + 2·1[d2 < 0.05] from the observation's positions alone (float64)."""
    obs = observation.double()
    grip, block, goal = obs[..., 0:3], obs[..., 3:6], obs[..., 25:28]
    d1, d2 = (grip - block).norm(dim=-1), (block - goal).norm(dim=-1)
    return d2, d2 < 0.05, -(d1 + d2) + 2.0 * (d2 < 0.05)


def test_formula_at_quarter_periods():
    t = torch.tensor(list(QUARTERS)).unsqueeze(-1)
    got = circle_goal_xy(t, (CX, CY), R, T)
    np.testing.assert_allclose(got.numpy(), np.array(list(QUARTERS.values())), atol=1e-12)


def test_default_centre_is_table_middle():
    drift = GoalDrift()
    assert drift.centre == pytest.approx((CX, CY))
    assert (drift.radius, drift.period) == (R, T)


def test_goal_follows_the_circle_in_a_rollout(rollout):
    nxt = rollout["next"]
    for t, (gx, gy) in QUARTERS.items():
        root = rollout[:, t] if t < 200 else nxt[:, t - 1]
        assert (root["plant", "step"] == t).all()
        goal = root["plant", "goal"]
        np.testing.assert_allclose(goal[:, :2].numpy(), [[gx, gy]] * 2, atol=1e-6)
    z = torch.cat([rollout["plant", "goal"][..., 2], nxt["plant", "goal"][..., 2]], dim=1)
    assert (z == z[:, :1]).all(), "g_z is fixed"


def test_observation_reward_and_success_use_the_moved_goal(rollout):
    for td in (rollout, rollout["next"]):
        assert torch.equal(td["observation"][..., 25:28], td["plant", "goal"])
        d2, success, objective = hand_terms(td["observation"])
        np.testing.assert_allclose(td["diag", "d2"].squeeze(-1).numpy(), d2.numpy(), atol=1e-6)
        assert torch.equal(td["diag", "success"].squeeze(-1), success)
        np.testing.assert_allclose(td["diag", "objective"].squeeze(-1).numpy(), objective.numpy(), atol=1e-5)
    _, _, reward = hand_terms(rollout["next", "observation"])
    np.testing.assert_allclose(rollout["next", "reward"].squeeze(-1).numpy(), reward.numpy(), atol=1e-5)


def test_success_flag_follows_the_moving_goal(base):
    """Centre the circle so g(0) sits on env 0's block: success at t≈0, none a quarter period later."""
    base.set_seed(11)
    block = base.reset()["diag", "block_pos"][0]
    env = TransformedEnv(base, GoalDrift(centre=(block[0].item(), block[1].item() - R)))
    env.set_seed(11)
    td = env.reset()
    assert td["diag", "success"][0].item()
    success, rewards = [], []
    for _ in range(50):
        td["action"] = torch.zeros(2, 4)
        td = env.step(td)
        success.append(td["next", "diag", "success"][0].item())
        rewards.append(td["next", "reward"][0].item())
        td = step_mdp(td)
    assert success[0] and not success[-1]
    _, hand_success, hand_reward = hand_terms(td["observation"][0])
    assert not hand_success and rewards[-1] == pytest.approx(hand_reward.item(), abs=1e-5)
    assert rewards[0] > 1.0 > rewards[-1], "the +2 bonus comes and goes with the moving goal"


def test_partial_reset_restarts_time_of_reset_envs_only(base):
    env = TransformedEnv(base, GoalDrift())
    td = env.reset()
    for _ in range(3):
        td["action"] = torch.zeros(2, 4)
        td = step_mdp(env.step(td))
    td["_reset"] = torch.tensor([[True], [False]])
    td = env.reset(td)
    assert td["plant", "step"].squeeze(-1).tolist() == [0, 3]
    expected = circle_goal_xy(torch.tensor([[0], [3]]), (CX, CY), R, T).float()
    np.testing.assert_allclose(td["plant", "goal"][:, :2].numpy(), expected.numpy(), atol=1e-6)
    assert torch.equal(td["observation"][..., 25:28], td["plant", "goal"])


def test_check_env_specs(base):
    check_env_specs(TransformedEnv(base, GoalDrift()))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"centre": (1.50, 0.75)}, "centre="),  # x + R = 1.60 > 1.55
        ({"centre": (1.30, 0.45)}, "centre="),  # y − R = 0.35 < 0.40
        ({"radius": 0.30}, "radius=0.3"),  # wider than the table's half-width 0.25
        ({"radius": 0.0}, "radius=0.0"),
        ({"period": 0}, "period=0"),
    ],
)
def test_rejects_bad_config_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        GoalDrift(**kwargs)


def test_period_and_radius_are_config():
    drift = GoalDrift(radius=0.05, period=40, centre=(1.2, 0.8))
    goal = drift.goal_at(torch.tensor([[10]]), torch.tensor([[0.0, 0.0, 0.42]]))
    assert goal.squeeze(0).tolist() == pytest.approx([1.2 + 0.05 * math.sin(math.pi / 2), 0.8, 0.42], abs=1e-6)


def test_an_episode_centred_circle_starts_about_each_initial_goal_clipped_to_the_table(base):
    from esdrl.transforms.goal_drift import CENTRE_KEY

    drift = GoalDrift(centre="episode")
    inner = torch.tensor([[1.32, 0.70, 0.42], [1.52, 0.42, 0.42]])  # the second lies within R of the edges
    centre = drift.episode_centre(inner)
    assert centre.flatten().tolist() == pytest.approx([1.32, 0.70, 1.45, 0.50], abs=1e-3)  # table x ≤ 1.55, y ≥ 0.40
    env = TransformedEnv(base, drift)
    check_env_specs(env)
    env.set_seed(5)
    td = env.reset()
    start = td[CENTRE_KEY].clone()
    for _ in range(3):
        td["action"] = torch.zeros(2, 4)
        td = step_mdp(env.step(td))
    assert torch.equal(td[CENTRE_KEY], start)  # the centre stays the episode's
    expected = circle_goal_xy(torch.tensor([[3], [3]]), start, R, T).float()
    np.testing.assert_allclose(td["plant", "goal"][:, :2].numpy(), expected.numpy(), atol=1e-6)
    td["_reset"] = torch.tensor([[False], [True]])
    td = env.reset(td)
    assert torch.equal(td[CENTRE_KEY][0], start[0]) and not torch.equal(td[CENTRE_KEY][1], start[1])
    with pytest.raises(ValueError, match="centre='middle' is invalid"):
        GoalDrift(centre="middle")
