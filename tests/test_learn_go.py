"""GO module variants: activation gradients, relative pair features, config defaults."""

import math

import pytest
import torch

from grnfactory.errors import ModelError
from grnfactory.learn.layers import GOEdgeRegressor, relative_pair_features
from grnfactory.learn.models import ModelConfig
from grnfactory.learn.train import _masked_mse, _masked_soft_bce, go_loss


def _grad_at_negative_output(output: str) -> torch.Tensor:
    torch.manual_seed(0)
    go = GOEdgeRegressor(7, 16, 5, output=output).train()
    last = go.mlp[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.fill_(-1.0)  # every output starts below 0
    x = torch.rand(8, 7)
    out = go.pairs(x, x.flip(0))
    ((out - 0.5) ** 2).sum().backward()
    return last.bias.grad


def test_plain_hardtanh_has_no_gradient_below_zero_but_the_fixes_do():
    assert torch.all(_grad_at_negative_output("hardtanh") == 0)  # dead: can never learn a positive ratio
    assert torch.all(_grad_at_negative_output("hardtanh_st") < 0)
    assert torch.all(_grad_at_negative_output("sigmoid") < 0)
    go = GOEdgeRegressor(7, 16, 5, output="hardtanh_st").eval()
    x = torch.rand(4, 7)
    assert float(go.pairs(x, x).min()) >= 0 and float(go.pairs(x, x).max()) <= 1


def test_relative_pair_features_are_in_the_target_frame():
    t = torch.tensor([[0.1, 0.2, 0.3, 1.0, 2.0, 0.5, math.pi / 2]])
    s = torch.tensor([[0.05, 0.06, 0.07, 1.0, 3.0, 0.7, math.pi]])
    f = relative_pair_features(t, s)[0]
    assert f.shape == (16,)
    assert torch.allclose(f[:6], t[0, :6])
    assert torch.allclose(f[6:8], torch.tensor([0.0, 1.0]), atol=1e-6)  # cos, sin of the target yaw
    assert torch.allclose(f[8:11], s[0, :3])
    # the source is 1 m along world +y = the target's +x axis (yaw π/2): Δx' = 1, Δy' = 0, Δz = 0.2
    assert torch.allclose(f[11:14], torch.tensor([1.0, 0.0, 0.2]), atol=1e-6)
    assert torch.allclose(f[14:16], torch.tensor([0.0, 1.0]), atol=1e-6)  # relative yaw π/2
    assert GOEdgeRegressor(7, 16, 5, features="relative").mlp[0].in_features == 16


def test_go_config_and_losses():
    assert ModelConfig().go_features == "raw" and ModelConfig().go_output == "hardtanh_st"  # older checkpoints
    with pytest.raises(ModelError, match="unknown GO features"):
        ModelConfig(go_features="polar")
    with pytest.raises(ModelError, match="unknown GO output"):
        ModelConfig(go_output="relu")
    assert go_loss("sigmoid") is _masked_soft_bce and go_loss("hardtanh_st") is _masked_mse
    p, y, m = torch.tensor([[0.2, 0.9]]), torch.tensor([[0.2, 0.0]]), torch.tensor([[1.0, 0.0]])
    assert float(_masked_soft_bce(p, y, m)) == pytest.approx(-(0.2 * math.log(0.2) + 0.8 * math.log(0.8)), rel=1e-5)
