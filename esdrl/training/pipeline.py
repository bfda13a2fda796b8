"""Collection that overlaps learning: a worker process steps the env while the learner trains.

The worker runs a :class:`~esdrl.training.collection.SyncCollector` (TorchRL's ``Collector``) over its own env
(built by ``env_fn`` there) with its own copy of the exploration policy. The protocol is fixed, so the same seed gives
the same numbers: when the learner takes
batch k it sends the policy weights it holds at that moment and asks for batch k + 1, which the worker collects
while the learner trains on batch k. Every batch after the first is therefore collected by the policy as it
was one batch of updates earlier; off-policy DDPG does not mind that lag, and the second core is no longer idle
while the first does the updates.
"""

from __future__ import annotations

import copy
import multiprocessing as mp
import signal
import traceback
from collections.abc import Callable, Iterator

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase

from esdrl.rng import rng_state, seed_everything, set_rng_state
from esdrl.training.collection import SyncCollector

POLL_SECONDS = 5.0


def _serve(pipe, env_fn: Callable[[], EnvBase], policy: TensorDictModuleBase, collector_kwargs: dict, seed: int):
    """The worker: answers ``collect`` / ``state`` / ``load`` / ``close`` messages, one at a time, in order."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the trainer's: it checkpoints, then closes us
        torch.set_num_threads(1)
        seed_everything(seed)
        env = env_fn()
        weights = TensorDict.from_module(policy)
        collector = SyncCollector(env, policy, **collector_kwargs)
        batches = iter(collector)
        while True:
            message, payload = pipe.recv()
            if message == "collect":
                with torch.no_grad():
                    weights.update_(payload)
                pipe.send(("batch", next(batches)))
            elif message == "state":
                pipe.send(("state", {**collector.state_dict(), "rng": rng_state()}))
            elif message == "load":
                collector.load_state_dict(payload)
                set_rng_state(payload["rng"])
                pipe.send(("loaded", None))
            elif message == "close":
                collector.shutdown()
                env.close()
                pipe.send(("closed", None))
                return
    except Exception:  # the learner re-raises it with the worker's traceback
        pipe.send(("error", traceback.format_exc()))


class PipelinedCollector:
    """Yields batches of ``frames_per_batch`` frames from ``env_fn()`` driven by ``policy``, collected in a worker
    process one batch ahead of the learner (see the module docstring). The first ``init_random_frames`` frames
    are random actions, as with TorchRL's ``Collector``; ``seed`` seeds the worker's generators.

    A :class:`~esdrl.training.collection.Collection`: ``state_dict`` / ``load_state_dict`` checkpoint it (the batch
    collected ahead comes with the state, so a resumed run is fed what the uninterrupted one would have been).
    """

    mode = "pipelined"

    def __init__(
        self,
        env_fn: Callable[[], EnvBase],
        policy: TensorDictModuleBase,
        *,
        frames_per_batch: int,
        total_frames: int,
        init_random_frames: int = 0,
        seed: int = 0,
    ):
        self.policy = policy
        self.total_frames = int(total_frames)
        self._frames_per_batch = int(frames_per_batch)
        self._kwargs = {
            "frames_per_batch": self._frames_per_batch,
            "total_frames": -1,
            "init_random_frames": int(init_random_frames),
        }
        self._env_fn, self._seed = env_fn, int(seed)
        self._yielded = 0
        self._ahead: TensorDictBase | None = None  # received, not yet yielded
        self._in_flight = False
        self._pipe = self._process = None

    # --- worker ---------------------------------------------------------------------------------------------
    def _start(self) -> None:
        if self._process is not None:
            return
        context = mp.get_context("spawn")
        self._pipe, child = context.Pipe()
        worker_policy = copy.deepcopy(self.policy)
        self._process = context.Process(
            target=_serve, args=(child, self._env_fn, worker_policy, self._kwargs, self._seed), daemon=True
        )
        self._process.start()

    def _call(self, message: str, payload=None, expect: str = ""):
        self._send(message, payload)
        return self._receive(expect)

    def _send(self, message: str, payload=None) -> None:
        self._start()
        self._pipe.send((message, payload))

    def _receive(self, expect: str):
        try:
            while not self._pipe.poll(POLL_SECONDS):
                if not self._process.is_alive() and not self._pipe.poll(0):  # (a last word is read first)
                    raise EOFError
            kind, payload = self._pipe.recv()
        except (EOFError, ConnectionError):  # killed, or exited without a word (e.g. os._exit in the env)
            self._in_flight = False
            self._process.join(timeout=10)
            raise RuntimeError(f"PipelinedCollector: the worker died (exit code {self._process.exitcode})") from None
        if kind == "error":
            self._in_flight = False
            self._process.join(timeout=10)  # it has returned
            raise RuntimeError(f"PipelinedCollector: the worker failed:\n{payload}")
        if kind != expect:
            raise RuntimeError(f"PipelinedCollector: expected {expect!r} from the worker, got {kind!r}")
        return payload

    def _request(self) -> None:
        weights = TensorDict.from_module(self.policy).detach().clone()
        self._send("collect", weights)
        self._in_flight = True

    def _take(self) -> TensorDictBase:
        if self._ahead is not None:
            data, self._ahead = self._ahead, None
            return data
        if not self._in_flight:
            self._request()
        data = self._receive("batch")
        self._in_flight = False
        return data

    # --- iteration ------------------------------------------------------------------------------------------
    def __iter__(self) -> Iterator[TensorDictBase]:
        while self._yielded < self.total_frames:
            data = self._take()
            self._yielded += data.numel()
            # batch k + 1 is collected while the learner trains on batch k — after the last batch too, so that a
            # checkpoint always holds the batch ahead and a longer resumed run gets the same batches
            self._request()
            yield data

    # --- checkpoints ----------------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The batch collected ahead (received now if still in flight) and the worker's env state after it."""
        if self._in_flight:
            self._ahead = self._receive("batch")
            self._in_flight = False
        return {"ahead": self._ahead, "worker": self._call("state", expect="state")}

    def load_state_dict(self, state: dict) -> None:
        """Before the first batch: the new worker's random frames are those the batch collected ahead left."""
        if self._process is not None:
            raise RuntimeError("PipelinedCollector.load_state_dict: call it before iterating")
        self._ahead = state["ahead"]
        ahead_frames = self._ahead.numel() if self._ahead is not None else 0
        self._kwargs["init_random_frames"] = max(0, self._kwargs["init_random_frames"] - ahead_frames)
        self._call("load", state["worker"], expect="loaded")

    def shutdown(self) -> None:
        if self._process is None:
            return
        try:
            if self._process.is_alive():
                if self._in_flight:
                    self._receive("batch")
                self._call("close", expect="closed")
        except (RuntimeError, OSError):
            pass  # the worker is gone already (died or failed, see _receive); nothing to close
        finally:
            self._process.join(timeout=10)
            if self._process.is_alive():
                self._process.terminate()
            self._pipe.close()
            self._process = self._pipe = None
