"""The LEBT's deployable actor: μ(s) on the raw full-resolution profile, behind the decimation and standardisation it
was trained with (``ProfilePreprocess``), tanh-scaled to ±``action_range``; saved as a small file and loaded back
(``checkpoints/lebt/actor.pt``, written by ``experiment=lebt_train``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torchrl.data import Bounded

from esdrl import keys
from esdrl.hparams import NetworkConfig
from esdrl.training.networks import FlatMLP, make_actor
from esdrl.training.policies import actor_file_errors, read_actor_file, shipped_path

PROFILE_KEY = "profile"
"""Where the shipped actor writes the decimated, standardised profile its MLP reads."""


class ProfilePreprocess(torch.nn.Module):
    """obs ↦ (obs[..., ::k] − loc) / scale: the decimation and standardisation the actor was trained behind."""

    def __init__(self, k: int, loc: torch.Tensor, scale: torch.Tensor):
        super().__init__()
        self.k = int(k)
        self.register_buffer("loc", loc.clone())
        self.register_buffer("scale", scale.clone())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs[..., :: self.k] - self.loc) / self.scale


def policy_actor(net: FlatMLP, pre: ProfilePreprocess, action_range: float, out_key=keys.ACTION_RL):
    """μ(s) on the raw full-resolution observation: decimate, standardise, the MLP, tanh to ±action_range."""
    spec = Bounded(-action_range, action_range, shape=(net.body[-1].out_features,), dtype=torch.float32)
    actor = make_actor(pre.loc.shape, spec, NetworkConfig(), obs_key=PROFILE_KEY, out_key=out_key, net=net)
    head = TensorDictModule(pre, in_keys=[keys.OBSERVATION], out_keys=[PROFILE_KEY])
    return TensorDictSequential(head, actor, selected_out_keys=[out_key])


def save_actor(net: FlatMLP, network: NetworkConfig, pre: ProfilePreprocess, action_range: float, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(
        {
            "network": dataclasses.asdict(network),
            "decimation": pre.k,
            "loc": pre.loc,
            "scale": pre.scale,
            "action_range": float(action_range),
            "n_actions": int(net.body[-1].out_features),
            "state_dict": net.state_dict(),
        },
        path,
    )
    return path


def load_actor(path: str | Path, out_key=keys.ACTION_RL) -> TensorDictModuleBase:
    """The deterministic actor saved by :func:`save_actor`, on the raw observation, writing ``out_key``."""
    path = shipped_path(path)
    state = read_actor_file(path, "train one with experiment=lebt_train")
    with actor_file_errors(path, "is not an LEBT actor"):
        pre = ProfilePreprocess(state["decimation"], state["loc"], state["scale"])
        net = FlatMLP([pre.loc.shape], int(state["n_actions"]), NetworkConfig(**state["network"]))
        net.load_state_dict(state["state_dict"])
        return policy_actor(net, pre, float(state["action_range"]), out_key=out_key).eval()
