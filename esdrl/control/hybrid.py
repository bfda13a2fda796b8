"""The hybrid ES-DRL policy (paper eq. ESRL): u = β·u_RL + (1 − β)·u_ES.

One chain serves all four controllers of the paper; only the supervisor differs::

    td ─▶ actor ─▶ action_rl ─▶ supervisor ─▶ beta ─▶ BoundedES ─▶ action_es ─▶ Mixer ─▶ action

The supervisor runs before ES so that ES knows, in the same step, whether it is engaged: on every RL → ES
handoff ES warm-starts θ from ``action_rl`` before taking its first bounded step (parameter form; in the feedback
form ES simply continues from the plant state the RL reached).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torchrl.envs import TensorDictPrimer

from esdrl import keys
from esdrl.control.es import BoundedES
from esdrl.control.supervisors import Supervisor
from esdrl.errors import ConfigError
from esdrl.hparams import MIXES


class Mixer(TensorDictModuleBase):
    """``mix="switch"`` (eq. ESRL): ``action = β·action_rl + (1 − β)·action_es``; ``mix="residual"``: ``action =
    clip(action_rl + (1 − β)·action_es, low, high)`` — where the supervisor hands over (β = 0), ES's bounded dither
    is added to the RL action instead of replacing it, clipped to the action bounds ``low``/``high``. Without an
    actor, ``action = action_es`` (β must be 0)."""

    def __init__(self, with_rl: bool = True, mix: str = "switch", low=None, high=None):
        super().__init__()
        if mix not in MIXES:
            raise ConfigError(owner="Mixer", field="mix", value=mix, allowed=f"one of {MIXES}")
        if mix == "residual" and (low is None or high is None or not with_rl):
            raise ValueError("Mixer: mix='residual' needs an actor and the action bounds low and high")
        self.with_rl, self.mix = with_rl, mix
        self.low = None if low is None else torch.as_tensor(low, dtype=torch.float32)
        self.high = None if high is None else torch.as_tensor(high, dtype=torch.float32)
        self.in_keys = [keys.BETA, keys.ACTION_ES] + ([keys.ACTION_RL] if with_rl else [])
        self.out_keys = [keys.ACTION]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        beta = tensordict.get(keys.BETA)
        u_es = tensordict.get(keys.ACTION_ES)
        if not self.with_rl:
            if bool((beta > 0).any()):
                raise ValueError("Mixer: beta > 0 but the policy has no RL actor; use the always-ES supervisor")
            tensordict.set(keys.ACTION, u_es.clone())
            return tensordict
        u_rl = tensordict.get(keys.ACTION_RL)
        if self.mix == "residual":
            mixed = torch.where(beta > 0.5, u_rl, u_rl + u_es)
            tensordict.set(keys.ACTION, torch.maximum(torch.minimum(mixed, self.high), self.low))
            return tensordict
        tensordict.set(keys.ACTION, torch.where(beta > 0.5, u_rl, u_es))
        return tensordict


class HybridPolicy(TensorDictSequential):
    """actor (optional) → supervisor → adjustments (optional) → bounded ES → mixer (``mix``: :data:`MIXES`; a
    residual is clipped to ES's bounds, which are the action bounds), with the env primer for their state. ``adjust``:
    modules that prepare ES's inputs once β is known (``esdrl.control.feasibility``: a warm start
    scaled into the feasible set, θ moved out of an infeasible region after a failed step)."""

    def __init__(
        self,
        supervisor: Supervisor,
        es: BoundedES,
        actor: TensorDictModuleBase | None = None,
        adjust: Sequence[TensorDictModuleBase] = (),
        mix: str = "switch",
    ):
        mixer = Mixer(with_rl=actor is not None, mix=mix, low=es.low, high=es.high)
        modules = [*([actor] if actor is not None else []), supervisor, *adjust, es, mixer]
        super().__init__(*modules)
        self.actor, self.supervisor, self.es = actor, supervisor, es

    def make_primer(self) -> TensorDictPrimer:
        """A ``TensorDictPrimer`` creating the ES and supervisor state on reset (append it to the env)."""
        specs = {**self.es.primer_specs(), **self.supervisor.primer_specs()}
        return TensorDictPrimer(specs, expand_specs=True)
