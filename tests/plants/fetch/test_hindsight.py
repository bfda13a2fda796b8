"""HER relabelling for FetchPush: the goal slots of both observations and the paper's reward follow the new goal."""

import pytest
import torch

from esdrl import keys
from esdrl.plants.fetch.env import BLOCK_KEY, GOAL_KEY, GOAL_SLICE, GRIP_KEY, FetchPushEnv
from esdrl.plants.fetch.hindsight import fetch_goal_relabelling
from esdrl.plants.fetch.reward import TrainingRewardSpec


@pytest.fixture(scope="module")
def transitions():
    env = FetchPushEnv(num_envs=3, seed=4)
    generator = torch.Generator().manual_seed(0)
    policy = lambda td: td.set(keys.ACTION, torch.rand(3, 4, generator=generator) * 2 - 1)
    data = env.rollout(6, policy).reshape(-1)
    env.close()
    return data


def test_relabelling_with_the_original_goal_reproduces_the_plant(transitions):
    data = transitions.clone()
    reward = fetch_goal_relabelling().relabel(data)
    assert torch.allclose(reward, transitions["next", keys.REWARD], atol=1e-6)
    assert torch.equal(data[keys.OBSERVATION], transitions[keys.OBSERVATION])


def test_new_goal_enters_both_observations_normalised_and_the_reward(transitions):
    data = transitions.clone()
    loc, scale = torch.linspace(0, 1, 28), torch.linspace(1, 2, 28)
    goal = data["next", *BLOCK_KEY] + torch.tensor([0.0, 0.03, 0.0])  # d2 = 0.03 m: a success
    data.set(GOAL_KEY, goal)
    d1 = (data["next", *GRIP_KEY] - data["next", *BLOCK_KEY]).norm(dim=-1, keepdim=True)
    for d1_weight, success_bonus, bonus in ((1.0, True, 2.0), (1.0, False, 0.0), (3.0, False, 0.0)):
        spec = TrainingRewardSpec("dense", d1_weight, success_bonus)
        reward = fetch_goal_relabelling(loc, scale, spec).relabel(data)
        assert torch.allclose(reward, -(d1_weight * d1 + 0.03) + bonus, atol=1e-6)
    for key in (keys.OBSERVATION, ("next", keys.OBSERVATION)):
        assert torch.allclose(data[key][:, GOAL_SLICE], (goal - loc[GOAL_SLICE]) / scale[GOAL_SLICE])
        assert torch.equal(data[key][:, : GOAL_SLICE.start], transitions[key][:, : GOAL_SLICE.start])


@pytest.mark.parametrize("offset,expected", [(0.03, 0.0), (0.049, 0.0), (0.051, -1.0), (0.2, -1.0)])
def test_sparse_reward_follows_the_substituted_goal(transitions, offset, expected):
    data = transitions.clone()
    data.set(GOAL_KEY, data["next", *BLOCK_KEY] + torch.tensor([offset, 0.0, 0.0]))
    reward = fetch_goal_relabelling(reward=TrainingRewardSpec("sparse")).relabel(data)
    assert torch.equal(reward, torch.full_like(reward, expected))


def test_sparse_relabelling_with_the_original_goal_gives_fetchpush_reward(transitions):
    reward = fetch_goal_relabelling(reward=TrainingRewardSpec("sparse")).relabel(transitions.clone())
    d2 = (transitions["next", *BLOCK_KEY] - transitions[GOAL_KEY]).norm(dim=-1, keepdim=True)
    assert torch.equal(reward, -(d2 >= 0.05).float())
