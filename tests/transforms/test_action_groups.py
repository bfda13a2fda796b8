import pytest
import torch

from esdrl import keys
from esdrl.harness.build import with_transforms
from esdrl.plants.lebt.env import APPLIED_ACTION_KEY, LEBTEnv
from esdrl.transforms.action_groups import ActionGroupMask

GROUPS = [[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 11], [12, 13, 14], [15, 16, 17], [18, 19, 20, 21]]


def masked_env(group):
    mask = ActionGroupMask(22, GROUPS)
    mask.set_active(group)
    return with_transforms(LEBTEnv(batch_size=3, seed=0), mask), mask


def test_only_the_active_group_moves_and_the_stored_action_is_the_applied_one():
    env, _ = masked_env(1)
    td = env.reset()
    action = torch.full((3, 22), 0.05)
    td.set(keys.ACTION, action)
    out = env.step(td)
    applied = out["next", APPLIED_ACTION_KEY]
    assert torch.allclose(applied[:, 3:6], torch.full((3, 3), 0.05))
    assert torch.count_nonzero(applied[:, :3]) == 0 and torch.count_nonzero(applied[:, 6:]) == 0
    # the transition keeps the action the plant applied (in place), not the policy's 22 values
    assert torch.count_nonzero(out[keys.ACTION][:, :3]) == 0 and torch.count_nonzero(out[keys.ACTION][:, 6:]) == 0
    assert torch.allclose(out[keys.ACTION], applied, atol=1e-6)


def test_rollout_stores_masked_actions_and_none_unmasks():
    env, mask = masked_env(6)
    policy = lambda td: td.set(keys.ACTION, torch.full((3, 22), -0.02))  # noqa: E731
    roll = env.rollout(4, policy)
    assert torch.count_nonzero(roll[keys.ACTION][..., :18]) == 0
    assert torch.allclose(roll[keys.ACTION][..., 18:], torch.full((3, 4, 4), -0.02))
    mask.set_active(None)
    roll = env.rollout(2, policy)
    assert torch.allclose(roll[keys.ACTION], torch.full((3, 2, 22), -0.02))


@pytest.mark.parametrize(
    "groups, match",
    [
        ([], "one or more"),
        ([[0, 1], [1, 2]], "disjoint"),
        ([[0, 2]], "contiguous"),
        ([[21, 22]], r"\[0, 22\)"),
    ],
)
def test_bad_groups_are_named(groups, match):
    with pytest.raises(ValueError, match=match):
        ActionGroupMask(22, groups)


def test_bad_active_group_is_named():
    with pytest.raises(ValueError, match="group=7 is invalid"):
        ActionGroupMask(22, GROUPS).set_active(7)
