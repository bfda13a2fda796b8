"""DDPG (paper, "Deep Reinforcement Learning for Feedback Control") on TorchRL's ``DDPGLoss``.

Critic: y_i = r_i + γ(1 − d_i)·Q'(s'_i, μ'(s'_i)), L = mean (Q(s_i, a_i) − y_i)² (eq. critic update);
actor: ascend Q(s, μ(s)) (eq. actor-grad); targets by Polyak averaging θ' ← τθ + (1 − τ)θ' (``SoftUpdate``),
after every update (:class:`FusedSoftUpdate`). Separate Adam optimisers for actor and critic.
"""

from __future__ import annotations

import copy

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.data import Bounded
from torchrl.modules import AdditiveGaussianModule
from torchrl.objectives import DDPGLoss, SoftUpdate

from esdrl import keys
from esdrl.hparams import DDPGConfig
from esdrl.training.exploration import UniformActionMixing
from esdrl.training.networks import actor_net, make_actor, make_critic
from esdrl.training.normalization import RunningObsNorm

NORMALISED_OBS = "observation_normalised"
"""Where the agent writes ŝ (:class:`RunningObsNorm`) when ``config.obs_norm`` is on; actor and critic read it."""


class FusedSoftUpdate(SoftUpdate):
    """TorchRL's ``SoftUpdate`` (θ' ← τθ + (1 − τ)θ') as one ``torch._foreach_lerp_`` over the loss's target and
    source tensors, listed once: one fused call per update instead of ``SoftUpdate.step``'s per-tensor loop over
    tensordicts. The lists alias the loss's parameters, which ``load_state_dict`` fills in place."""

    def __init__(self, loss_module: DDPGLoss, *, tau: float):
        super().__init__(loss_module, tau=tau)
        self._target_list, self._source_list = [], []
        for key, sources in self._sources.items():  # one tensordict of parameters per network
            targets = self._targets.get(f"target_{key}").flatten_keys()
            for name, source in sources.flatten_keys().items():
                self._target_list.append(targets.get(name).data)
                self._source_list.append(source.data)

    def step(self) -> None:
        torch._foreach_lerp_(self._target_list, self._source_list, 1 - self.eps)


