"""The graded failure cost: the objective where the solve succeeds, a slope in the loss position where it fails."""

import pytest
import torch
from tensordict import TensorDict

from esdrl import keys
from esdrl.transforms.failure_cost import FAIL_Z_KEY, GRADED_COST_KEY, GradedFailureCost


def cost_of(status, fail_z, objective):
    n = len(status)
    td = TensorDict(
        {
            keys.STATUS: torch.tensor(status).reshape(n, 1),
            FAIL_Z_KEY: torch.tensor(fail_z, dtype=torch.float32).reshape(n, 1),
            keys.OBJECTIVE: torch.tensor(objective, dtype=torch.float32).reshape(n, 1),
        },
        [n],
    )
    return GradedFailureCost(z_max=10.0)._reset(None, td)[GRADED_COST_KEY][:, 0]


def test_feasible_settings_keep_their_reward_and_failures_rise_with_the_loss_position():
    cost = cost_of([0, 2, 2, 2, 2], [-1.0, 0.0, 2.5, 5.0, 9.0], [0.7, -1.0, -1.0, -1.0, -1.0])
    assert cost.tolist() == pytest.approx([0.7, -1.0, -0.75, -0.5, -0.1])
    failures = cost[1:]
    assert bool((failures[1:] > failures[:-1]).all())  # a beam carried further costs less
    assert bool((failures <= 0).all())  # and still less than any feasible reward R > 0


def test_z_max_must_be_positive():
    with pytest.raises(ValueError, match="z_max"):
        GradedFailureCost(z_max=0.0)
