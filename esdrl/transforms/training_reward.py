"""The reward a policy is trained on, in place of the plant's (FetchPush: the paper scores
r_t = −(d1 + d2) + 2·1[d2 < 0.05]; training may use a variant, :class:`~esdrl.plants.fetch.reward.TrainingRewardSpec`).
"""

from __future__ import annotations

from tensordict import TensorDictBase
from torchrl.envs import Transform

from esdrl import keys
from esdrl.plants.fetch.env import D1_KEY, D2_KEY, SUCCESS_KEY
from esdrl.plants.fetch.reward import TrainingRewardSpec


class TrainingReward(Transform):
    """Rewrites ``"reward"`` after each step as ``spec(d1, d2, success)`` from the plant's diagnostics.

    Why the variants exist (measured with plain DDPG on FetchPush, ``conf/experiment/fetch_train_paper.yaml``):
    the +2 bonus is a step of 2 at d2 = 0.05 m that the critic fits poorly (its loss stayed at ~0.28, drowning the
    ~0.05 effect of one action on d1); a weight w > 1 on d1 makes touching the block worth more than hovering next
    to it. With hindsight relabelling the sparse −1[d2 ≥ 0.05] is the recipe known to learn pushing."""

    def __init__(self, spec: TrainingRewardSpec):
        super().__init__(in_keys=[], out_keys=[])
        self.spec = spec

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        reward = self.spec(next_tensordict.get(D1_KEY), next_tensordict.get(D2_KEY), next_tensordict.get(SUCCESS_KEY))
        return next_tensordict.set(keys.REWARD, reward.to(next_tensordict.get(keys.REWARD).dtype))
