"""Closed-loop evaluation: run a policy on a batched env for a fixed horizon and record chosen keys."""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.data import Bounded
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from esdrl import keys
from esdrl.progress import trange
from esdrl.training.networks import FlatMLP


class GroupedActor(TensorDictModuleBase):
    """Network k on the envs whose group index is k, tanh-scaled to ``action_spec`` (as TorchRL's ``TanhModule``
    of :func:`~esdrl.training.networks.make_actor`): one trained actor per seed in one batched env.

    The K networks (:class:`~esdrl.training.networks.FlatMLP` of one architecture) are stacked into one batched
    network: each layer is a single batched matrix product over all K on the whole batch, and each env keeps its
    own network's output — per step a few tensor ops, whatever K (K modules on K parts of the batch would each pay
    the module and tensordict overhead)."""

    def __init__(
        self,
        nets: Sequence[FlatMLP],
        action_spec: Bounded,
        group: torch.Tensor,
        obs_key: NestedKey = keys.OBSERVATION,
        out_key: NestedKey = keys.ACTION_RL,
    ):
        super().__init__()
        self.kinds = []
        for i, (kind, weight, bias) in enumerate(stacked_layers(nets)):
            self.kinds.append(kind)
            self.register_buffer(f"weight{i}", weight)
            self.register_buffer(f"bias{i}", bias)
        self.register_buffer("group", group.long())
        self.register_buffer("low", action_spec.space.low.clone().float())
        self.register_buffer("high", action_spec.space.high.clone().float())
        self.register_buffer("span", self.high - self.low)
        actions = getattr(self, f"weight{len(self.kinds) - 1}").shape[1]  # the last layer's outputs
        # each env's row of the K outputs, as gather reads it: (1, envs, action dim)
        self.register_buffer("rows", self.group.reshape(1, -1, 1).expand(1, -1, actions).contiguous())
        self._layer_names = [(kind, f"weight{i}", f"bias{i}") for i, kind in enumerate(self.kinds)]
        self.in_keys, self.out_keys = [obs_key], [out_key]
        self.obs_key, self.out_key = obs_key, out_key

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        buffers = self._buffers
        k, _, features = buffers["weight0"].shape
        x = tensordict.get(self.obs_key).reshape(1, -1, features).expand(k, -1, -1)  # (K, envs, features)
        for kind, weight_name, bias_name in self._layer_names:
            weight, bias = buffers[weight_name], buffers[bias_name]
            if kind == "linear":
                x = torch.baddbmm(bias.unsqueeze(1), x, weight.transpose(1, 2))
            elif kind == "layer_norm":
                x = torch.nn.functional.layer_norm(x, x.shape[-1:]) * weight.unsqueeze(1) + bias.unsqueeze(1)
            else:
                x = torch.relu(x)
        raw = x.gather(0, buffers["rows"])[0].reshape(*tensordict.batch_size, x.shape[-1])
        tensordict.set(self.out_key, self.low + self.span * (raw.tanh() + 1) / 2)  # TanhModule's map
        return tensordict


def stacked_layers(nets: Sequence[FlatMLP]) -> list[tuple[str, torch.Tensor | None, torch.Tensor | None]]:
    """The layers of K MLPs of one architecture as (kind, weights stacked over K, biases stacked over K)."""
    bodies = [net.body for net in nets]
    if any(getattr(net, "bf16_hidden", False) for net in nets) or len({len(b) for b in bodies}) != 1:
        raise ValueError("GroupedActor: nets must be float32 FlatMLPs of one architecture")
    layers = []
    for modules in zip(*bodies):
        first = modules[0]
        if isinstance(first, torch.nn.Linear):
            layers.append(
                (
                    "linear",
                    torch.stack([m.weight.detach() for m in modules]),
                    torch.stack([m.bias.detach() for m in modules]),
                )
            )
        elif isinstance(first, torch.nn.LayerNorm):
            layers.append(
                (
                    "layer_norm",
                    torch.stack([m.weight.detach() for m in modules]),
                    torch.stack([m.bias.detach() for m in modules]),
                )
            )
        elif isinstance(first, torch.nn.ReLU):
            layers.append(("relu", None, None))
        else:
            raise ValueError(f"GroupedActor: layer {type(first).__name__} is invalid; allowed: Linear, LayerNorm, ReLU")
    return layers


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
