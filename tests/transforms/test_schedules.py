import pytest
import torch

from esdrl.transforms.schedules import PiecewiseLinear


def test_paper_amplitude_breakpoints():
    a = PiecewiseLinear([100, 500], [0.25, 0.75])
    t = torch.tensor([0, 99, 100, 300, 500, 501, 600])
    assert torch.allclose(a(t), torch.tensor([0, 0, 0.25, 0.5, 0.75, 0, 0], dtype=torch.float64))


def test_paper_drift_breakpoints():
    d = PiecewiseLinear([100, 200, 300, 400], [0, 0.15, 0.15, 0])
    t = torch.tensor([0, 100, 150, 200, 250, 300, 350, 400, 450])
    expected = torch.tensor([0, 0, 0.075, 0.15, 0.15, 0.15, 0.075, 0, 0], dtype=torch.float64)
    assert torch.allclose(d(t), expected)


def test_single_knot_and_before_after():
    s = PiecewiseLinear([5], [2.0], before=-1.0, after=3.0)
    assert s(torch.tensor([4, 5, 6])).tolist() == [-1.0, 2.0, 3.0]


@pytest.mark.parametrize("steps, values", [([2, 1], [0, 0]), ([1, 2], [0]), ([], [])])
def test_bad_knots_raise(steps, values):
    with pytest.raises(ValueError, match="sched"):
        PiecewiseLinear(steps, values, name="sched")
