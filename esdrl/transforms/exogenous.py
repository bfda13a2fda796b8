"""Base transform for exogenous plant inputs that follow a schedule in time.

Time variation is a transform (ARCHITECTURE.md): the nominal plant reads an exogenous input key (for instance
``("plant", "b")``) and keeps it constant; a subclass of :class:`ExogenousSchedule` overwrites that key before
every step from the plant's step counter, so any plant becomes time-varying from config.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import Transform

from esdrl import keys


class ExogenousSchedule(Transform):
    """Writes ``key = value(step)`` into the input of every step and into the reset output.

    Subclasses implement :meth:`value`, mapping an int64 time index (shape ``(*batch, 1)``) to the input.
    With ``lead=0`` the index of a step is the plant's counter n, the input holding over the interval
    ``[n, n + 1)`` (the 1-D plant's b). With ``lead=1`` it is n + 1: the input belongs to the setting the step
    produces, as in the paper's Q(t + 1) = u(o(t), t) (the LEBT's magnet perturbation and drift). On reset the
    index is the counter itself (0), the initial setting.
    """

    def __init__(self, key: NestedKey, step_key: NestedKey = keys.PLANT_STEP, lead: int = 0):
        super().__init__(in_keys=[], out_keys=[])
        self.key = key
        self.step_key = step_key
        self.lead = int(lead)

    def value(self, step: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def _write(self, tensordict: TensorDictBase, lead: int) -> TensorDictBase:
        step = tensordict.get(self.step_key) + lead
        current = tensordict.get(self.key, None)
        new = self.value(step)
        if current is not None:
            new = new.to(current.dtype).expand_as(current)
        tensordict.set(self.key, new.clone())
        return tensordict

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self._write(tensordict, self.lead)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._write(tensordict_reset, 0)
