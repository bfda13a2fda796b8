"""The DDPG training loop: TorchRL ``Collector`` → replay buffer → updates, with atomic checkpoints and resume.

A checkpoint holds everything the next batch depends on — actor, critic, targets, optimisers, exploration
noise, the replay buffer (contents and write position), every RNG, the counters, and the collector's
in-flight tensordict, and the plant's state outside it (its ``rng``; ``plant_state()``, e.g. FetchPush's MuJoCo
state) — so a killed run resumed with ``resume=True`` continues exactly as if uninterrupted.

``TrainConfig.collection``: ``"sync"`` steps the env between updates in this process
(:class:`~esdrl.training.collection.SyncCollector`, TorchRL's ``Collector``); ``"pipelined"`` steps it in a worker
process one batch ahead (:class:`~esdrl.training.pipeline.PipelinedCollector`), so simulation and updates run on two
cores at once. Both are a :class:`~esdrl.training.collection.Collection`, deterministic for a given seed; the
checkpoint holds the collection's state and its mode.

This module runs the loop; :func:`esdrl.training.run.train_agent` assembles it from configs.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Protocol

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import TensorDictReplayBuffer
from torchrl.envs import EnvBase
from torchrl.record.loggers.csv import CSVExperiment

from esdrl import keys
from esdrl.errors import ConfigError
from esdrl.hparams import TrainConfig
from esdrl.progress import tqdm
from esdrl.rng import rng_state, set_rng_state
from esdrl.training import buffer_state, checkpoint, resume_guard
from esdrl.training.collection import Collection, SyncCollector, check_env, written_mode
from esdrl.training.ddpg import DDPGAgent
from esdrl.training.pipeline import PipelinedCollector

log = logging.getLogger(__name__)

CHECKPOINT_NAME = "last.pt"


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C during training, after the trainer wrote a checkpoint at the end of the batch it was in: a run
    resumed from ``checkpoint`` (``resume=true``) continues exactly from ``frames``."""

    def __init__(self, checkpoint_path: Path, frames: int):
        super().__init__(f"interrupted at {frames} frames; checkpoint {checkpoint_path}")
        self.checkpoint_path, self.frames = checkpoint_path, frames


