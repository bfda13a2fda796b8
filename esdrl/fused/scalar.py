"""A fused closed loop for the 1-D plant (paper, "Motivating Example": ẋ = a·x + b(t)·u, b(t) = b0·cos(2πft),
V = exp(−x²)) under the hybrid chain: the same run as
:func:`~esdrl.harness.evaluation.run_closed_loop`, without the tensordict machinery.

On the 1-D plant a control step is a few dozen tensor operations on ``(envs, 1)`` tensors; the TorchRL step around
them (the transforms' inverse and forward passes, the spec checks, ``step_mdp``, the tensordict gets and sets of
every module) costs several times more. Here the rollout's state is a flat mapping of tensordict keys to tensors
(:class:`Leaves`, which answers the ``get``/``set``/``batch_size``/``device`` the chain's modules ask of a
tensordict), and each step calls, on the whole batch at once:

* every module of the :class:`~esdrl.control.HybridPolicy` in its order, through its own ``forward``: the grouped
  DDPG actors, the supervisor (or bank of supervisors), bounded ES (its batched update), the mixer of eq. ESRL;
* the control direction b(t) of :class:`~esdrl.transforms.ControlDirectionDrift`, computed by its own ``value``
  for a block of steps at once (it depends on the step counter only);
* the plant's interval, :meth:`~esdrl.plants.scalar.ScalarTVEnv.advance` (what ``ScalarTVEnv._step`` runs).

So there is one copy of the math, and the recorded numbers are the tensordict path's bit for bit (tested). Two
things that equality rests on: torch's elementwise ``cos`` gives an element the same value wherever it sits in a
tensor (b(t) is computed for a block of steps, not per step; the tests compare the bits); and on a batch of one the
tensordict path's ES takes its lean single-env update, which equals the batched one that runs here except, rarely,
in the last bit (:mod:`esdrl.control.es_backend`). The reset is the env's own ``reset()`` (the plant's generator
draws x(0) as there, the primer creates the controller state); the loop, like ``run_closed_loop``, never resets
again.

:func:`fused_closed_loop` refuses, with :class:`NotFusable` (a ``NotImplementedError``), any env or policy it does
not recognise; :func:`closed_loop` falls back to ``run_closed_loop`` there.
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.envs import Compose, EnvBase, TensorDictPrimer, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from esdrl import keys
from esdrl.control import BoundedES, HybridPolicy, SupervisorBank
from esdrl.control.hybrid import Mixer
from esdrl.control.supervisors import AlwaysES, AlwaysRL, HandoffOnce, Progress, Threshold
from esdrl.harness.evaluation import GroupedActor, run_closed_loop
from esdrl.plants.scalar import B_KEY, X_KEY, ScalarTVEnv
from esdrl.progress import tqdm
from esdrl.transforms.control_direction import ControlDirectionDrift
from esdrl.transforms.exogenous import ExogenousSchedule

log = logging.getLogger(__name__)

SUPERVISORS = (AlwaysRL, AlwaysES, HandoffOnce, Threshold, Progress)
"""The supervisors the fused loop runs (alone or in a :class:`~esdrl.control.SupervisorBank`): those that decide
from the tensordict alone. A predictive supervisor asks the plant for a prediction, which the 1-D plant has not."""

FLAGS = (keys.REWARD, "done", "terminated", "truncated")
"""The plant's outputs that only a recording reads."""

BLOCK = 1024
"""Steps whose exogenous inputs are computed at once."""

_MISSING = object()


class NotFusable(NotImplementedError):
    """The env or the policy is not one the fused loop runs; run it with ``run_closed_loop`` instead."""


class Leaves(dict):
    """Tensordict keys (nested ones as tuples) → tensors: the rollout's state, with the part of the tensordict
    interface the chain's modules use — ``get(key[, default])``, ``set(key, value)``, ``batch_size``, ``device``."""

    __slots__ = ("batch_size", "device")

    def __init__(self, tensordict: TensorDictBase):
        super().__init__((key, tensordict.get(key)) for key in tensordict.keys(True, True))
        self.batch_size, self.device = tensordict.batch_size, tensordict.device

    def get(self, key: NestedKey, default=_MISSING):
        try:
            return self[key]
        except KeyError:
            if _plain(key) in self:
                return self[_plain(key)]
            if default is _MISSING:
                raise KeyError(
                    f"key {key!r} not found in the fused loop's state; it has {sorted(map(str, self))}"
                ) from None
            return default

    def set(self, key: NestedKey, value: torch.Tensor) -> Leaves:
        self[_plain(key)] = value
        return self


