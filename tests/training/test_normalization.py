import pytest
import torch

from esdrl.training.normalization import RunningObsNorm


def test_running_statistics_match_the_whole_data_whatever_the_batching():
    data = torch.randn(1000, 3, dtype=torch.float64) * torch.tensor([1.0, 5.0, 0.001]) + torch.tensor([2.0, -1.0, 7.0])
    norm = RunningObsNorm(3, clip=100.0)
    for chunk in torch.split(data, [1, 99, 400, 500]):
        norm.update(chunk)
    assert torch.allclose(norm.mean, data.mean(0), atol=1e-12)
    assert torch.allclose(norm.scale.double(), data.std(0, unbiased=False).clamp_min(1e-2), rtol=1e-6)
    assert norm.scale[2] == pytest.approx(1e-2)  # a near-constant dimension is floored at eps


def test_output_is_clipped_and_identity_before_any_data():
    norm = RunningObsNorm(2, clip=5.0)
    assert torch.equal(norm(torch.tensor([[1.0, -2.0]])), torch.tensor([[1.0, -2.0]]))
    norm.update(torch.tensor([[0.0, 0.0], [2.0, 2.0]]))
    assert torch.equal(norm(torch.tensor([[1e6, -1e6]])), torch.tensor([[5.0, -5.0]]))


def test_non_finite_rows_are_not_folded_in():
    norm = RunningObsNorm(2)
    norm.update(torch.tensor([[1.0, 1.0], [float("nan"), 0.0], [3.0, 3.0]]))
    assert norm.count == 2 and torch.allclose(norm.loc, torch.tensor([2.0, 2.0]))


def test_state_dict_round_trip_gives_the_same_map():
    norm = RunningObsNorm(4)
    norm.update(torch.randn(50, 4))
    other = RunningObsNorm(4)
    other.load_state_dict(norm.state_dict())
    x = torch.randn(7, 4)
    assert torch.equal(norm(x), other(x))


@pytest.mark.parametrize(
    "field,kwargs", [("dim", {"dim": 0}), ("clip", {"dim": 2, "clip": 0.0}), ("eps", {"dim": 2, "eps": -1.0})]
)
def test_bad_arguments_name_the_field(field, kwargs):
    with pytest.raises(ValueError, match=f"{field}="):
        RunningObsNorm(**kwargs)
