import functools
import os

import pytest
import torch
from tensordict.nn import TensorDictModule

from esdrl.plants.scalar import ScalarTVEnv
from esdrl.training.pipeline import PipelinedCollector

ENV_FN = functools.partial(ScalarTVEnv, batch_size=2, seed=0, max_steps=15)


def constant_policy() -> TensorDictModule:
    """a = bias, whatever the state: a batch's actions tell which weights collected it."""
    net = torch.nn.Linear(1, 1)
    with torch.no_grad():
        net.weight.zero_()
        net.bias.zero_()
    return TensorDictModule(net, in_keys=["observation"], out_keys=["action"])


def test_each_batch_is_collected_by_the_weights_held_when_the_previous_one_was_taken():
    policy = constant_policy()
    collector = PipelinedCollector(ENV_FN, policy, frames_per_batch=10, total_frames=50, seed=0)
    used = []
    try:
        for k, data in enumerate(collector):
            assert data.numel() == 10
            actions = data["action"].unique()
            assert actions.numel() == 1
            used.append(round(float(actions), 4))
            with torch.no_grad():
                policy.module.bias.fill_(0.1 * (k + 1))  # "training" on batch k
    finally:
        collector.shutdown()
    assert used == [0.0, 0.0, 0.1, 0.2, 0.3]  # batch k ≥ 1: the weights after training on batch k − 2


def test_random_frames_come_first():
    collector = PipelinedCollector(
        ENV_FN, constant_policy(), frames_per_batch=10, total_frames=20, init_random_frames=10, seed=0
    )
    try:
        first, second = list(collector)
    finally:
        collector.shutdown()
    assert first["action"].unique().numel() > 1
    assert second["action"].unique().tolist() == [0.0]


def broken_env():
    raise RuntimeError("no such plant")


def dying_env():
    os._exit(3)


@pytest.mark.parametrize(
    "env_fn, reported",
    [
        (broken_env, "no such plant"),  # an exception: re-raised with the worker's traceback
        (dying_env, "worker died \\(exit code 3\\)"),  # gone without a word: its exit code
    ],
)
def test_a_failing_worker_is_reported(env_fn, reported):
    collector = PipelinedCollector(env_fn, constant_policy(), frames_per_batch=10, total_frames=10)
    with pytest.raises(RuntimeError, match=reported):
        next(iter(collector))
    collector.shutdown()


def test_shutdown_after_the_worker_was_killed_mid_batch_is_quiet():
    collector = PipelinedCollector(ENV_FN, constant_policy(), frames_per_batch=10, total_frames=30, seed=0)
    next(iter(collector))  # the next batch is now in flight
    collector._process.kill()
    collector.shutdown()
    assert collector._process is None


def test_a_checkpoint_holds_the_batch_collected_ahead():
    collector = PipelinedCollector(ENV_FN, constant_policy(), frames_per_batch=10, total_frames=30, seed=0)
    try:
        batches = iter(collector)
        next(batches)
        state = collector.state_dict()
        resumed = PipelinedCollector(ENV_FN, constant_policy(), frames_per_batch=10, total_frames=20, seed=5)
        try:
            resumed.load_state_dict(state)
            assert [d["observation"].sum().item() for d in resumed] == [d["observation"].sum().item() for d in batches]
        finally:
            resumed.shutdown()
    finally:
        collector.shutdown()