@dataclass
class ScalarLoop:
    """The parts of a fusable rollout: the plant, its control-direction schedules (in the order their inverse
    passes run) and the chain's module ``forward`` methods (in the policy's order)."""

    plant: ScalarTVEnv
    schedules: list[ControlDirectionDrift]
    modules: list[Callable]
    leaves = Leaves
    """The state's type (what the chain's modules take for a tensordict)."""

    def advance(self, state: Leaves, flags: bool) -> None:
        """The plant's interval (``ScalarTVEnv._step``) on ``state``, in place; ``flags``: with the reward and the
        done flags."""
        state.update(
            self.plant.advance(
                state[X_KEY], state[keys.PLANT_STEP], state[keys.STATUS], state[B_KEY], state[keys.ACTION], flags
            )
        )


def fusable(env: EnvBase, policy) -> ScalarLoop:
    """The parts of ``env`` and ``policy`` the fused loop runs, or :class:`NotFusable` naming the first part it
    does not: ``env`` a ``TransformedEnv`` around :class:`~esdrl.plants.scalar.ScalarTVEnv` with only
    :class:`~esdrl.transforms.ControlDirectionDrift` (on the plant's step counter) and ``TensorDictPrimer``
    transforms; ``policy`` a :class:`~esdrl.control.HybridPolicy` of an optional ``GroupedActor``, a supervisor of
    :data:`SUPERVISORS` (or a bank of them), bounded ES and the mixer, without feasibility modules."""
    if not isinstance(env, TransformedEnv) or type(env.base_env) is not ScalarTVEnv:
        raise NotFusable(
            f"fused rollout: env {type(env).__name__} is not fusable; allowed: a TransformedEnv around ScalarTVEnv"
        )
    transforms = list(env.transform.transforms) if isinstance(env.transform, Compose) else [env.transform]
    schedules = []
    for transform in transforms:
        if type(transform) is ControlDirectionDrift and transform.step_key == keys.PLANT_STEP:
            schedules.append(transform)
        elif type(transform) is not TensorDictPrimer:
            raise NotFusable(
                f"fused rollout: transform {type(transform).__name__} is not fusable; allowed: "
                "ControlDirectionDrift (on the plant's step counter) and TensorDictPrimer"
            )
    if type(policy) is not HybridPolicy:
        raise NotFusable(
            f"fused rollout: policy {type(policy).__name__} is not fusable; allowed: a HybridPolicy "
            "(esdrl.control.hybrid)"
        )
    modules = list(policy.module)
    expected = [m for m in (policy.actor, policy.supervisor, policy.es) if m is not None]
    if len(modules) != len(expected) + 1 or any(a is not b for a, b in zip(modules, expected)):
        extra = [type(m).__name__ for m in modules if not any(m is e for e in expected) and type(m) is not Mixer]
        raise NotFusable(
            f"fused rollout: modules {extra} of the chain are not fusable; allowed: actor, supervisor, ES and mixer "
            "only (no feasibility modules)"
        )
    if policy.actor is not None and type(policy.actor) is not GroupedActor:
        raise NotFusable(
            f"fused rollout: actor {type(policy.actor).__name__} is not fusable; allowed: GroupedActor "
            "(the per-seed actors stacked)"
        )
    supervisor = policy.supervisor
    members = list(supervisor.supervisors) if type(supervisor) is SupervisorBank else [supervisor]
    for member in members:
        if type(member) not in SUPERVISORS:
            raise NotFusable(
                f"fused rollout: supervisor {type(member).__name__} is not fusable; allowed: "
                f"{[s.__name__ for s in SUPERVISORS]}, alone or in a SupervisorBank"
            )
    if type(policy.es) is not BoundedES or type(modules[-1]) is not Mixer:
        raise NotFusable(
            f"fused rollout: {type(policy.es).__name__} → {type(modules[-1]).__name__} is not fusable; allowed: "
            "BoundedES, then Mixer"
        )
    return ScalarLoop(env.base_env, schedules[::-1], [m.forward for m in modules])


@torch.no_grad()
def fused_closed_loop(
    env: EnvBase,
    policy: TensorDictModuleBase,
    steps: int,
    record: Sequence[NestedKey],
    progress: bool = True,
    desc: str = "rollout",
    from_reset: Sequence[NestedKey] = (),
) -> dict[NestedKey, torch.Tensor]:
    """:func:`~esdrl.harness.evaluation.run_closed_loop` of the 1-D plant and the hybrid chain, fused: ``steps``
    control steps without auto-reset (exploration off), the ``record`` keys stacked to ``(*batch, steps, ...)``
    (those also in ``from_reset`` with their reset value first: ``steps + 1``). The same numbers, bit for bit.

    Raises :class:`NotFusable` (before the reset, so the env's generator is untouched) for an env or policy that
    :func:`fusable` does not recognise."""
    return drive(env, fusable(env, policy), steps, record, progress, desc, from_reset)