class DDPGAgent:
    """Actor, critic, their targets (inside the loss), optimisers and the exploration module.

    With ``config.obs_norm`` the actor and critic read ŝ (:data:`NORMALISED_OBS`) from a :class:`RunningObsNorm`
    (``obs_norm``, updated by the trainer with every stored batch): :attr:`policy` and
    :attr:`exploration_policy` compute it from the raw observation, and :meth:`update` for each sampled batch, so
    the buffer keeps raw observations (:attr:`stored_keys`). ``config.random_eps`` > 0 mixes uniformly random
    actions into exploration (:class:`UniformActionMixing`, after the Gaussian noise).
    """

    def __init__(self, obs_shape: torch.Size, action_spec: Bounded, config: DDPGConfig):
        self.config = config
        self.action_spec = action_spec
        self.obs_norm = RunningObsNorm(obs_shape[-1], clip=config.obs_clip) if config.obs_norm else None
        obs_key = NORMALISED_OBS if config.obs_norm else keys.OBSERVATION
        self.actor = make_actor(obs_shape, action_spec, config.network, obs_key=obs_key)
        self.critic = make_critic(obs_shape, action_spec.shape[-1], config.network, obs_key=obs_key)
        self.loss = DDPGLoss(self.actor, self.critic, delay_actor=True, delay_value=True, loss_function="l2")
        self.loss.make_value_estimator(gamma=config.gamma)
        self.target_updater = FusedSoftUpdate(self.loss, tau=config.tau)
        self.actor_optim = torch.optim.Adam(
            self.loss.actor_network_params.flatten_keys().values(), lr=config.actor_lr, fused=True
        )
        self.critic_optim = torch.optim.Adam(
            self.loss.value_network_params.flatten_keys().values(), lr=config.critic_lr, fused=True
        )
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
        prefix = (
            []
            if self.obs_norm is None
            else [TensorDictModule(self.obs_norm, in_keys=[keys.OBSERVATION], out_keys=[NORMALISED_OBS])]
        )
        mixing = [UniformActionMixing(action_spec, config.random_eps)] if config.random_eps > 0 else []
        self.policy = TensorDictSequential(*prefix, self.actor) if prefix else self.actor
        """μ(s) on the raw observation (deterministic: evaluation, the hybrid chain)."""
        self.exploration_policy = TensorDictSequential(*prefix, self.actor, self.noise, *mixing)
        self._actor_net = actor_net(self.actor)
        self.active_actions: torch.Tensor | None = None
        """Which action components the env applies (bool, one per component), for ``config.held_l2``; the env's
        own mask (e.g. :class:`~esdrl.transforms.action_groups.ActionGroupMask`'s, shared, so it follows the
        curriculum), or None: every component is applied."""
        self.updates = 0

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """One critic step (``DDPGLoss.loss_value``), then one actor step against the updated critic
        (``DDPGLoss.loss_actor``, plus the optional action penalty), then one soft target update
        (``FusedSoftUpdate``)."""
        if self.obs_norm is not None:
            for key in ((), ("next",)):
                batch.set((*key, NORMALISED_OBS), self.obs_norm(batch.get((*key, keys.OBSERVATION))))
        value_loss, _ = self.loss.loss_value(batch)
        self.critic_optim.zero_grad(set_to_none=True)
        value_loss.backward()
        self.critic_optim.step()
        actor_loss = self._actor_loss(batch)
        self.actor_optim.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_optim.step()
        self.target_updater.step()
        self.updates += 1
        return {"loss_value": float(value_loss.detach()), "loss_actor": float(actor_loss.detach())}

    def _held_weights(self) -> torch.Tensor | None:
        """``held_l2`` where the env holds the component (``active_actions`` False), 0 elsewhere; None when no
        component is held or ``held_l2`` is 0."""
        if self.config.held_l2 == 0 or self.active_actions is None or bool(self.active_actions.all()):
            return None
        return self.config.held_l2 * (~self.active_actions).float()

    def _actor_loss(self, batch: TensorDictBase) -> torch.Tensor:
        """``DDPGLoss.loss_actor`` plus λ·mean(tanh output²) (``action_l2``) plus mean(w·tanh output²) with w from
        :meth:`_held_weights` (``held_l2``), on the actor output that loss computed (read by a forward hook, so
        the penalties cost no second actor pass)."""
        held = self._held_weights()
        if self.config.action_l2 == 0 and held is None:
            return self.loss.loss_actor(batch)[0]
        outputs = []
        hook = self._actor_net.register_forward_hook(lambda module, args, out: outputs.append(out))
        try:
            actor_loss, _ = self.loss.loss_actor(batch)
        finally:
            hook.remove()
        squared = outputs[0].tanh().pow(2)
        if self.config.action_l2 != 0:
            actor_loss = actor_loss + self.config.action_l2 * squared.mean()
        return actor_loss if held is None else actor_loss + (squared * held).mean()

    @property
    def stored_keys(self) -> tuple:
        """The keys a replay buffer must keep for :meth:`update`: the loss's, with the raw observation in place of ŝ."""
        raw = {NORMALISED_OBS: keys.OBSERVATION, ("next", NORMALISED_OBS): ("next", keys.OBSERVATION)}
        return tuple(dict.fromkeys(raw.get(key, key) for key in self.loss.in_keys))

    def state_dict(self) -> dict:
        """A snapshot (deep copy: optimiser state tensors would otherwise be shared with a loader)."""
        return copy.deepcopy(
            {
                "loss": self.loss.state_dict(),  # actor, critic and their targets
                "actor_optim": self.actor_optim.state_dict(),
                "critic_optim": self.critic_optim.state_dict(),
                "noise": self.noise.state_dict(),
                "updates": self.updates,
                "obs_norm": None if self.obs_norm is None else self.obs_norm.state_dict(),
            }
        )

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.actor_optim.load_state_dict(state["actor_optim"])
        self.critic_optim.load_state_dict(state["critic_optim"])
        self.noise.load_state_dict(state["noise"])
        self.updates = int(state["updates"])
        if self.obs_norm is not None:
            self.obs_norm.load_state_dict(state["obs_norm"])
