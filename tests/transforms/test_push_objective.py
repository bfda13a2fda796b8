import pytest
import torch
from tensordict import TensorDict

from esdrl.plants.fetch.env import BLOCK_KEY, D2_KEY, GOAL_KEY, GRIP_KEY, FetchPushEnv
from esdrl.transforms.push_objective import PUSH_OBJECTIVE_KEY, PushPoseObjective


def test_objective_is_zero_at_the_pre_push_pose_with_the_block_on_the_goal():
    td = TensorDict(
        {
            BLOCK_KEY: torch.tensor([[1.0, 1.0, 0.42], [1.0, 1.0, 0.42]]),
            GOAL_KEY: torch.tensor([[1.1, 1.0, 0.42], [1.1, 1.0, 0.42]]),
            GRIP_KEY: torch.tensor([[0.96, 1.0, 0.42], [0.96, 1.0, 0.52]]),
            D2_KEY: torch.tensor([[0.0], [0.1]]),
        },
        [2],
    )
    assert PushPoseObjective(0.04).objective(td).flatten().tolist() == pytest.approx([0.0, -0.2])


def test_approach_height_raises_the_pose_while_far_in_the_plane():
    base = {
        BLOCK_KEY: torch.tensor([[1.0, 1.0, 0.42]]),
        GOAL_KEY: torch.tensor([[1.1, 1.0, 0.42]]),
        D2_KEY: torch.tensor([[0.0]]),
    }
    objective = PushPoseObjective(0.04, approach_height=0.05, approach_radius=0.05)
    far = TensorDict({**base, GRIP_KEY: torch.tensor([[0.76, 1.0, 0.47]])}, [1])  # 0.2 m behind, 5 cm up
    assert objective.objective(far).item() == pytest.approx(-0.2)
    there = TensorDict({**base, GRIP_KEY: torch.tensor([[0.96, 1.0, 0.42]])}, [1])
    assert objective.objective(there).item() == pytest.approx(0.0)


def test_written_on_reset_and_step_of_a_real_env():
    from torchrl.envs import TransformedEnv

    env = TransformedEnv(FetchPushEnv(num_envs=2, seed=1), PushPoseObjective())
    rollout = env.rollout(3)
    env.close()
    assert rollout[PUSH_OBJECTIVE_KEY].shape == (2, 3, 1)
    assert rollout["next", PUSH_OBJECTIVE_KEY].shape == (2, 3, 1)
    assert (rollout[PUSH_OBJECTIVE_KEY] <= 0).all()


def test_offset_out_of_range_is_rejected():
    with pytest.raises(ValueError, match="offset=-0.1"):
        PushPoseObjective(-0.1)
