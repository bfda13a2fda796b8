"""Dense block-pushing reward of the paper (Sec. "ES-DRL controller for Intermittent Contact robot task").

    d1 = ‖p_gripper − p_block‖,   d2 = ‖p_block − g‖,
    r_t = −(d1 + d2) + 2 · 1[d2 < 0.05 m]

0.05 m is FetchPush's own success threshold (``distance_threshold``), so ``success`` here is gym's ``is_success``.
One pure function, shared by the plant and by any transform that moves the goal ``g``.
"""

from dataclasses import dataclass
from typing import NamedTuple

import torch

from esdrl.errors import ConfigError

SUCCESS_DISTANCE = 0.05
"""Block-to-goal distance (m) under which the push counts as a success (FetchPush ``distance_threshold``)."""

SUCCESS_BONUS = 2.0
"""Reward added on success (paper: "+2 when the block reaches the goal")."""


class PushTerms(NamedTuple):
    """Reward and its parts; every field has shape ``(..., 1)``."""

    d1: torch.Tensor
    d2: torch.Tensor
    success: torch.Tensor
    reward: torch.Tensor


def push_terms(grip_pos: torch.Tensor, block_pos: torch.Tensor, goal: torch.Tensor) -> PushTerms:
    """Distances, success flag and dense reward for positions of shape ``(..., 3)``."""
    d1 = torch.linalg.vector_norm(grip_pos - block_pos, dim=-1, keepdim=True)
    d2 = torch.linalg.vector_norm(block_pos - goal, dim=-1, keepdim=True)
    success = d2 < SUCCESS_DISTANCE
    return PushTerms(d1=d1, d2=d2, success=success, reward=weighted_reward(d1, d2, success))


def weighted_reward(
    d1: torch.Tensor, d2: torch.Tensor, success: torch.Tensor, d1_weight: float = 1.0, success_bonus: bool = True
) -> torch.Tensor:
    """r = −(w·d1 + d2) + 2·1[success] (the bonus only with ``success_bonus``); w = 1 with the bonus is the
    paper's reward, the others are training rewards (``experiment=fetch_train``)."""
    reward = -(d1_weight * d1 + d2)
    return reward + SUCCESS_BONUS * success.to(d2.dtype) if success_bonus else reward


REWARD_KINDS = ("dense", "sparse")


@dataclass(frozen=True)
class TrainingRewardSpec:
    """The reward a policy is trained on, as a function of (d1, d2, success); the paper's reward is the default.

    ``kind="dense"``: r = −(w·d1 + d2) + 2·1[success] (:func:`weighted_reward`, ``d1_weight`` = w, the bonus
    only with ``success_bonus``). ``kind="sparse"``: FetchPush's own goal-conditioned reward, r = −1[d2 ≥ 0.05]
    (0 once the block is within 5 cm of the goal; ``d1_weight`` and ``success_bonus`` unused), the reward
    hindsight relabelling was designed for (Andrychowicz et al. 2017).
    """

    kind: str = "dense"
    d1_weight: float = 1.0
    success_bonus: bool = True

    def __post_init__(self):
        if self.kind not in REWARD_KINDS:
            raise ConfigError(
                owner="TrainingRewardSpec", field="kind", value=self.kind, allowed=f"one of {REWARD_KINDS}"
            )

    @property
    def is_paper(self) -> bool:
        return self.kind == "dense" and self.d1_weight == 1.0 and self.success_bonus

    def __call__(self, d1: torch.Tensor, d2: torch.Tensor, success: torch.Tensor) -> torch.Tensor:
        if self.kind == "sparse":
            return success.to(d2.dtype) - 1.0
        return weighted_reward(d1, d2, success, self.d1_weight, self.success_bonus)
