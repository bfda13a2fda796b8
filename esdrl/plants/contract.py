"""What every plant promises the rest of the package (the trainer, the studies, the hybrid chain rely on it).

A plant is a TorchRL ``EnvBase`` subclass with

- a batch of independent envs, ``batch_size = [N]`` (N = 1 is a batch of one); its constructor takes the batch
  as ``batch_size`` (FetchPush, whose sims are processes' worth of MuJoCo, calls it ``num_envs``);
- ``"observation"`` and ``"action"`` specs, a ``"reward"``, and ``"done"``/``"terminated"``/``"truncated"``;
- ``("diag", "objective")`` (:data:`esdrl.keys.OBJECTIVE`): the objective of the current state, on reset and on
  every step — what ES maximises — and ``("diag", "status")`` (:data:`esdrl.keys.STATUS`), int64, 0 = OK; a
  failed env (a non-finite action or state, a lost beam) reports a non-zero status and the worst objective,
  never a good one;
- partial reset through the ``"_reset"`` mask (:func:`esdrl.plants.batching.reset_mask`);
- for exact resume, everything its next step depends on outside the tensordict: ``plant_state()`` /
  ``load_plant_state(state)`` (FetchPush: MuJoCo's state, the sims' generators; the LEBT: its generator and the
  last feasible settings), or a ``torch.Generator`` named ``rng`` (the 1-D plant) whose state the trainer
  checkpoints.

Goal-conditioned plants also say how hindsight relabelling rewrites a stored transition for another goal
(:class:`GoalRelabelling`; FetchPush's is :func:`esdrl.plants.fetch.hindsight.fetch_goal_relabelling`).

``tests/plants/test_contract.py`` checks every plant against this.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple, Protocol, runtime_checkable

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey


@runtime_checkable
class ResumablePlant(Protocol):
    """A plant with state outside the tensordict that an exact resume must restore."""

    def plant_state(self) -> Any: ...

    def load_plant_state(self, state: Any) -> None: ...


def resume_state_holder(plant) -> str:
    """How ``plant`` keeps its state outside the tensordict: ``"plant_state"``, ``"rng"`` or ``"none"``."""
    if isinstance(plant, ResumablePlant):
        return "plant_state"
    return "rng" if isinstance(getattr(plant, "rng", None), torch.Generator) else "none"


class GoalRelabelling(NamedTuple):
    """What a goal-conditioned plant tells HER: where the goal and the achieved goal are stored, and
    ``relabel(td)``, which rewrites whatever else depends on the goal (observation, reward) in a sampled
    transition whose ``goal_key`` already holds the new goal, and returns the new reward."""

    goal_key: NestedKey
    achieved_goal_key: NestedKey
    relabel: Callable[[TensorDictBase], torch.Tensor]
    reads: tuple = ()
    """Every key ``relabel`` and the goal swap read, so the trainer stores them with the loss's keys."""
