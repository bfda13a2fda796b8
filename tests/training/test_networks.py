import pytest
import torch
from torch import nn

from esdrl.training.networks import FlatMLP, NetworkConfig


def net(**kw) -> FlatMLP:
    torch.manual_seed(0)
    return FlatMLP([torch.Size([5]), torch.Size([2])], 3, NetworkConfig(width=64, depth=2, **kw))


def test_paper_network_has_layer_norm_and_plain_one_has_none():
    layers = lambda m: [type(x) for x in m.body]
    assert layers(net()) == [nn.Linear, nn.LayerNorm, nn.ReLU] * 2 + [nn.Linear]
    assert layers(net(layer_norm=False)) == [nn.Linear, nn.ReLU] * 2 + [nn.Linear]


def test_bfloat16_hidden_layers_keep_float32_weights_and_output_and_stay_close():
    x, a = torch.randn(128, 5), torch.randn(128, 2)
    reference = net()(x, a)
    bf16 = net(hidden_dtype="bfloat16")
    out = bf16(x, a)
    assert out.dtype == torch.float32
    assert all(p.dtype == torch.float32 for p in bf16.parameters())
    error = (out - reference).abs().max() / reference.abs().max()
    assert 0 < error < 0.05  # bfloat16 rounding (8-bit mantissa) in the hidden layers, not a different net
    out.sum().backward()
    assert all(p.grad is not None and p.grad.dtype == torch.float32 for p in bf16.parameters())


@pytest.mark.parametrize("field,value", [("width", 0), ("depth", 0), ("hidden_dtype", "float16")])
def test_bad_network_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        NetworkConfig(**{field: value})
