"""FetchPush actors: the plant a study steps them on, loading a shipped actor file, the deployed policy of a trained
agent, the zero-action floor, and the stationary-goal evaluation beside that floor."""

from __future__ import annotations

from pathlib import Path

import torch
from hydra.utils import instantiate
from omegaconf import DictConfig
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Bounded
from torchrl.envs import EnvBase

from esdrl import keys
from esdrl.harness.build import config_node
from esdrl.harness.evaluation import run_closed_loop
from esdrl.plants.fetch.env import ACTION_DIM, D1_KEY, D2_KEY, SUCCESS_KEY
from esdrl.plants.fetch.reward import SUCCESS_DISTANCE
from esdrl.plants.fetch.scripted import ScriptedPusher
from esdrl.training.ddpg import DDPGAgent
from esdrl.training.networks import actor_net
from esdrl.training.policies import ObsNorm, policy_actor
from esdrl.training.policies import load_actor as load_policy

ACTOR_FILE = "actor.pt"


REACH_DISTANCE = SUCCESS_DISTANCE
"""Gripper-to-block distance d1 (m) under which the policy counts as having reached the block."""


def make_fetch_plant(plant_cfg, num_envs: int, seed: int, **overrides) -> EnvBase:
    """The FetchPush plant of ``plant_cfg`` (``settings.plant`` or a config node of ``make_fetch_env`` arguments)
    with ``num_envs`` sims."""
    return instantiate(config_node(plant_cfg), num_envs=int(num_envs), seed=int(seed), **overrides)


def action_spec() -> Bounded:
    """FetchPush's unbatched action spec, [−1, 1]⁴."""
    return Bounded(-1.0, 1.0, shape=(ACTION_DIM,), dtype=torch.float32)


def load_actor(path: str | Path, out_key=keys.ACTION_RL) -> TensorDictModuleBase:
    """A FetchPush actor saved by :func:`~esdrl.training.policies.save_actor` (files from before the action bounds
    were stored get FetchPush's [−1, 1]⁴)."""
    return load_policy(
        path, out_key=out_key, default_action_spec=action_spec(), train_hint="train one with experiment=fetch_train"
    )


def deployed_norm(agent: DDPGAgent, fixed: ObsNorm | None) -> ObsNorm | None:
    """The input normalisation the actor was trained behind: the agent's running one (frozen), else ``fixed``."""
    if agent.obs_norm is not None:
        return ObsNorm(agent.obs_norm.loc, agent.obs_norm.scale, agent.obs_norm.clip)
    return fixed


def deployed_policy(agent: DDPGAgent, fixed: ObsNorm | None, out_key=keys.ACTION) -> TensorDictModuleBase:
    """μ(s) on the raw observation, a copy that later updates of ``agent`` do not change."""
    net = actor_net(agent.actor)
    frozen = type(net)([torch.Size([net.body[0].in_features])], ACTION_DIM, agent.config.network)
    frozen.load_state_dict(net.state_dict())
    return policy_actor(frozen, action_spec(), deployed_norm(agent, fixed), out_key=out_key).eval()


class ZeroAction(TensorDictModuleBase):
    """The do-nothing policy: a = 0 (the gripper holds still), the floor every controller must beat."""

    def __init__(self, out_key=keys.ACTION):
        super().__init__()
        self.in_keys, self.out_keys = [keys.OBSERVATION], [out_key]

    def forward(self, tensordict):
        obs = tensordict.get(keys.OBSERVATION)
        return tensordict.set(self.out_keys[0], obs.new_zeros(*obs.shape[:-1], ACTION_DIM))


@torch.no_grad()
def evaluate_stationary(
    plant_cfg: DictConfig,
    actor: TensorDictModuleBase,
    episodes: int,
    steps: int,
    seed: int,
    progress: bool = False,
    desc: str = "eval",
) -> dict[str, float]:
    """Reach and success rates of ``actor`` (writing ``"action"``) over ``episodes`` stationary-goal episodes.

    All episodes run at once in one batched env of ``episodes`` sims seeded with ``seed``; deterministic.
    """
    env = make_fetch_plant(plant_cfg, episodes, seed, max_steps=steps, num_workers=1)
    rec = run_closed_loop(env, actor, steps, (D1_KEY, D2_KEY, SUCCESS_KEY), progress=progress, desc=desc)
    env.close()
    d1, d2, success = rec[D1_KEY][..., 0], rec[D2_KEY][..., 0], rec[SUCCESS_KEY][..., 0]
    return {
        "episodes": int(episodes),
        "steps": int(steps),
        "reach_rate": float((d1 < REACH_DISTANCE).any(-1).double().mean()),
        "success_rate": float(success[:, -1].double().mean()),
        "success_any_rate": float(success.any(-1).double().mean()),
        "final_d1_mean": float(d1[:, -1].double().mean()),
        "final_d2_mean": float(d2[:, -1].double().mean()),
    }


def evaluate_with_floor(
    plant_cfg: DictConfig, policy: TensorDictModuleBase, eval_cfg: DictConfig, progress: bool = False
) -> dict:
    """``policy``, the zero-action policy and the hand-made pusher (:class:`ScriptedPusher`) on the same
    ``eval_cfg`` episodes."""
    args = (eval_cfg.episodes, eval_cfg.steps, eval_cfg.seed)
    return {
        "actor": evaluate_stationary(plant_cfg, policy, *args, progress=progress, desc="eval actor"),
        "zero_action": evaluate_stationary(plant_cfg, ZeroAction(), *args, progress=progress, desc="eval zero"),
        "scripted_pusher": evaluate_stationary(
            plant_cfg, ScriptedPusher(), *args, progress=progress, desc="eval scripted"
        ),
    }
