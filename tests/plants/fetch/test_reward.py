"""Dense push reward r_t = −(d1 + d2) + 2·1[d2 < 0.05] against hand-computed numbers."""

import pytest
import torch

from esdrl.plants.fetch.reward import SUCCESS_BONUS, SUCCESS_DISTANCE, push_terms


def test_reward_matches_hand_computation():
    grip = torch.tensor([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]], dtype=torch.float64)
    block = torch.tensor([[0.3, 0.4, 0.0], [1.0, 1.0, 1.0]], dtype=torch.float64)
    goal = torch.tensor([[0.3, 0.4, 0.04], [1.0, 1.3, 1.4]], dtype=torch.float64)
    terms = push_terms(grip, block, goal)
    assert terms.d1.squeeze(-1).tolist() == pytest.approx([0.5, 0.0])
    assert terms.d2.squeeze(-1).tolist() == pytest.approx([0.04, 0.5])
    assert terms.success.squeeze(-1).tolist() == [True, False]
    assert terms.reward.squeeze(-1).tolist() == pytest.approx([-(0.5 + 0.04) + 2.0, -0.5])


def test_success_threshold_is_strict_and_bonus_is_two():
    assert (SUCCESS_DISTANCE, SUCCESS_BONUS) == (0.05, 2.0)
    zero = torch.zeros(3, dtype=torch.float64)
    at_threshold = push_terms(zero, zero, torch.tensor([0.0, 0.0, SUCCESS_DISTANCE], dtype=torch.float64))
    assert not at_threshold.success.item()
    assert at_threshold.reward.item() == pytest.approx(-SUCCESS_DISTANCE)


def test_keeps_leading_batch_dims():
    terms = push_terms(torch.zeros(2, 5, 3), torch.ones(2, 5, 3), torch.ones(2, 5, 3))
    assert all(field.shape == (2, 5, 1) for field in terms)
    assert terms.success.dtype == torch.bool