@contextmanager
def deferred_interrupt(flag: dict):
    """While inside, the first Ctrl-C (SIGINT) only sets ``flag["interrupted"]`` — the loop checkpoints at the end of
    its batch and raises :class:`TrainingInterrupted` — and a second one interrupts at once. Outside the main
    thread (where no handler can be installed) Ctrl-C keeps Python's behaviour."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        if flag.get("interrupted"):
            raise KeyboardInterrupt
        flag["interrupted"] = True
        log.warning("Ctrl-C: finishing this batch and writing a checkpoint (Ctrl-C again to stop at once)")

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class TrainerHook(Protocol):
    """Something that watches training batch by batch and whose state must survive a resume (e.g. a curriculum).

    ``on_batch(trainer, data)`` runs after each collected batch is stored and its updates are done (``data`` is the
    collector's ``[*env batch, time]`` tensordict, ``trainer.frames`` already counts it); it may set
    ``trainer.stop_requested = True`` to end the run after this batch. ``state_dict()`` goes into every checkpoint
    under ``hooks[name]``, and ``load_state_dict`` gets it back on resume.
    """

    name: str

    def on_batch(self, trainer: DDPGTrainer, data: TensorDictBase) -> None: ...

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...


def rewind_csv_curves(logger, frames: int) -> None:
    """Drop the rows past ``frames`` from a TorchRL ``CSVLogger``'s curves: a killed run logged them after its last
    checkpoint, and the run resumed from that checkpoint logs those steps again (the logger appends)."""
    experiment = getattr(logger, "experiment", None)
    if not isinstance(experiment, CSVExperiment):
        return
    for path in sorted((Path(experiment.log_dir) / "scalars").glob("*.csv")):
        if str(path) in experiment.files:  # already appended to by this logger: nothing stale in it
            continue
        rows = path.read_text().splitlines()
        kept = [row for row in rows if int(float(row.split(",", 1)[0])) <= frames]
        if len(kept) < len(rows):
            checkpoint.write_text_atomic(path, "".join(f"{row}\n" for row in kept))


def valid_transitions(data: TensorDictBase) -> torch.Tensor:
    """Mask of transitions whose observation, next observation and reward are all finite.

    A failed simulation must never poison the replay buffer; plants already report failures as finite
    penalties, and this is the last line of defence.
    """
    flat = data.reshape(-1)
    ok = torch.ones(flat.shape[0], dtype=torch.bool)
    for key in (keys.OBSERVATION, ("next", keys.OBSERVATION), ("next", keys.REWARD)):
        value = flat.get(key)
        ok &= torch.isfinite(value.reshape(flat.shape[0], -1)).all(dim=-1)
    return ok


class DDPGTrainer:
    """Trains ``agent`` on ``env`` into ``run_dir`` (checkpoints in ``run_dir/checkpoints``); the buffer keeps
    ``store_keys`` of each transition (all keys if ``None``).

    ``env``: the env; for ``collection="pipelined"`` a picklable callable that builds it (in the worker process)."""

    def __init__(
        self,
        env: EnvBase | Callable[[], EnvBase],
        agent: DDPGAgent,
        buffer: TensorDictReplayBuffer,
        config: TrainConfig,
        run_dir: str | Path,
        logger=None,
        store_keys: Sequence[NestedKey] | None = None,
        hooks: Sequence[TrainerHook] = (),
        demonstrations: TensorDictBase | None = None,
        run_config=None,
        label: str = "DDPG",
    ):
        check_env(config.collection, env, "DDPGTrainer")
        self.env = env
        self.agent, self.buffer, self.config = agent, buffer, config
        self.store_keys = None if store_keys is None else tuple(store_keys)
        self.run_dir = Path(run_dir)
        self.checkpoint_path = self.run_dir / "checkpoints" / CHECKPOINT_NAME
        self.logger = logger
        self.hooks = tuple(hooks)
        names = [hook.name for hook in self.hooks]
        if len(set(names)) != len(names):
            raise ConfigError(owner="DDPGTrainer", field="hooks", value=names, allowed="hooks with distinct names")
        self.stop_requested = False
        self.demonstrations = demonstrations
        self.label = label
        self.run_config = None if run_config is None else resume_guard.config_snapshot(run_config)
        self.demo_frames = 0
        self.frames = 0
        self.dropped = 0
        self.wall_time = 0.0
        self.history: list[dict] = []

    # --- checkpoints ----------------------------------------------------------------------------------------
    def _state(self, collector: Collection) -> dict:
        return {
            "agent": self.agent.state_dict(),
            "buffer": buffer_state.compact(self.buffer.state_dict(), int(self.buffer._storage.max_size)),
            "rng": rng_state(),
            "collection": collector.mode,
            "collector": collector.state_dict(),
            "frames": self.frames,
            "dropped": self.dropped,
            "demo_frames": self.demo_frames,
            "wall_time": self.wall_time,
            "history": self.history,
            "hooks": {hook.name: hook.state_dict() for hook in self.hooks},
            "config": self.run_config,
        }

    def save(self, collector: Collection) -> Path:
        path = checkpoint.save_atomic(self._state(collector), self.checkpoint_path)
        log.info("%s: checkpoint at %d frames written to %s", self.label, self.frames, path)
        return path

    def _restore(self, state: dict, collector: Collection) -> None:
        self.agent.load_state_dict(state["agent"])
        self.buffer.load_state_dict(buffer_state.expand(state["buffer"]))
        set_rng_state(state["rng"])
        collector.load_state_dict(state["collector"])
        self._restore_counters(state)
        self._restore_hooks(state)

    def _restore_hooks(self, state: dict) -> None:
        saved = state.get("hooks", {})
        missing = [hook.name for hook in self.hooks if hook.name not in saved]
        if missing:
            raise ValueError(
                f"DDPGTrainer: cannot resume {self.checkpoint_path}: it holds no state for hooks "
                f"{missing}; allowed: resume with the hooks that wrote it ({sorted(saved)})"
            )
        for hook in self.hooks:
            hook.load_state_dict(saved[hook.name])

    def _restore_counters(self, state: dict) -> None:
        self.frames, self.dropped = int(state["frames"]), int(state["dropped"])
        self.demo_frames = int(state.get("demo_frames", 0))
        self.wall_time, self.history = float(state["wall_time"]), list(state["history"])

    def _check_collection(self, state: dict) -> None:
        """A checkpoint resumes only under the collection that wrote it (their collector states differ)."""
        written_by = written_mode(state)
        if written_by != self.config.collection:
            raise ValueError(
                f"DDPGTrainer: cannot resume {self.checkpoint_path} with collection={self.config.collection!r}: it "
                f"was written with collection={written_by!r}; allowed: resume with train.collection={written_by}"
            )

    # --- loop -----------------------------------------------------------------------------------------------
    def train(self, resume: bool = False) -> dict:
        """Run until ``total_frames``; with ``resume`` continue from the last checkpoint, which must exist and (with
        ``run_config``) have been written under the same settings but for :data:`resume_guard.RESUME_MAY_CHANGE`."""
        cfg = self.config
        saved = checkpoint.load(checkpoint.require_checkpoint(self.checkpoint_path)) if resume else None
        if saved:
            self._check_collection(saved)
            if self.run_config is not None:
                resume_guard.check_resume_config(saved.get("config"), self.run_config, self.checkpoint_path)
        done_frames = int(saved["frames"]) if saved else 0
        remaining = cfg.total_frames - done_frames
        if remaining <= 0:
            self.agent.load_state_dict(saved["agent"])
            self._restore_counters(saved)
            self._restore_hooks(saved)
            return self.summary()
        collector = self._collector(remaining, max(0, cfg.init_random_frames - done_frames))
        updates = cfg.updates_per_batch if cfg.updates_per_batch is not None else cfg.frames_per_batch
        bar = tqdm(total=cfg.total_frames, initial=done_frames, disable=not cfg.progress, desc=self.label, unit="step")
        try:
            if saved:
                self._restore(saved, collector)
                rewind_csv_curves(self.logger, self.frames)
                log.info("resumed from %s at %d frames", self.checkpoint_path, self.frames)
            elif self.demonstrations is not None:
                self._store_demonstrations()
            next_checkpoint = self._next_checkpoint()
            saved_at = self.frames if saved else None
            start = time.perf_counter()  # wall time counts collection and updates alike
            interrupt = {}
            with deferred_interrupt(interrupt):
                saved_at = self._loop(collector, updates, next_checkpoint, saved_at, start, bar, interrupt)
            if saved_at != self.frames:
                self.save(collector)
        finally:
            bar.close()
            collector.shutdown()
        return self.summary()

    def _loop(self, collector, updates: int, next_checkpoint, saved_at, start: float, bar, interrupt: dict):
        """Batches until the collector is done, a hook asks to stop, or Ctrl-C (``interrupt``): store, update, log,
        checkpoint on schedule. Returns the frame count of the last checkpoint written."""
        cfg = self.config
        for data in collector:
            self._store(data)
            losses = (
                [self.agent.update(self.buffer.sample()) for _ in range(updates)]
                if (self.frames + data.numel() > cfg.init_random_frames and len(self.buffer) > 0)
                else []
            )
            self.frames += data.numel()
            now = time.perf_counter()
            self.wall_time, start = self.wall_time + now - start, now
            self._log(data, losses)
            for hook in self.hooks:
                hook.on_batch(self, data)
            bar.update(data.numel())
            stop = self.stop_requested or interrupt.get("interrupted", False)
            if stop or (next_checkpoint is not None and self.frames >= next_checkpoint):
                self.save(collector)
                saved_at, next_checkpoint = self.frames, self._next_checkpoint()
            if interrupt.get("interrupted"):
                raise TrainingInterrupted(self.checkpoint_path, self.frames)
            if self.stop_requested:
                log.info("stopped at %d frames: a hook asked to", self.frames)
                break
        return saved_at

    def _collector(self, frames: int, random_frames: int) -> Collection:
        kwargs = {
            "frames_per_batch": self.config.frames_per_batch,
            "total_frames": frames,
            "init_random_frames": random_frames,
        }
        if self.config.collection == "pipelined":
            # the worker's generators descend from this run's seed; a resume restores them from the checkpoint
            return PipelinedCollector(self.env, self.agent.exploration_policy, seed=torch.initial_seed() + 1, **kwargs)
        return SyncCollector(self.env, self.agent.exploration_policy, **kwargs)

    def _next_checkpoint(self) -> int | None:
        every = self.config.checkpoint_every
        return None if every == 0 else (self.frames // every + 1) * every

    def _store_demonstrations(self) -> None:
        """Put the demonstration episodes (``[episodes, time]``, as a collector's batch) into the buffer before the
        first batch; they count as ``demo_frames``, not as training frames, and a resume finds them in the buffer."""
        start = time.perf_counter()
        self._store(self.demonstrations.clone())
        self.demo_frames = int(self.demonstrations.numel())
        self.wall_time += time.perf_counter() - start
        log.info("stored %d demonstration transitions", self.demo_frames)

    def _store(self, data: TensorDictBase) -> None:
        segment_end = data.get(("next", "done")).clone()
        segment_end[..., -1, :] = True  # the collector's batch is [*env batch, time]
        data.set(keys.SEGMENT_END, segment_end)
        flat = data.reshape(-1)
        if self.store_keys is not None:
            flat = flat.select(*self.store_keys, strict=False)
        ok = valid_transitions(flat)
        self.dropped += int((~ok).sum())
        if bool(ok.any()):
            kept = flat[ok] if not bool(ok.all()) else flat
            self.buffer.extend(kept)
            if self.agent.obs_norm is not None:
                self.agent.obs_norm.update(kept.get(keys.OBSERVATION))

    def _log(self, data: TensorDictBase, losses: list[dict]) -> None:
        row = {
            "frames": self.frames,
            "reward": float(data.get(("next", keys.REWARD)).float().mean()),
            "dropped": self.dropped,
        }
        if losses:
            row["loss_value"] = sum(x["loss_value"] for x in losses) / len(losses)
            row["loss_actor"] = sum(x["loss_actor"] for x in losses) / len(losses)
        self.history.append(row)
        if self.logger is not None:
            for name, value in row.items():
                if name != "frames":
                    self.logger.log_scalar(f"train_{name}", value, step=self.frames)

    def summary(self) -> dict:
        last = self.history[-10:]
        mean_reward = sum(r["reward"] for r in last) / max(len(last), 1)
        return {
            "frames": self.frames,
            "updates": self.agent.updates,
            "recent_reward": mean_reward,
            "dropped": self.dropped,
            "demo_frames": self.demo_frames,
        }
