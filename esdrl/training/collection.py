"""One interface for the trainer's two ways of collecting batches (``TrainConfig.collection``).

``"sync"`` steps the env in this process between updates (:class:`SyncCollector`, around TorchRL's ``Collector``);
``"pipelined"`` steps it in a worker process one batch ahead (:class:`~esdrl.training.pipeline.PipelinedCollector`).
Both are a :class:`Collection`: they yield ``[*env batch, time]`` batches, and ``state_dict`` / ``load_state_dict``
carry what the next batch depends on besides the policy and this process's RNGs, so that a resumed run is fed the
batches of the uninterrupted one. Each names its ``mode``, which the trainer writes into its checkpoints: the two
states differ, and a checkpoint resumes only under the mode that wrote it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Protocol

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.collectors import Collector
from torchrl.envs import EnvBase

from esdrl.errors import ConfigError
from esdrl.hparams import COLLECTIONS


class Collection(Protocol):
    """What the trainer collects through."""

    mode: str  # one of COLLECTIONS

    def __iter__(self) -> Iterator[TensorDictBase]: ...

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...

    def shutdown(self) -> None: ...


def plant_of(env: EnvBase) -> EnvBase:
    """The plant under an env's transforms."""
    return getattr(env, "base_env", env)


class SyncCollector:
    """TorchRL's ``Collector`` over ``env`` driven by ``policy``, in this process (the policy's transforms are the
    caller's: ``auto_register_policy_transforms=False``).

    Its state: the collector's in-flight tensordict and the plant's state outside it — ``plant_state()`` where the
    plant has one (e.g. FetchPush's MuJoCo state), else the state of its own generator ``rng`` (if it has one).

    It counts ``total_frames`` itself (TorchRL's collector runs unbounded): TorchRL closes the env as its count is
    reached, before the last batch reaches the trainer, so the checkpoint written after that batch would hold a
    closed plant's state (a Gymnasium batch restarts fresh envs, with no physical state). The env stays open
    until :meth:`shutdown`."""

    mode = "sync"

    def __init__(
        self,
        env: EnvBase,
        policy: TensorDictModuleBase,
        *,
        frames_per_batch: int,
        total_frames: int,
        init_random_frames: int = 0,
    ):
        self.env = env
        self.total_frames = int(total_frames)
        self.collector = Collector(
            env,
            policy,
            auto_register_policy_transforms=False,
            frames_per_batch=frames_per_batch,
            total_frames=-1,
            init_random_frames=init_random_frames,
        )

    def __iter__(self) -> Iterator[TensorDictBase]:
        collected = 0
        for data in self.collector:
            collected += data.numel()
            yield data
            if 0 <= self.total_frames <= collected:  # -1: unbounded, as TorchRL's
                return

    def state_dict(self) -> dict:
        plant = plant_of(self.env)
        if hasattr(plant, "plant_state"):
            outside = plant.plant_state()
        else:
            outside = plant.rng.get_state() if getattr(plant, "rng", None) is not None else None
        return {"carrier": self.collector._carrier.clone(), "plant": outside}  # carrier: in flight (torchrl 0.14)

    def load_state_dict(self, state: dict) -> None:
        self.collector._carrier.update(state["carrier"])
        plant = plant_of(self.env)
        if state["plant"] is None:
            return
        if hasattr(plant, "load_plant_state"):
            plant.load_plant_state(state["plant"])
        else:
            plant.rng.set_state(state["plant"])

    def shutdown(self) -> None:
        self.collector.shutdown()


def check_env(mode: str, env: EnvBase | Callable[[], EnvBase], where: str) -> None:
    """``mode="sync"`` collects from an env; ``"pipelined"`` needs a picklable callable that builds it (in the worker
    process). Raises ``ValueError`` (prefixed by ``where``) naming the mode otherwise."""
    if mode not in COLLECTIONS:
        raise ConfigError(owner=where, field="collection", value=mode, allowed=f"{COLLECTIONS}")
    pipelined = mode == "pipelined"
    if pipelined == isinstance(env, EnvBase):
        wanted = "a picklable callable that builds the env (in the worker process)" if pipelined else "an env"
        raise ValueError(f"{where}: collection={mode!r} needs env to be {wanted}; got {env!r}")


def written_mode(state: dict) -> str:
    """The collection mode that wrote checkpoint ``state``: its ``"collection"`` entry; a checkpoint written before
    the trainer stored it is told by its collector state's layout (the pipelined one holds the batch ``ahead``)."""
    return state.get("collection") or ("pipelined" if "ahead" in state["collector"] else "sync")
