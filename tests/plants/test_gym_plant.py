"""plant=gym: a registered Gymnasium env through TorchRL's GymEnv keeps the plant contract, its objective is the
reward, and a bad env id is one line naming it."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from esdrl import keys
from esdrl.plants.contract import resume_state_holder
from esdrl.plants.gym_plant import GymPlant, GymPlantError


def test_specs_and_contract():
    env = GymPlant("Pendulum-v1", batch_size=3, seed=0)
    check_env_specs(env)
    td = env.reset()
    assert td.get(keys.OBJECTIVE).shape == (3, 1) and td.get(keys.STATUS).dtype == torch.int64
    out = env.step(td.set(keys.ACTION, env.action_spec.zero()))["next"]
    assert torch.equal(out.get(keys.OBJECTIVE), out.get(keys.REWARD))  # the objective is the reward
    assert (out.get(keys.STATUS) == 0).all()
    again = env.reset(out.clone().set("_reset", torch.tensor([[False], [True], [False]])))
    assert torch.equal(again[keys.OBSERVATION][0], out[keys.OBSERVATION][0])
    assert resume_state_holder(env) == "plant_state"


def test_same_seed_same_numbers_and_resume():
    zero = lambda td: td.set(keys.ACTION, torch.zeros(2, 1))  # noqa: E731
    a, b = GymPlant("Pendulum-v1", batch_size=2, seed=4), GymPlant("Pendulum-v1", batch_size=2, seed=4)
    assert torch.equal(a.rollout(5, zero)[keys.OBSERVATION], b.rollout(5, zero)[keys.OBSERVATION])
    td = a.reset().set(keys.ACTION, torch.ones(2, 1))
    state = a.plant_state()
    first = a.step(td.clone())["next", keys.OBSERVATION]
    a.load_plant_state(state)
    assert torch.equal(a.step(td.clone())["next", keys.OBSERVATION], first)


def test_unknown_env_is_one_line():
    with pytest.raises(GymPlantError, match="plant.env_name='Pendulum-v9' is invalid.*Pendulum-v1"):
        GymPlant("Pendulum-v9")


def test_the_trainers_view_of_the_plant_saves_and_restores_its_state():
    from esdrl.harness.build import with_transforms
    from esdrl.training.collection import plant_of

    env = with_transforms(GymPlant("Pendulum-v1", batch_size=2, seed=3))
    plant = plant_of(env)  # what the collection checkpoints: the batch of Gymnasium envs under the transforms
    td = env.reset().set(keys.ACTION, torch.ones(2, 1))
    state = plant.plant_state()
    first = env.step(td.clone())["next", keys.OBSERVATION]
    plant.load_plant_state(state)
    assert torch.equal(env.step(td.clone())["next", keys.OBSERVATION], first)
