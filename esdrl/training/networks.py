"""Actor and critic networks of the paper's DDPG ("DRL Training Procedure").

Both are MLPs of ``depth`` hidden layers of ``width`` units, each Linear → LayerNorm → ReLU (paper: 3 × 512).
The actor ends in tanh scaled to the action bounds (TorchRL ``TanhModule``); the critic reads the
concatenated (s, a) and outputs a scalar Q.
"""

from __future__ import annotations

import math

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import TanhModule, ValueOperator

from esdrl import keys
from esdrl.hparams import NetworkConfig


def mlp(in_features: int, out_features: int, config: NetworkConfig) -> nn.Sequential:
    """``depth`` × (Linear → LayerNorm → ReLU), then a Linear head (no LayerNorm with ``config.layer_norm=False``)."""
    layers: list[nn.Module] = []
    width_in = in_features
    for _ in range(config.depth):
        norm = [nn.LayerNorm(config.width)] if config.layer_norm else []
        layers += [nn.Linear(width_in, config.width), *norm, nn.ReLU()]
        width_in = config.width
    layers.append(nn.Linear(width_in, out_features))
    return nn.Sequential(*layers)


class FlatMLP(nn.Module):
    """An MLP over the trailing ``n_obs_dims`` dims of each input, flattened and concatenated."""

    def __init__(self, in_shapes: list[torch.Size], out_features: int, config: NetworkConfig):
        super().__init__()
        self.n_dims = [len(s) for s in in_shapes]
        self.body = mlp(sum(math.prod(s) for s in in_shapes), out_features, config)
        self.bf16_hidden = config.hidden_dtype == "bfloat16"

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        flat = [x.flatten(-n) if n > 1 else x for x, n in zip(inputs, self.n_dims)]
        x = torch.cat(flat, dim=-1)
        if not self.bf16_hidden:
            return self.body(x)
        *hidden_layers, head = self.body  # (slicing the Sequential would build a new module on every call)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            for layer in hidden_layers:
                x = layer(x)
        return head(x.float())


def make_actor(
    obs_shape: torch.Size,
    action_spec: Bounded,
    config: NetworkConfig,
    obs_key: NestedKey = keys.OBSERVATION,
    out_key: NestedKey = keys.ACTION,
    net: FlatMLP | None = None,
) -> TensorDictSequential:
    """μ(s): MLP → tanh scaled to ``action_spec``'s bounds, written to ``out_key``.

    Pass ``net`` to reuse trained weights under another output key (e.g. ``action_rl`` in the hybrid policy).
    """
    n_act = action_spec.shape[-1]
    net = net if net is not None else FlatMLP([torch.Size(obs_shape)], n_act, config)
    head = TensorDictModule(net, in_keys=[obs_key], out_keys=["_actor_param"])
    scale = TanhModule(in_keys=["_actor_param"], out_keys=[out_key], spec=action_spec.clone())
    return TensorDictSequential(head, scale, selected_out_keys=[out_key])


def make_critic(
    obs_shape: torch.Size, n_act: int, config: NetworkConfig, obs_key: NestedKey = keys.OBSERVATION
) -> ValueOperator:
    """Q(s, a) on the concatenated (s, a), written to ``state_action_value`` (TorchRL's DDPG key)."""
    net = FlatMLP([torch.Size(obs_shape), torch.Size([n_act])], 1, config)
    return ValueOperator(net, in_keys=[obs_key, keys.ACTION], out_keys=["state_action_value"])


def actor_net(actor: TensorDictSequential) -> FlatMLP:
    """The trainable network inside an actor built by :func:`make_actor`."""
    return actor[0].module
