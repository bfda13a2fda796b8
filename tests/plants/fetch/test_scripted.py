import torch
from tensordict import TensorDict

from esdrl import keys
from esdrl.harness.evaluation import run_closed_loop
from esdrl.plants.fetch.env import BLOCK_KEY, GOAL_KEY, GRIP_KEY, SUCCESS_KEY, FetchPushEnv
from esdrl.plants.fetch.scripted import ScriptedPusher, pre_push_pose

BLOCK, GOAL = torch.tensor([[1.3, 0.75, 0.425]]), torch.tensor([[1.3, 0.90, 0.425]])  # goal in +y


def test_pre_push_pose_is_behind_the_block_on_the_goal_line_at_block_height():
    block = torch.tensor([[1.0, 1.0, 0.42]])
    goal = torch.tensor([[1.0, 1.3, 0.42]])  # goal in +y: push from -y
    assert torch.allclose(pre_push_pose(block, goal, 0.04), torch.tensor([[1.0, 0.96, 0.42]]))
    assert torch.allclose(pre_push_pose(block, block, 0.04), torch.tensor([[0.96, 1.0, 0.42]]))  # g = b: any side


def act(grip):
    td = TensorDict({GRIP_KEY: torch.tensor([grip]), BLOCK_KEY: BLOCK, GOAL_KEY: GOAL}, [1])
    return ScriptedPusher()(td)[keys.ACTION][0]


def test_pushes_along_the_goal_line_from_behind_at_most_push_speed():
    a = act([1.3, 0.71, 0.425])  # behind the block (−y side), in line, low
    assert a[1] > 0 and abs(a[0]) < 1e-6 and a[:3].abs().max() <= 0.4 + 1e-6 and a[3] == 0


def test_rises_first_when_low_next_to_the_block_on_the_wrong_side():
    a = act([1.3, 0.79, 0.425])  # goal side of the block, low: would push it away
    assert a[2] > 0 and abs(a[0]) < 1e-6 and abs(a[1]) < 1e-6


def test_flies_to_the_pre_push_point_above_the_block_from_afar():
    a = act([1.3, 0.60, 0.50])  # far behind, high: head to q = b − 0.06·ĝ at hover height
    assert a[1] > 0 and a[2] < 0.1


def test_succeeds_on_most_stationary_episodes():
    env = FetchPushEnv(num_envs=8, seed=4242, max_steps=50)
    rec = run_closed_loop(env, ScriptedPusher(), 50, (SUCCESS_KEY,))
    env.close()
    assert rec[SUCCESS_KEY][:, -1].double().mean() >= 0.75
