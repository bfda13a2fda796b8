"""DDPG (paper, "Deep Reinforcement Learning for Feedback Control") on TorchRL's ``DDPGLoss``.

Critic: y_i = r_i + γ(1 − d_i)·Q'(s'_i, μ'(s'_i)), L = mean (Q(s_i, a_i) − y_i)² (eq. critic update);
actor: ascend Q(s, μ(s)) (eq. actor-grad); targets by Polyak averaging θ' ← τθ + (1 − τ)θ' (as TorchRL's
``SoftUpdate``), after every update. Separate Adam optimisers for actor and critic.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.data import Bounded
from torchrl.modules import AdditiveGaussianModule
from torchrl.objectives import DDPGLoss, SoftUpdate

from esdrl import keys
from esdrl.training.networks import NetworkConfig, actor_net, make_actor, make_critic


@dataclass
class DDPGConfig:
    """The paper's "DDPG training hyperparameters" table (presets in ``conf/agent/``).

    ``noise_sigma`` is the std of the Gaussian exploration noise N(0, σ) per action, in units of the action's
    half-range (the actor's tanh output), so σ = 0.1 means 10 % of each actuator's range / 2.
    ``action_l2`` (not in the paper; 0 = plain DDPG) adds λ·mean(tanh output²) to the actor loss, as OpenAI
    baselines' DDPG for the Fetch tasks does (λ = 1): it keeps the actor off the tanh bounds, where the critic
    extrapolates and overestimates.
    """

    gamma: float = 0.99
    actor_lr: float = 1e-5
    critic_lr: float = 1e-4
    batch_size: int = 128
    tau: float = 0.005
    noise_sigma: float = 0.1
    action_l2: float = 0.0
    network: NetworkConfig = field(default_factory=NetworkConfig)

    def __post_init__(self):
        checks = {
            "gamma": 0 <= self.gamma < 1,
            "actor_lr": self.actor_lr > 0,
            "critic_lr": self.critic_lr > 0,
            "batch_size": int(self.batch_size) >= 1,
            "tau": 0 < self.tau <= 1,
            "noise_sigma": self.noise_sigma >= 0 and math.isfinite(self.noise_sigma),
            "action_l2": self.action_l2 >= 0 and math.isfinite(self.action_l2),
        }
        allowed = {"gamma": "[0, 1)", "tau": "(0, 1]", "noise_sigma": "≥ 0", "batch_size": "≥ 1", "action_l2": "≥ 0"}
        for name, ok in checks.items():
            if not ok:
                raise ValueError(
                    f"DDPGConfig: {name}={getattr(self, name)!r} is invalid; allowed: {allowed.get(name, '> 0')}"
                )


class DDPGAgent:
    """Actor, critic, their targets (inside the loss), optimisers and the exploration module."""

    def __init__(self, obs_shape: torch.Size, action_spec: Bounded, config: DDPGConfig):
        self.config = config
        self.action_spec = action_spec
        self.actor = make_actor(obs_shape, action_spec, config.network)
        self.critic = make_critic(obs_shape, action_spec.shape[-1], config.network)
        self.loss = DDPGLoss(self.actor, self.critic, delay_actor=True, delay_value=True, loss_function="l2")
        self.loss.make_value_estimator(gamma=config.gamma)
        SoftUpdate(self.loss, tau=config.tau)  # tells the loss its targets are updated; see _soft_update
        self.actor_optim = torch.optim.Adam(self.loss.actor_network_params.flatten_keys().values(), lr=config.actor_lr,
                                            foreach=True)
        self.critic_optim = torch.optim.Adam(self.loss.value_network_params.flatten_keys().values(), lr=config.critic_lr,
                                             foreach=True)
        half_range = ((action_spec.space.high - action_spec.space.low) / 2).reshape(-1)
        self.noise = AdditiveGaussianModule(
            spec=action_spec.clone(),
            sigma_init=1.0,
            sigma_end=1.0,
            annealing_num_steps=1,
            std=half_range.tolist(),
            mean=0.0,
            safe=False,
        )
        self.noise.std.mul_(config.noise_sigma)
        self.exploration_policy = TensorDictSequential(self.actor, self.noise)
        self._actor_net = actor_net(self.actor)
        self._actor_params = [p for p in self.loss.actor_network_params.flatten_keys().values() if p.requires_grad]
        self._polyak_pairs = [  # (targets, online) tensors, in place for good: load_state_dict copies into them
            (list(getattr(self.loss, f"target_{name}_params").flatten_keys().values()),
             list(getattr(self.loss, f"{name}_params").flatten_keys().values()))
            for name in ("actor_network", "value_network")
        ]
        self._action_low, self._action_span = action_spec.space.low, action_spec.space.high - action_spec.space.low
        self.updates = 0

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """One critic step, then one actor step against the updated critic, then one soft target update.

        The arithmetic of TorchRL's ``DDPGLoss.loss_value`` (TD(0) target, mean squared error),
        ``DDPGLoss.loss_actor`` (−Q(s, μ(s)) with the critic's weights held fixed) and ``SoftUpdate``, run on
        the raw networks whose parameters the loss holds (tests/training/test_ddpg.py checks it against them):
        it skips the tensordict plumbing of the loss, which costs about a third of an update of 3 × 256 nets.
        """
        obs, action = batch.get(keys.OBSERVATION), batch.get(keys.ACTION)
        next_obs = batch.get(("next", keys.OBSERVATION))
        with torch.no_grad(), self.loss.target_actor_network_params.to_module(self.actor), \
                self.loss.target_value_network_params.to_module(self.critic):
            next_q = self._q(next_obs, self._mu(next_obs))
        not_terminated = (~batch.get(("next", "terminated"))).to(next_q.dtype)
        target = batch.get(("next", keys.REWARD)) + self.config.gamma * not_terminated * next_q
        value_loss = (self._q(obs, action) - target).pow(2).mean()
        self.critic_optim.zero_grad(set_to_none=True)
        value_loss.backward()
        self.critic_optim.step()
        squashed = self._actor_net(obs).tanh()
        actor_loss = -self._q(obs, self._scale(squashed)).mean()
        if self.config.action_l2 > 0:
            actor_loss = actor_loss + self.config.action_l2 * squashed.pow(2).mean()
        self.actor_optim.zero_grad(set_to_none=True)
        actor_loss.backward(inputs=self._actor_params)  # no gradient into the critic's weights
        self.actor_optim.step()
        self._soft_update()
        self.updates += 1
        return {"loss_value": float(value_loss.detach()), "loss_actor": float(actor_loss.detach())}

    @torch.no_grad()
    def _soft_update(self) -> None:
        """θ' ← θ' + τ(θ − θ') for actor and critic: ``SoftUpdate.step``'s arithmetic in one foreach call each."""
        for targets, online in self._polyak_pairs:
            torch._foreach_lerp_(targets, online, self.config.tau)

    def _mu(self, obs: torch.Tensor) -> torch.Tensor:
        """μ(s): the actor's MLP, tanh, scaled to the action bounds (what ``TanhModule`` computes)."""
        return self._scale(self._actor_net(obs).tanh())

    def _scale(self, squashed: torch.Tensor) -> torch.Tensor:
        return self._action_low + self._action_span * (squashed + 1) / 2

    def _q(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.critic.module(obs, action)

    def state_dict(self) -> dict:
        """A snapshot (deep copy: optimiser state tensors would otherwise be shared with a loader)."""
        return copy.deepcopy({
            "loss": self.loss.state_dict(),  # actor, critic and their targets
            "actor_optim": self.actor_optim.state_dict(),
            "critic_optim": self.critic_optim.state_dict(),
            "noise": self.noise.state_dict(),
            "updates": self.updates,
        })

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.actor_optim.load_state_dict(state["actor_optim"])
        self.critic_optim.load_state_dict(state["critic_optim"])
        self.noise.load_state_dict(state["noise"])
        self.updates = int(state["updates"])
