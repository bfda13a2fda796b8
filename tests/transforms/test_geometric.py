import pytest
import torch
from tensordict import TensorDict

from esdrl import keys
from esdrl.transforms.geometric import SHIFT_KEY, GeometricDrift


def test_q10_shift_at_paper_breakpoints():
    g = GeometricDrift()
    t = torch.tensor([0, 100, 150, 200, 250, 300, 350, 400, 500])
    td = TensorDict({keys.PLANT_STEP: (t - 1).reshape(-1, 1), SHIFT_KEY: torch.zeros(len(t), 22)}, [len(t)])
    out = g._inv_call(td)[SHIFT_KEY].double()
    expected = torch.tensor([0, 0, 0.075, 0.15, 0.15, 0.15, 0.075, 0, 0], dtype=torch.float64)
    assert torch.allclose(out[:, 9], expected, atol=1e-7)
    assert (out[:, [i for i in range(22) if i != 9]] == 0).all()


def test_bad_magnet_raises():
    with pytest.raises(ValueError, match="magnet"):
        GeometricDrift(magnet=22)
