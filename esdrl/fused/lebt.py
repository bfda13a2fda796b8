"""A fused closed loop for the LEBT (paper, "Simulation Results": the robustness study): the KV plant (eq. kvx, kvy,
reward eq. reward) under the magnet perturbation Q_j(t) = Q_j* + A(t)·sin(νt) and the geometric drift ΔL_9-10(t),
driven by a hybrid chain (eq. ESRL; the supervisor of eq. beta on the predicted solve) or a study's own baseline:
the same run as :func:`~esdrl.harness.evaluation.run_closed_loop`, without the tensordict machinery.

A KV solve of the study's batch costs about a millisecond; the TorchRL step around it (the transforms' passes, the
spec checks, ``step_mdp``, the tensordict gets and sets of every module) cost twice that again. Here, as in
:mod:`esdrl.fused.scalar` (whose driver runs the loop), the rollout's state is a flat mapping of tensordict keys
to tensors (:class:`Batch`), and each step calls, on the whole batch at once:

* every module of the :class:`~esdrl.control.HybridPolicy` in its order, through its own ``forward``: the actor
  (the shipped one's modules — decimation and standardisation, the MLP, TorchRL's ``TanhModule`` — one after
  another, or a ``GroupedActor``), the supervisor (the predictive one asks the plant's own ``predict``), the
  feasible scalings of ES's warm start and recovery (``FeasibleScaling``, whose sub-batch ``tensordict[rows]``
  is :class:`Rows`), bounded ES (its batched update), the mixer — or the ``forward`` of a study's baseline
  policy (``policies``);
* the perturbations' inputs (:class:`~esdrl.transforms.magnet.MagnetPerturbation`,
  :class:`~esdrl.transforms.geometric.GeometricDrift`), computed by their own ``value`` for a block of steps at
  once (they depend on the step counter only);
* the plant's step, :meth:`~esdrl.plants.lebt.env.LEBTEnv.advance` (what ``LEBTEnv._step`` runs), then the
  measurement transforms' ``_step`` (:class:`~esdrl.transforms.failure_cost.GradedFailureCost`).

So there is one copy of the math, and the recorded numbers are the tensordict path's bit for bit (tested). Two
things that equality rests on: torch's elementwise ``sin`` and the schedules' interpolation give an element the
same value wherever it sits in a tensor (the inputs are computed a block of steps at a time; the tests compare
the bits); and a batch of one is refused, because there the tensordict path's ES takes its lean single-env update,
which equals the batched one that runs here only up to, rarely, the last bit (:mod:`esdrl.control.es_backend`).
The reset is the env's own ``reset()`` (the plant's generator draws the beams as there); the loop, like
``run_closed_loop``, never resets again.

:func:`fused_closed_loop` refuses, with :class:`~esdrl.fused.scalar.NotFusable`, any env or policy it does not
recognise; :func:`closed_loop` falls back to ``run_closed_loop`` there.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial

import torch
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from tensordict.utils import NestedKey
from torchrl.envs import Compose, EnvBase, TensorDictPrimer, TransformedEnv
from torchrl.envs.transforms import Transform
from torchrl.modules import TanhModule

from esdrl import keys
from esdrl.control import BoundedES, HybridPolicy, SupervisorBank
from esdrl.control.feasibility import FeasibleScaling
from esdrl.control.hybrid import Mixer
from esdrl.control.supervisors import Predictive
from esdrl.fused.scalar import _MISSING, SUPERVISORS, Leaves, NotFusable, drive, fused_or_tensordict
from esdrl.harness.evaluation import GroupedActor
from esdrl.plants.lebt.env import INIT_KEY, INITIAL_SETTING_KEY, OVERRIDE_KEY, SHIFT_KEY, LEBTEnv
from esdrl.transforms.exogenous import ExogenousSchedule
from esdrl.transforms.failure_cost import GradedFailureCost
from esdrl.transforms.geometric import GeometricDrift
from esdrl.transforms.magnet import MagnetPerturbation

SCHEDULES = (MagnetPerturbation, GeometricDrift)
"""The exogenous inputs the fused loop writes (on the plant's step counter)."""

MEASUREMENTS = (GradedFailureCost,)
"""The transforms that add a key to each step's output, from the output alone."""

_TANH = inspect.unwrap(TanhModule.forward)  # its map on anything with get and set (the dispatch wrapper needs a TD)


class Batch(Leaves):
    """:class:`~esdrl.fused.scalar.Leaves` with the rest of the tensordict interface the LEBT's chain uses: the
    number of batch dims (the plant's ``predict`` checks it) and rows, ``state[index]`` for an index tensor (the
    sub-batch ``tensordict[rows]`` of ``FeasibleScaling``)."""

    __slots__ = ()

    @property
    def batch_dims(self) -> int:
        return len(self.batch_size)

    def __getitem__(self, key):
        if type(key) is torch.Tensor:
            return Rows(self, key)
        return dict.__getitem__(self, key)


class Rows:
    """Rows ``index`` of a 1-D batch's state, each key's rows taken when it is asked for: what ``tensordict[index]``
    holds."""

    __slots__ = ("state", "index", "batch_size", "device")
    batch_dims = 1

    def __init__(self, state: Batch, index: torch.Tensor):
        self.state, self.index = state, index
        self.batch_size, self.device = torch.Size([len(index)]), state.device

    def get(self, key: NestedKey, default=_MISSING):
        value = self.state.get(key, None)
        if value is None:
            return self.state.get(key) if default is _MISSING else default  # the state's KeyError, naming its keys
        return value[self.index]


@dataclass
class LEBTLoop:
    """The parts of a fusable rollout: the plant, its schedules (in the order their inverse passes run), its
    measurements (in their order) and the policy's module ``forward`` methods (in its order)."""

    plant: LEBTEnv
    schedules: list[ExogenousSchedule]
    measurements: list[Transform]
    modules: list[Callable]
    leaves = Batch
    """The state's type (what the chain's modules take for a tensordict)."""

    def advance(self, state: Batch, flags: bool) -> None:
        """The plant's step and the measurements on ``state``, in place (the LEBT's step computes its reward and
        done flags whatever ``flags`` says)."""
        state.update(
            self.plant.advance(
                state[keys.ACTION],
                state[keys.PLANT_STEP],
                state[INITIAL_SETTING_KEY],
                state[OVERRIDE_KEY],
                state[SHIFT_KEY],
                state[INIT_KEY],
            )
        )
        for measurement in self.measurements:
            measurement._step(state, state)


def fusable(env: EnvBase, policy, policies: Sequence[type] = ()) -> LEBTLoop:
    """The parts of ``env`` and ``policy`` the fused loop runs, or :class:`~esdrl.fused.scalar.NotFusable` naming
    the first part it does not: ``env`` a ``TransformedEnv`` around :class:`~esdrl.plants.lebt.env.LEBTEnv` of
    more than one env with only :data:`SCHEDULES` (on the plant's step counter), :data:`MEASUREMENTS` and
    ``TensorDictPrimer`` transforms; ``policy`` an instance of one of ``policies`` (a study's baseline whose
    ``forward`` only gets and sets keys) or a :class:`~esdrl.control.HybridPolicy` of an optional actor
    (:func:`actor_steps`), a supervisor of :data:`~esdrl.fused.scalar.SUPERVISORS` or ``Predictive`` (alone or in
    a bank), any ``FeasibleScaling``, bounded ES and the mixer, where every prediction is the plant's own."""
    if not isinstance(env, TransformedEnv) or type(env.base_env) is not LEBTEnv:
        raise NotFusable(
            f"fused rollout: env {type(env).__name__} is not fusable; allowed: a TransformedEnv around LEBTEnv"
        )
    plant = env.base_env
    if plant.batch_size.numel() < 2:
        raise NotFusable(
            "fused rollout: a batch of 1 env is not fusable (the tensordict path's ES takes its lean update there); "
            "allowed: 2 or more envs"
        )
    transforms = list(env.transform.transforms) if isinstance(env.transform, Compose) else [env.transform]
    schedules, measurements = [], []
    for transform in transforms:
        if type(transform) in SCHEDULES and transform.step_key == keys.PLANT_STEP:
            schedules.append(transform)
        elif type(transform) in MEASUREMENTS:
            measurements.append(transform)
        elif type(transform) is not TensorDictPrimer:
            raise NotFusable(
                f"fused rollout: transform {type(transform).__name__} is not fusable; allowed: "
                f"{[t.__name__ for t in SCHEDULES]} (on the plant's step counter), "
                f"{[t.__name__ for t in MEASUREMENTS]} and TensorDictPrimer"
            )
    if type(policy) in tuple(policies):
        modules = [policy.forward]
    elif type(policy) is HybridPolicy:
        modules = chain_steps(policy, plant)
    else:
        raise NotFusable(
            f"fused rollout: policy {type(policy).__name__} is not fusable; allowed: a HybridPolicy "
            f"(esdrl.control.hybrid){''.join(f', {p.__name__}' for p in policies)}"
        )
    return LEBTLoop(plant, schedules[::-1], measurements, modules)


def chain_steps(policy: HybridPolicy, plant: LEBTEnv) -> list[Callable]:
    """The ``forward`` calls of ``policy``'s chain in its order (the actor's as :func:`actor_steps`), or
    :class:`~esdrl.fused.scalar.NotFusable` naming a module the fused loop does not run."""
    modules = list(policy.module)
    actor = [policy.actor] if policy.actor is not None else []
    if modules[: len(actor) + 1] != [*actor, policy.supervisor] or modules[-2:] != [policy.es, modules[-1]]:
        raise NotFusable("fused rollout: the chain's order is not fusable; allowed: actor, supervisor, …, ES, mixer")
    adjust = modules[len(actor) + 1 : -2]
    own = plant.predict
    for module in adjust:
        if type(module) is not FeasibleScaling or module.predictor not in (None, own):
            raise NotFusable(
                f"fused rollout: module {type(module).__name__} of the chain is not fusable; allowed: FeasibleScaling "
                "between the supervisor and ES, predicting with the plant's own predict or not at all"
            )
    supervisor = policy.supervisor
    for member in list(supervisor.supervisors) if type(supervisor) is SupervisorBank else [supervisor]:
        if not (type(member) in SUPERVISORS or (type(member) is Predictive and member.predictor == own)):
            raise NotFusable(
                f"fused rollout: supervisor {type(member).__name__} is not fusable; allowed: "
                f"{[s.__name__ for s in SUPERVISORS]} and Predictive (on the plant's own predict), alone or in a "
                "SupervisorBank"
            )
    if type(policy.es) is not BoundedES or type(modules[-1]) is not Mixer:
        raise NotFusable(
            f"fused rollout: {type(policy.es).__name__} → {type(modules[-1]).__name__} is not fusable; allowed: "
            "BoundedES, then Mixer"
        )
    head = [] if policy.actor is None else actor_steps(policy.actor)
    return head + [m.forward for m in modules[len(actor) :]]


def actor_steps(actor: TensorDictModuleBase) -> list[Callable]:
    """The actor's modules as calls on the state, in its order: a ``GroupedActor``'s ``forward``; a
    ``TensorDictSequential``'s modules one after another (the shipped actor's: ``lebt_actor.policy_actor``); a
    ``TensorDictModule``'s call of its module on its in-keys, positional and without a method
    (:func:`_module_call`; ``_kwargs``, tensordict's private record of keyword inputs, is None there); TorchRL's
    ``TanhModule``'s ``forward`` without its dispatch wrapper (which builds a TensorDict from anything else).
    Anything else is :class:`~esdrl.fused.scalar.NotFusable`."""
    if type(actor) is GroupedActor:
        return [actor.forward]
    if type(actor) is TensorDictSequential:
        return [step for module in actor.module for step in actor_steps(module)]
    if type(actor) is TensorDictModule and actor.method is None and not actor.method_kwargs and actor._kwargs is None:
        return [partial(_module_call, actor)]
    if type(actor) is TanhModule:
        return [partial(_TANH, actor)]
    raise NotFusable(
        f"fused rollout: actor module {type(actor).__name__} is not fusable; allowed: GroupedActor, "
        "TensorDictSequential, TensorDictModule (positional in-keys) and TanhModule"
    )


def _module_call(module: TensorDictModule, state: Batch) -> None:
    """``module``'s wrapped module called on its in-keys, its outputs set to its out-keys (what
    ``TensorDictModule.forward`` does for a module called with positional inputs)."""
    out = module.module(*(state.get(key) for key in module.in_keys))
    for key, value in zip(module.out_keys, out if isinstance(out, tuple) else (out,), strict=True):
        state.set(key, value)


@torch.no_grad()
def fused_closed_loop(
    env: EnvBase,
    policy: TensorDictModuleBase,
    steps: int,
    record: Sequence[NestedKey],
    progress: bool = True,
    desc: str = "rollout",
    from_reset: Sequence[NestedKey] = (),
    policies: Sequence[type] = (),
) -> dict[NestedKey, torch.Tensor]:
    """:func:`~esdrl.harness.evaluation.run_closed_loop` of the LEBT and its controller, fused: ``steps`` control
    steps without auto-reset (exploration off), the ``record`` keys stacked to ``(*batch, steps, ...)`` (those also
    in ``from_reset`` with their reset value first: ``steps + 1``). The same numbers, bit for bit. ``policies``:
    further policy classes to run by their ``forward`` (:func:`fusable`).

    Raises :class:`~esdrl.fused.scalar.NotFusable` (before the reset, so the env's generator is untouched) for an
    env or policy that :func:`fusable` does not recognise."""
    return drive(env, fusable(env, policy, policies), steps, record, progress, desc, from_reset)


def closed_loop(
    env: EnvBase,
    policy: TensorDictModuleBase,
    steps: int,
    record: Sequence[NestedKey],
    progress: bool = True,
    desc: str = "rollout",
    from_reset: Sequence[NestedKey] = (),
    policies: Sequence[type] = (),
) -> dict[NestedKey, torch.Tensor]:
    """:func:`fused_closed_loop` where the env and policy are fusable, else
    :func:`~esdrl.harness.evaluation.run_closed_loop` (same arguments, same result)."""
    make_loop = partial(fusable, env, policy, policies)
    return fused_or_tensordict(make_loop, env, policy, steps, record, progress, desc, from_reset)