def drive(
    env: EnvBase,
    loop,
    steps: int,
    record: Sequence[NestedKey],
    progress: bool = True,
    desc: str = "rollout",
    from_reset: Sequence[NestedKey] = (),
) -> dict[NestedKey, torch.Tensor]:
    """The fused rollout of ``loop`` (a :class:`ScalarLoop`, or another plant's loop with the same parts: its
    ``leaves`` type, ``schedules``, ``modules`` and ``advance``) on ``env``, as :func:`fused_closed_loop`
    describes: the env's own reset, then per step the chain's modules, the schedules' inputs, the plant."""
    modules = loop.modules
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        traces: dict[NestedKey, list[torch.Tensor]] = {key: [] for key in record}
        for key in from_reset:
            traces[key].append(td.get(key).clone())
        state = loop.leaves(td)
        columns = [(key, traces[key]) for key in record]
        flags = any(_plain(key) in FLAGS for key in record)  # the chain reads neither the reward nor the done flags
        start = time.perf_counter()
        # inference mode: no version counters on the step's tensors; they stay inside the loop (the stacked traces
        # below, made outside it, are ordinary tensors)
        with tqdm(total=steps, disable=not progress, desc=desc) as bar, torch.inference_mode():
            for block in range(0, steps, BLOCK):
                n = min(BLOCK, steps - block)
                inputs = [_schedule(s, state, n) for s in loop.schedules]  # the block's exogenous inputs
                for t in range(n):
                    for forward in modules:
                        forward(state)
                    for key, values in inputs:
                        state[key] = values[t]
                    loop.advance(state, flags)
                    for key, trace in columns:
                        trace.append(state.get(key))
                bar.update(n)
        log.info("%s: %d steps of %d envs done in %.1f s (fused)", desc, steps, td.numel(), time.perf_counter() - start)
    return {key: torch.stack(trace, dim=len(env.batch_size)) for key, trace in traces.items()}


def _plain(key: NestedKey) -> NestedKey:
    """A key as the state holds it: a 1-tuple as its name."""
    return key[0] if type(key) is tuple and len(key) == 1 else key


def _schedule(schedule: ExogenousSchedule, state: Leaves, n: int) -> tuple[NestedKey, torch.Tensor]:
    """The input ``schedule`` writes before each of the next ``n`` steps, as its inverse pass would
    (``ExogenousSchedule._write``): its ``value`` at the step counter of each step (the plant counts every env's
    steps by one), in the dtype and shape of the value it replaces."""
    now = state[schedule.step_key]
    clock = now.unsqueeze(0) + torch.arange(n, dtype=now.dtype, device=now.device).reshape(n, *([1] * now.ndim))
    values = schedule.value(clock + schedule.lead)
    current = state.get(schedule.key, None)
    if current is not None:
        values = values.to(current.dtype).expand(n, *current.shape)
    return schedule.key, values


def closed_loop(
    env: EnvBase,
    policy: TensorDictModuleBase,
    steps: int,
    record: Sequence[NestedKey],
    progress: bool = True,
    desc: str = "rollout",
    from_reset: Sequence[NestedKey] = (),
) -> dict[NestedKey, torch.Tensor]:
    """:func:`fused_closed_loop` where the env and policy are fusable, else
    :func:`~esdrl.harness.evaluation.run_closed_loop` (same arguments, same result)."""
    return fused_or_tensordict(
        functools.partial(fusable, env, policy), env, policy, steps, record, progress, desc, from_reset
    )


@torch.no_grad()
def fused_or_tensordict(
    make_loop: Callable[[], object],
    env: EnvBase,
    policy: TensorDictModuleBase,
    steps: int,
    record: Sequence[NestedKey],
    progress: bool = True,
    desc: str = "rollout",
    from_reset: Sequence[NestedKey] = (),
) -> dict[NestedKey, torch.Tensor]:
    """:func:`drive` of the loop ``make_loop()`` builds (a plant's ``fusable`` on ``env`` and ``policy``), or, where
    it raises :class:`NotFusable`, :func:`~esdrl.harness.evaluation.run_closed_loop` of ``policy`` on ``env`` — the
    same numbers either way; the loop is built once."""
    try:
        loop = make_loop()
    except NotFusable as why:
        log.info("%s: the tensordict rollout (%s)", desc, why)
        return run_closed_loop(env, policy, steps, record, progress=progress, desc=desc, from_reset=from_reset)
    return drive(env, loop, steps, record, progress, desc, from_reset)
