"""Predicted feasibility: the paper's safety limit (eq. beta) judged on a predicted solve, and settings scaled back
toward the origin of the actions until the prediction passes it.

A *predictor* is any callable ``predictor(tensordict, action) -> TensorDict`` that answers "what would this action
do now" without applying it: ``action`` of shape ``(*lead, *tensordict.batch_size, n)`` (candidate rows for each
env), the answer of batch ``action.shape[:-1]`` with at least ``("diag", "status")`` (0 = the solve succeeds),
``("diag", "objective")`` and the keys a :class:`SafetyLimit` watches. The LEBT plant's
``LEBTEnv.predict`` is one (the paper: "given the RL action u_RL, we integrate the KV equations to obtain X, Y");
the experiment builder hands it to the controller, so this package never imports a plant.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey

from esdrl import keys
from esdrl.errors import ConfigError

Predictor = Callable[[TensorDictBase, torch.Tensor], TensorDictBase]
SCALING_ROWS = ("handoff", "failed")


class SafetyLimit:
    """Whether a predicted solve is safe: it succeeds (status 0) and every watched value is below ``threshold``.

    For the LEBT: ``keys_`` = the predicted mean envelopes X̄, Ȳ and ``threshold`` = 0.7·r_max, eq. beta's RL mode
    (a value that is not a number — a failed solve's — is not safe)."""

    def __init__(self, keys_: Sequence[NestedKey], threshold: float):
        self.watch = [tuple(k) if isinstance(k, (list, tuple)) else k for k in keys_]
        if not self.watch:
            raise ValueError("SafetyLimit: keys=[] is invalid; allowed: one or more predicted diagnostic keys")
        self.threshold = float(threshold)

    def __call__(self, prediction: TensorDictBase) -> torch.Tensor:
        """A bool tensor of shape ``(*prediction.batch_size, 1)``: True where the prediction is safe."""
        safe = prediction.get(keys.STATUS) == 0
        for key in self.watch:
            safe = safe & (prediction.get(key) < self.threshold)  # NaN compares False
        return safe


class FeasibleScaling(TensorDictModuleBase):
    """``out_key = s·source_key`` on the rows ``rows`` selects, with ``s`` the first of ``scales`` whose predicted
    solve passes ``limit`` (the last scale where none does); elsewhere ``out_key = source_key``.

    ``source_key`` holds relative actions (û, eq. Q(t+1) = Q(0) + û): scaling by ``s`` moves a setting toward the
    nominal Q(0) the RL was trained around, and ``s = 0`` is Q(0) itself. ``rows``:

    * ``"handoff"`` — where ES engages this step (β = 0 now, ES not engaged before): ES's warm start, so it begins
      inside the feasible set instead of at the RL action that has just been judged unsafe;
    * ``"failed"`` — where ES drives and the last step failed (status ≠ 0): the plant has kept its last feasible
      setting, which the next lattice has made infeasible too; ES restarting from it sees a flat failure cost and
      has no direction to climb, so θ is moved to the largest scaling of it that the current lattice accepts.

    Without a predictor every selected row takes ``scales[0]`` (a fixed blend, no solve). With one, the selected
    rows cost ``len(scales)`` predicted solves each, in one batched call.
    """

    def __init__(
        self,
        source_key: NestedKey,
        out_key: NestedKey,
        scales: Sequence[float],
        rows: str,
        predictor: Predictor | None = None,
        limit: SafetyLimit | None = None,
    ):
        super().__init__()
        scales = [float(s) for s in scales]
        if not scales or any(not 0.0 <= s <= 1.0 for s in scales):
            raise ConfigError(
                owner="FeasibleScaling", field="scales", value=scales, allowed="one or more values in [0, 1]"
            )
        if rows not in SCALING_ROWS:
            raise ConfigError(owner="FeasibleScaling", field="rows", value=rows, allowed=f"one of {SCALING_ROWS}")
        if (predictor is None) != (limit is None):
            raise ValueError("FeasibleScaling: predictor and limit go together; allowed: both or neither")
        self.source_key, self.out_key, self.rows = source_key, out_key, rows
        self.predictor, self.limit = predictor, limit
        self.register_buffer("scales", torch.tensor(scales, dtype=torch.float32))
        self.in_keys = [source_key, keys.BETA] + ([keys.ES_ENGAGED] if rows == "handoff" else [keys.STATUS])
        self.out_keys = [out_key]

    def selected(self, tensordict: TensorDictBase) -> torch.Tensor:
        """Indices of the envs this step scales (rows of the flattened batch)."""
        es = tensordict.get(keys.BETA).reshape(-1) < 0.5
        if self.rows == "handoff":
            engaged = tensordict.get(keys.ES_ENGAGED, None)
            before = torch.zeros_like(es) if engaged is None else engaged.reshape(-1)
            return (es & ~before).nonzero().reshape(-1)
        return (es & (tensordict.get(keys.STATUS).reshape(-1) != 0)).nonzero().reshape(-1)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        source = tensordict.get(self.source_key)
        out = source.clone()
        rows = self.selected(tensordict)
        if len(rows):
            out[rows] = self.scaled(tensordict[rows], source[rows])
        tensordict.set(self.out_key, out)
        return tensordict

    def scaled(self, sub: TensorDictBase, source: torch.Tensor) -> torch.Tensor:
        """The chosen scaling of ``source`` (R, n) for the sub-batch ``sub`` (R envs)."""
        if self.predictor is None:
            return self.scales[0] * source
        candidates = self.scales.reshape(-1, 1, 1) * source  # (S, R, n)
        safe = self.limit(self.predictor(sub, candidates))[..., 0]  # (S, R)
        safe[-1] = True  # none passes: the last scale
        first = safe.to(torch.int8).argmax(0)  # the first safe scale per env
        return candidates[first, torch.arange(len(first))]
