"""Safety supervisors: TensorDictModules that write the switch β ∈ {0, 1} (1 = RL, 0 = ES).

The paper's four controllers are one hybrid chain with four supervisors (ARCHITECTURE.md):

==========================  =====================================================================
controller                  supervisor
==========================  =====================================================================
(i)   DRL                   :class:`AlwaysRL`
(ii)  ES                    :class:`AlwaysES`
(iii) ES warm-started       :class:`HandoffOnce` — RL for the first ``handoff_step`` steps, then ES
      from the DRL action   for good (ES is warm-started with the RL action at engagement)
(iv)  ES-DRL                :class:`Predictive` for the LEBT — eq. (beta) on the predicted solve of
                            u_RL (envelopes vs 0.7 r_max); :class:`Threshold` on a plant diagnostic
                            for FetchPush (contact, eq. fetch_switch) and for the LEBT's reactive
                            option (the envelopes of the setting already in force)
==========================  =====================================================================

Options beside the paper's: :class:`Progress` (ES only where the RL makes no progress on a distance).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.data import Binary, Unbounded

from esdrl import keys
from esdrl.control.feasibility import Predictor, SafetyLimit
from esdrl.errors import ConfigError
from esdrl.hparams import ES_WHEN, HANDBACKS

_STEP_SPEC = {keys.SUPERVISOR_STEP: Unbounded(shape=(1,), dtype=torch.int64)}


class Supervisor(TensorDictModuleBase):
    """Writes ``beta`` (float32, shape ``(*batch, 1)``) from the current tensordict.

    Subclasses implement :meth:`decide`, returning a bool tensor (True = RL) of shape ``(*batch, 1)``, and
    :meth:`primer_specs` for any state they keep in the tensordict.
    """

    constant: bool | None = None
    """The decision of a supervisor that never reads the tensordict (True = RL), else ``None``."""

    def __init__(self, in_keys: Sequence[NestedKey] = (), state_keys: Sequence[NestedKey] = ()):
        super().__init__()
        self.in_keys = list(in_keys) + list(state_keys)
        self.out_keys = [keys.BETA] + list(state_keys)

    def primer_specs(self) -> dict:
        return {}

    def decide(self, tensordict: TensorDictBase) -> torch.Tensor:
        raise NotImplementedError

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        rl = self.decide(tensordict)
        tensordict.set(keys.BETA, rl.to(torch.float32))
        return tensordict


def _batch_flag(tensordict: TensorDictBase, value: bool) -> torch.Tensor:
    return torch.full((*tensordict.batch_size, 1), value, dtype=torch.bool, device=tensordict.device)


class AlwaysRL(Supervisor):
    """β ≡ 1: the DRL controller (i)."""

    constant = True

    def decide(self, tensordict):
        return _batch_flag(tensordict, True)


class AlwaysES(Supervisor):
    """β ≡ 0: the bounded-ES controller (ii)."""

    constant = False

    def decide(self, tensordict):
        return _batch_flag(tensordict, False)


class HandoffOnce(Supervisor):
    """β = 1 for the first ``handoff_step`` control steps of an episode, then 0 for good: controller (iii).

    ES engages at step ``handoff_step`` and is warm-started with the RL action of that step.
    """

    def __init__(self, handoff_step: int = 1):
        if int(handoff_step) < 0:
            raise ConfigError(owner="HandoffOnce", field="handoff_step", value=handoff_step, allowed="an integer ≥ 0")
        super().__init__(state_keys=[keys.SUPERVISOR_STEP])
        self.handoff_step = int(handoff_step)

    def primer_specs(self):
        return dict(_STEP_SPEC)

    def decide(self, tensordict):
        step = tensordict.get(keys.SUPERVISOR_STEP)
        tensordict.set(keys.SUPERVISOR_STEP, step + 1)
        return step < self.handoff_step


class Threshold(Supervisor):
    """β = 0 (ES) when ANY of ``keys`` reaches ``threshold``, else 1 (RL); optional hysteresis.

    ``es_when="above"``: ES when a value ≥ threshold; ``"below"``: ES when a value ≤ threshold (e.g. an
    objective that dropped). With ``hysteresis`` h > 0 an env in ES mode returns to RL only once every value
    is h clear of the threshold (the mode is kept in ``("supervisor", "es_mode")``, False after a reset); with
    ``latch`` an env stays in ES mode for the rest of the episode once it has entered it (FetchPush: RL for the
    approach, ES from the first contact on — the paper's "switch to bounded ES once physical interaction begins"). For
    the LEBT: keys = mean envelopes X̄, Ȳ,
    threshold = 0.7·r_max — ES takes over when either envelope approaches the aperture (the paper's text).
    For FetchPush: key = the contact flag, threshold = 0.5 (eq. fetch_switch).
    """

    def __init__(
        self,
        keys_: Sequence[NestedKey],
        threshold: float,
        hysteresis: float = 0.0,
        es_when: str = "above",
        latch: bool = False,
    ):
        keys_ = [tuple(k) if isinstance(k, (list, tuple)) else k for k in keys_]
        if not keys_:
            raise ValueError("Threshold: keys=[] is invalid; allowed: one or more diagnostic keys")
        if es_when not in ES_WHEN:
            raise ConfigError(owner="Threshold", field="es_when", value=es_when, allowed=f"one of {ES_WHEN}")
        if hysteresis < 0:
            raise ConfigError(owner="Threshold", field="hysteresis", value=hysteresis, allowed="≥ 0")
        stateful = hysteresis > 0 or latch
        super().__init__(in_keys=keys_, state_keys=[keys.SUPERVISOR_ES_MODE] if stateful else [])
        self.watch, self.threshold, self.hysteresis, self.latch = (
            keys_,
            float(threshold),
            float(hysteresis),
            bool(latch),
        )
        self.sign = 1.0 if es_when == "above" else -1.0  # compare sign·value against sign·threshold

    def primer_specs(self):
        if self.hysteresis == 0 and not self.latch:
            return {}
        return {keys.SUPERVISOR_ES_MODE: Binary(n=1, shape=(1,), dtype=torch.bool)}

    def _worst(self, tensordict: TensorDictBase) -> torch.Tensor:
        values = [tensordict.get(k).to(torch.float32).reshape(*tensordict.batch_size, -1) for k in self.watch]
        if len(values) == 1 and values[0].shape[-1] == 1:  # one value per env: the largest is that value
            return self.sign * values[0]
        return (self.sign * torch.cat(values, dim=-1)).amax(dim=-1, keepdim=True)

    def decide(self, tensordict):
        worst = self._worst(tensordict)  # in sign-adjusted units: ES when worst ≥ sign·threshold
        limit = self.sign * self.threshold
        rl = worst < limit
        if self.latch:  # ES for the rest of the episode once it has taken over
            rl = rl & ~tensordict.get(keys.SUPERVISOR_ES_MODE)
            tensordict.set(keys.SUPERVISOR_ES_MODE, ~rl)
        elif self.hysteresis > 0:
            stay_es = tensordict.get(keys.SUPERVISOR_ES_MODE) & (worst >= limit - self.hysteresis)
            rl = rl & ~stay_es
            tensordict.set(keys.SUPERVISOR_ES_MODE, ~rl)
        return rl


class Predictive(Supervisor):
    """eq. beta on the RL action's predicted solve: β = 1 (RL) where the predicted solve of ``action_rl`` passes
    ``limit`` (succeeds, and both mean envelopes stay below 0.7 r_max), β = 0 (ES) where it fails or reaches it.

    The paper's supervisor: "given the RL action u_RL, we integrate the KV equations to obtain X(z, t) and Y(z, t)",
    so ES takes over *before* an action that would violate the constraint or fail is applied, not after (a
    failed solve keeps the last feasible setting in force, whose envelopes are safe: a supervisor watching the
    setting in force never sees the violation). The prediction is made under the lattice of the current
    observation; the applied action meets the next step's.

    Options: ``reward_threshold`` — ES also where the predicted reward of u_RL is below it (choose it on tuning
    beams only); ``handback`` — ``"safe"`` (the paper: back to RL as soon as u_RL is predicted safe) or
    ``"better"`` (from ES mode back to RL only where u_RL is predicted safe *and* its predicted reward exceeds the
    reward of the setting in force, ES's, by ``margin``). Writes the predicted reward of u_RL under
    ``("supervisor", "predicted_objective")``.
    """

    def __init__(
        self,
        predictor: Predictor,
        keys_: Sequence[NestedKey],
        threshold: float,
        reward_threshold: float | None = None,
        handback: str = "safe",
        margin: float = 0.0,
        action_key: NestedKey = keys.ACTION_RL,
    ):
        if handback not in HANDBACKS:
            raise ConfigError(owner="Predictive", field="handback", value=handback, allowed=f"one of {HANDBACKS}")
        if predictor is None:
            raise ValueError(
                "Predictive: predictor=None is invalid; allowed: a callable (tensordict, action) -> "
                "prediction (the plant's predict; the experiment builder hands it over)"
            )
        stateful = handback == "better"
        super().__init__(
            in_keys=[action_key] + ([keys.OBJECTIVE] if stateful else []),
            state_keys=[keys.SUPERVISOR_ES_MODE] if stateful else [],
        )
        self.out_keys.append(keys.SUPERVISOR_PREDICTED)
        self.predictor, self.limit, self.action_key = predictor, SafetyLimit(keys_, threshold), action_key
        self.reward_threshold = None if reward_threshold is None else float(reward_threshold)
        self.handback, self.margin = handback, float(margin)

    def primer_specs(self):
        if self.handback != "better":
            return {}
        return {keys.SUPERVISOR_ES_MODE: Binary(n=1, shape=(1,), dtype=torch.bool)}

    def decide(self, tensordict):
        prediction = self.predictor(tensordict, tensordict.get(self.action_key))
        predicted = prediction.get(keys.OBJECTIVE).reshape(*tensordict.batch_size, 1)
        tensordict.set(keys.SUPERVISOR_PREDICTED, predicted)
        rl = self.limit(prediction).reshape(*tensordict.batch_size, 1)
        if self.reward_threshold is not None:
            rl = rl & (predicted >= self.reward_threshold)
        if self.handback == "better":
            in_es = tensordict.get(keys.SUPERVISOR_ES_MODE)
            better = predicted > tensordict.get(keys.OBJECTIVE).reshape(predicted.shape) + self.margin
            rl = rl & (~in_es | better)
            tensordict.set(keys.SUPERVISOR_ES_MODE, ~rl)
        return rl


class Progress(Supervisor):
    """β = 0 (ES) where the watched value (a distance to minimise: FetchPush's d2) has stalled away from its target:
    it has not fallen by ``min_drop`` over the last ``window`` steps and is at or above ``satisfied`` (a value below
    it — the block within 5 cm of the goal — is no stall to act on); β = 1 (RL) otherwise, and during the first
    ``window`` steps.

    Not the paper's rule (eq. fetch_switch hands over at contact): RL keeps pushing while it makes progress, and ES
    takes over only where the actor, out of its training distribution, stops getting the block to the goal. The
    last ``window`` values are kept in ``("supervisor", "history")`` (a ring, oldest first after each step) and
    their count in ``("supervisor", "step")``; both restart on reset.
    """

    def __init__(self, keys_: Sequence[NestedKey], window: int = 40, min_drop: float = 0.0, satisfied: float = 0.0):
        keys_ = [tuple(k) if isinstance(k, (list, tuple)) else k for k in keys_]
        if len(keys_) != 1:
            raise ConfigError(owner="Progress", field="keys", value=keys_, allowed="one key (the distance it watches)")
        if int(window) < 1:
            raise ConfigError(owner="Progress", field="window", value=window, allowed="an integer ≥ 1 [steps]")
        if not min_drop >= 0:
            raise ConfigError(owner="Progress", field="min_drop", value=min_drop, allowed="≥ 0")
        super().__init__(in_keys=keys_, state_keys=[keys.SUPERVISOR_HISTORY, keys.SUPERVISOR_STEP])
        self.watch, self.window, self.min_drop, self.satisfied = (
            keys_[0],
            int(window),
            float(min_drop),
            float(satisfied),
        )

    def primer_specs(self):
        return {keys.SUPERVISOR_HISTORY: Unbounded(shape=(self.window,), dtype=torch.float32), **_STEP_SPEC}

    def decide(self, tensordict):
        value = tensordict.get(self.watch).to(torch.float32).reshape(*tensordict.batch_size, 1)
        history, count = tensordict.get(keys.SUPERVISOR_HISTORY), tensordict.get(keys.SUPERVISOR_STEP)
        oldest = history[..., :1]  # the value ``window`` steps ago, once the ring is full
        stalled = (count >= self.window) & (value >= oldest - self.min_drop) & (value >= self.satisfied)
        tensordict.set(keys.SUPERVISOR_HISTORY, torch.cat([history[..., 1:], value], dim=-1))
        tensordict.set(keys.SUPERVISOR_STEP, count + 1)
        return ~stalled


class SupervisorBank(Supervisor):
    """Supervisor k decides β for the envs whose group index is k: several controllers of the hybrid chain, which
    differ only in their supervisor, in one batched env (one env step for all of them).

    Each supervisor that reads the tensordict decides on the whole batch (they are cheap) and each env keeps its own
    supervisor's decision; the decisions of the constant ones (:attr:`Supervisor.constant`: always RL, always ES)
    are laid out once. Their state keys must differ (two supervisors writing one key would mix their state), and so
    the bank holds at most one supervisor of each stateful kind."""

    def __init__(self, supervisors: Sequence[Supervisor], group: torch.Tensor):
        state = [k for s in supervisors for k in s.primer_specs()]
        shared = sorted({str(k) for k in state if state.count(k) > 1})
        if shared:
            raise ValueError(
                f"SupervisorBank: supervisors share the state keys {shared}; allowed: supervisors "
                "whose state keys differ (run the others in their own env)"
            )
        group = group.long().reshape(-1, 1)
        if group.numel() and not (0 <= int(group.min()) and int(group.max()) < len(supervisors)):
            raise ValueError(
                f"SupervisorBank: group indices {sorted(set(group.reshape(-1).tolist()))} are invalid; allowed: "
                f"0 … {len(supervisors) - 1} (one per supervisor)"
            )
        inputs = [k for s in supervisors for k in s.in_keys if k not in state]
        super().__init__(in_keys=list(dict.fromkeys(inputs)), state_keys=state)
        self.supervisors = torch.nn.ModuleList(supervisors)
        self.register_buffer("group", group)
        self.varying = [k for k, s in enumerate(supervisors) if s.constant is None]
        fixed = [bool(supervisors[k].constant) for k in group.reshape(-1).tolist()]
        self.register_buffer("fixed", torch.tensor(fixed, dtype=torch.bool).reshape(group.shape))
        self.register_buffer("members", torch.stack([group == k for k in self.varying]) if self.varying else None)

    def primer_specs(self) -> dict:
        return {k: v for s in self.supervisors for k, v in s.primer_specs().items()}

    def decide(self, tensordict):
        rl, members = self.fixed, self.members
        if tuple(tensordict.batch_size) != tuple(rl.shape[:-1]):
            raise ValueError(
                f"SupervisorBank: batch {tuple(tensordict.batch_size)} is invalid; allowed: {tuple(rl.shape[:-1])} "
                "(one group index per env)"
            )
        for i, k in enumerate(self.varying):
            rl = torch.where(members[i], self.supervisors[k].decide(tensordict), rl)
        return rl.clone() if rl is self.fixed else rl
