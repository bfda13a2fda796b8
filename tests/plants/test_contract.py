"""Every plant keeps the contract of esdrl.plants.contract: batch, keys, objective and status on reset and step,
partial reset, and a resume hook."""

import pytest
import torch

from esdrl import keys
from esdrl.plants.contract import resume_state_holder


def scalar():
    from esdrl.plants.scalar import ScalarTVEnv

    return ScalarTVEnv(batch_size=3, seed=0)


def lebt():
    from esdrl.plants.lebt.env import LEBTEnv

    return LEBTEnv(batch_size=3, seed=0)


def fetch():
    from esdrl.plants.fetch.env import FetchPushEnv

    return FetchPushEnv(num_envs=3, seed=0)


@pytest.mark.parametrize("make,holder", [(scalar, "rng"), (lebt, "plant_state"), (fetch, "plant_state")])
def test_plant_keeps_the_contract(make, holder):
    env = make()
    try:
        assert tuple(env.batch_size) == (3,)
        td = env.reset()
        for key in (keys.OBSERVATION, keys.OBJECTIVE, keys.STATUS):
            assert td.get(key).shape[0] == 3, key
        assert td.get(keys.STATUS).dtype == torch.int64
        action = env.action_spec.zero()
        out = env.step(td.set(keys.ACTION, action))["next"]
        for key in (keys.OBSERVATION, keys.REWARD, keys.OBJECTIVE, keys.STATUS, "done", "terminated", "truncated"):
            assert out.get(key).shape[0] == 3, key
        assert torch.isfinite(out.get(keys.OBJECTIVE)).all()
        # partial reset: only env 1 restarts
        mask = torch.tensor([[False], [True], [False]])
        again = env.reset(out.clone().set("_reset", mask))
        assert again.get(keys.OBSERVATION).shape[0] == 3
        assert resume_state_holder(env) == holder
    finally:
        env.close()
