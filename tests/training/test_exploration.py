import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from esdrl import keys
from esdrl.training.exploration import UniformActionMixing

SPEC = Bounded(torch.tensor([-1.0, 0.0]), torch.tensor([1.0, 10.0]), shape=(2,))


def mixed(eps, n=4000):
    torch.manual_seed(0)
    td = TensorDict({keys.ACTION: torch.full((n, 2), 0.5)}, [n])
    return UniformActionMixing(SPEC, eps)(td)[keys.ACTION]


def test_a_fraction_eps_of_envs_gets_a_uniform_action_inside_the_box():
    action = mixed(0.3)
    replaced = (action != 0.5).any(-1)
    assert replaced.double().mean().item() == pytest.approx(0.3, abs=0.03)
    assert (action[:, 0] >= -1).all() and (action[:, 0] <= 1).all()
    assert (action[:, 1] >= 0).all() and (action[:, 1] <= 10).all()
    assert action[replaced, 1].mean().item() == pytest.approx(5.0, abs=0.3)  # uniform over [0, 10]


def test_eps_zero_and_one():
    assert torch.equal(mixed(0.0), torch.full((4000, 2), 0.5))
    assert (mixed(1.0) != 0.5).all()


def test_eps_out_of_range_is_rejected():
    with pytest.raises(ValueError, match="eps=1.5"):
        UniformActionMixing(SPEC, 1.5)
