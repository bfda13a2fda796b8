import pytest
import torch
from tensordict import TensorDict

from esdrl.plants.fetch.env import BLOCK_KEY, D2_KEY, GOAL_KEY, GRIP_KEY, FetchPushEnv
from esdrl.transforms.push_around import PushAroundObjective
from esdrl.transforms.push_objective import PUSH_OBJECTIVE_KEY, PushPoseObjective


def state(grip_xy, d2=0.1):
    """Block at (1, 1), goal 0.1 m along +x (ĝ = (1, 0)), gripper at the block's height."""
    n = len(grip_xy)
    return TensorDict(
        {
            BLOCK_KEY: torch.tensor([[1.0, 1.0, 0.42]] * n),
            GOAL_KEY: torch.tensor([[1.1, 1.0, 0.42]] * n),
            GRIP_KEY: torch.tensor([[x, y, 0.42] for x, y in grip_xy]),
            D2_KEY: torch.full((n, 1), d2),
        },
        [n],
    )


def test_behind_the_block_it_is_the_push_pose_objective():
    td = state([(0.96, 1.0), (0.95, 1.0), (0.90, 1.0)])
    around = PushAroundObjective(0.04, radius=0.07, weight=2.0).objective(td)
    assert around.flatten().tolist() == pytest.approx(PushPoseObjective(0.04).objective(td).flatten().tolist())


def test_clearance_grows_towards_the_goal_side_within_the_radius():
    objective = PushAroundObjective(0.04, radius=0.07, weight=2.0)
    td = state([(1.05, 1.0), (1.0, 1.05), (1.08, 1.0)])  # goal side 5 cm, beside 5 cm, goal side 8 cm (> R)
    grip, block = td.get(GRIP_KEY), td.get(BLOCK_KEY)
    target = torch.tensor([[0.96, 1.0, 0.42]] * 3)
    assert objective.clearance(grip, block, target).flatten().tolist() == pytest.approx(
        [2.0 * 1.0 * 0.02, 2.0 * 0.5 * 0.02, 0.0], abs=1e-6
    )
    pose = PushPoseObjective(0.04).objective(td)
    assert (objective.objective(td) - pose).flatten().tolist() == pytest.approx([-0.04, -0.02, 0.0], abs=1e-6)


def test_written_on_reset_and_step_of_a_real_env():
    from torchrl.envs import TransformedEnv

    env = TransformedEnv(FetchPushEnv(num_envs=2, seed=1), PushAroundObjective())
    rollout = env.rollout(3)
    env.close()
    assert rollout["next", PUSH_OBJECTIVE_KEY].shape == (2, 3, 1)
    assert (rollout[PUSH_OBJECTIVE_KEY] <= 0).all()


@pytest.mark.parametrize(
    "kwargs, field",
    [({"offset": 0.0}, "offset=0.0"), ({"radius": 0.0}, "radius=0.0"), ({"weight": -1.0}, "weight=-1.0")],
)
def test_invalid_parameters_are_rejected(kwargs, field):
    with pytest.raises(ValueError, match=field):
        PushAroundObjective(**kwargs)
