"""Hindsight goal relabelling (HER) for FetchPush: the goal is the block position some stored step achieved.

A relabelled transition (s, a, s') gets the new goal g in both observations' goal slots (in the same
normalisation as the rest of the stored observation) and the stored reward recomputed at s' with d2 = ‖block' − g‖
(d1 does not depend on the goal): the paper's r = −(d1 + d2) + 2·1[d2 < 0.05], a training variant that weighs d1
or leaves the bonus out, or FetchPush's sparse −1[d2 ≥ 0.05] (:class:`~esdrl.plants.fetch.reward.TrainingRewardSpec`).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from esdrl import keys
from esdrl.plants.contract import GoalRelabelling
from esdrl.plants.fetch.env import BLOCK_KEY, GOAL_KEY, GOAL_SLICE, GRIP_KEY
from esdrl.plants.fetch.reward import TrainingRewardSpec, push_terms


def fetch_goal_relabelling(
    obs_loc: torch.Tensor | None = None,
    obs_scale: torch.Tensor | None = None,
    reward: TrainingRewardSpec = TrainingRewardSpec(),
) -> GoalRelabelling:
    """HER's view of FetchPush: goal ``("plant", "goal")``, achieved goal the block position after the step.

    ``obs_loc``/``obs_scale``: the (28,) statistics the stored observations were normalised with, s ↦ (s − loc)/scale
    (``None``: raw observations); ``reward``: the stored reward's definition.
    """
    loc = torch.zeros(3) if obs_loc is None else obs_loc[GOAL_SLICE]
    scale = torch.ones(3) if obs_scale is None else obs_scale[GOAL_SLICE]

    def relabel(td: TensorDictBase) -> torch.Tensor:
        goal = td.get(GOAL_KEY)
        slot = (goal - loc) / scale
        for key in (keys.OBSERVATION, ("next", keys.OBSERVATION)):
            td.get(key)[..., GOAL_SLICE] = slot.to(td.get(key).dtype)
        terms = push_terms(td.get(("next", *GRIP_KEY)), td.get(("next", *BLOCK_KEY)), goal)
        return reward(terms.d1, terms.d2, terms.success)

    reads = (GOAL_KEY, ("next", *GOAL_KEY), ("next", *GRIP_KEY), ("next", *BLOCK_KEY))
    return GoalRelabelling(goal_key=GOAL_KEY, achieved_goal_key=("next", *BLOCK_KEY), relabel=relabel, reads=reads)
