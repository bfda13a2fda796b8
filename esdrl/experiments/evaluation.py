"""Closed-loop evaluation: run a policy on a batched env for a fixed horizon and record chosen keys."""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp
from tqdm.auto import trange

from esdrl import keys


class GroupedActor(TensorDictModuleBase):
    """Applies actor k to the envs whose group index is k (one trained actor per seed, one batched env)."""

    def __init__(self, actors: Sequence[TensorDictModuleBase], group: torch.Tensor, out_key: NestedKey = keys.ACTION_RL):
        super().__init__()
        self.actors = torch.nn.ModuleList(actors)
        self.register_buffer("group", group.long())
        self.in_keys = list(actors[0].in_keys)
        self.out_keys = [out_key]
        self.out_key = out_key

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        outputs = None
        for k, actor in enumerate(self.actors):
            rows = (self.group == k).nonzero().reshape(-1)
            if rows.numel() == 0:
                continue
            part = actor(tensordict[rows].select(*self.in_keys).clone(False)).get(self.out_key)
            if outputs is None:
                outputs = part.new_zeros((*tensordict.batch_size, *part.shape[1:]))
            outputs[rows] = part
        tensordict.set(self.out_key, outputs)
        return tensordict


log = logging.getLogger(__name__)


@torch.no_grad()
def run_closed_loop(
    env: EnvBase,
    policy: TensorDictModuleBase,
    steps: int,
    record: Sequence[NestedKey],
    progress: bool = True,
    desc: str = "rollout",
    from_reset: Sequence[NestedKey] = (),
) -> dict[NestedKey, torch.Tensor]:
    """Run ``steps`` control steps without auto-reset (exploration off) and stack ``record`` keys.

    Each recorded key is read from the step's output (``next``) when present there, else from the input (e.g.
    ``beta``); results have shape ``(*batch, steps, ...)``. Keys also in ``from_reset`` start with their value at
    the reset, before the first step: shape ``(*batch, steps + 1, ...)`` (e.g. positions, for path lengths).
    """
    traces: dict[NestedKey, list[torch.Tensor]] = {k: [] for k in record}
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        for key in from_reset:
            traces[key].append(td.get(key).clone())
        start = time.perf_counter()
        for _ in trange(steps, disable=not progress, desc=desc):
            td = env.step(policy(td))
            nxt = td.get("next")
            for key in record:
                value = nxt.get(key, None)
                traces[key].append((value if value is not None else td.get(key)).clone())
            td = step_mdp(td, keep_other=True)
        log.info("%s: %d steps of %d envs done in %.1f s", desc, steps, td.numel(), time.perf_counter() - start)
    return {k: torch.stack(v, dim=len(env.batch_size)) for k, v in traces.items()}
