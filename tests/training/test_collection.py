"""The sync collection's state carries what its next batch depends on, and checkpoints name their mode."""

import functools

import pytest
import torch
from tensordict.nn import TensorDictModule

from esdrl.plants.scalar import ScalarTVEnv
from esdrl.training.collection import SyncCollector, check_env, written_mode


def policy():
    return TensorDictModule(lambda obs: torch.tanh(3 * obs), in_keys=["observation"], out_keys=["action"])


def batches(collector, n):
    out = []
    for data in collector:
        out.append(data["next", "observation"].clone())
        if len(out) == n:
            return out


def test_a_collector_loaded_with_the_state_yields_the_batches_the_first_would_have():
    first = SyncCollector(ScalarTVEnv(batch_size=2, seed=0, max_steps=7), policy(), frames_per_batch=6, total_frames=-1)
    batches(first, 2)
    state = first.state_dict()
    expected = batches(first, 2)
    second = SyncCollector(
        ScalarTVEnv(batch_size=2, seed=99, max_steps=7), policy(), frames_per_batch=6, total_frames=-1
    )
    second.load_state_dict(state)
    got = batches(second, 2)
    first.shutdown(), second.shutdown()
    assert all(torch.equal(a, b) for a, b in zip(got, expected))
    assert SyncCollector.mode == "sync"


def test_checkpoints_name_their_mode_and_older_ones_are_told_by_their_layout():
    assert written_mode({"collection": "pipelined", "collector": {}}) == "pipelined"
    assert written_mode({"collector": {"carrier": None, "plant": None}}) == "sync"
    assert written_mode({"collector": {"ahead": None, "worker": {}}}) == "pipelined"


@pytest.mark.parametrize(
    "mode, env, message",
    [
        ("sync", functools.partial(ScalarTVEnv, batch_size=1), "collection='sync' needs env to be an env"),
        ("pipelined", ScalarTVEnv(batch_size=1), "collection='pipelined' needs env to be a picklable callable"),
        ("async", ScalarTVEnv(batch_size=1), r"collection='async' is invalid; allowed: \('sync', 'pipelined'\)"),
    ],
)
def test_the_env_must_fit_the_mode(mode, env, message):
    with pytest.raises(ValueError, match=f"^here: {message}"):
        check_env(mode, env, "here")


def test_the_plant_is_still_open_when_the_last_batch_is_yielded():
    from esdrl.harness.build import with_transforms
    from esdrl.plants.gym_plant import GymPlant

    env = with_transforms(GymPlant("Pendulum-v1", batch_size=2, seed=0))
    collector = SyncCollector(env, policy(), frames_per_batch=6, total_frames=12)
    seen = []
    for data in collector:  # TorchRL closes its env on reaching its count: a state taken now would be a fresh env's
        seen.append(data.numel())
        state = collector.state_dict()["plant"]["state"]
        assert all(s.dtype.kind == "f" and s.shape == (2,) for s in state)
    assert seen == [6, 6]
    collector.shutdown()
    unbounded = SyncCollector(ScalarTVEnv(batch_size=2, seed=0), policy(), frames_per_batch=6, total_frames=-1)
    assert len(batches(unbounded, 3)) == 3
