import math

import pytest
import torch
from tensordict import TensorDict

from esdrl import keys
from esdrl.transforms.magnet import OVERRIDE_KEY, MagnetPerturbation


def written(transform, steps):
    td = TensorDict(
        {keys.PLANT_STEP: torch.tensor(steps).reshape(-1, 1), OVERRIDE_KEY: torch.zeros(len(steps), 22)}, [len(steps)]
    )
    return transform._inv_call(td)[OVERRIDE_KEY]


def test_values_at_paper_breakpoints():
    p = MagnetPerturbation()
    t = torch.tensor([0, 99, 100, 125, 300, 500, 501])
    steps = (t - 1).tolist()  # the step with counter n makes the setting Q(n + 1)
    out = written(p, steps)
    amp = torch.tensor([0, 0, 0.25, 0.28125, 0.5, 0.75, 0], dtype=torch.float64)
    nu = math.pi / 50
    assert torch.allclose(out[:, 0].double(), 1.21 + amp * torch.sin(nu * t.double()), atol=1e-6)
    assert torch.allclose(out[:, 9].double(), 3.5 + amp * torch.sin(nu * t.double()), atol=1e-6)
    others = [i for i in range(22) if i not in (0, 9)]
    assert torch.isnan(out[:, others]).all()  # the controller keeps the other 20
    # period 100 steps: peak at t = 125 (sin = 1)
    assert out[3, 0].item() == pytest.approx(1.21 + 0.28125, abs=1e-6)


def test_reset_writes_the_initial_setting():
    p = MagnetPerturbation()
    td = TensorDict({keys.PLANT_STEP: torch.zeros(2, 1, dtype=torch.long), OVERRIDE_KEY: torch.zeros(2, 22)}, [2])
    out = p._reset(td.clone(), td)[OVERRIDE_KEY]
    assert out[:, 0].tolist() == pytest.approx([1.21, 1.21]) and out[:, 9].tolist() == pytest.approx([3.5, 3.5])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"magnets": [0, 22], "setpoints": [1, 2]}, "magnets"),
        ({"magnets": [0], "setpoints": [1, 2]}, "setpoints"),
        ({"amplitude_steps": [500, 100]}, "amplitude"),
    ],
)
def test_bad_config_raises(kwargs, field):
    with pytest.raises(ValueError, match=field):
        MagnetPerturbation(**kwargs)
