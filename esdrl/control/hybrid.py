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


class Mixer(TensorDictModuleBase):
    """``action = β·action_rl + (1 − β)·action_es``; without an actor, ``action = action_es`` (β must be 0)."""

    def __init__(self, with_rl: bool = True):
        super().__init__()
        self.with_rl = with_rl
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
        tensordict.set(keys.ACTION, torch.where(beta > 0.5, u_rl, u_es))
        return tensordict


class HybridPolicy(TensorDictSequential):
    """actor (optional) → supervisor → adjustments (optional) → bounded ES → mixer, with the env primer for their
    state. ``adjust``: modules that prepare ES's inputs once β is known (``esdrl.control.feasibility``: a warm start
    scaled into the feasible set, θ moved out of an infeasible region after a failed step)."""

    def __init__(self, supervisor: Supervisor, es: BoundedES, actor: TensorDictModuleBase | None = None,
                 adjust: Sequence[TensorDictModuleBase] = ()):
        modules = [*([actor] if actor is not None else []), supervisor, *adjust, es, Mixer(with_rl=actor is not None)]
        super().__init__(*modules)
        self.actor, self.supervisor, self.es = actor, supervisor, es

    def make_primer(self) -> TensorDictPrimer:
        """A ``TensorDictPrimer`` creating the ES and supervisor state on reset (append it to the env)."""
        specs = {**self.es.primer_specs(), **self.supervisor.primer_specs()}
        return TensorDictPrimer(specs, expand_specs=True)
