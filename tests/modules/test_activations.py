"""``FloatMaskReLU``: ReLU's outputs and gradients, eager and compiled."""

from __future__ import annotations

import torch
from torch import nn

from torchrl_esr.modules import FloatMaskReLU


def relu_and_gradient(activation: nn.Module, x: torch.Tensor, weights: torch.Tensor, *, compile: bool):
    x = x.clone().requires_grad_()

    def weighted_sum(x: torch.Tensor) -> torch.Tensor:
        return (activation(x) * weights).sum()

    value = (torch.compile(weighted_sum) if compile else weighted_sum)(x)
    value.backward()
    return activation(x.detach()), x.grad


def test_float_mask_relu_gives_relus_outputs_and_gradients_eager_and_compiled():
    x = torch.randn(4, 64)
    x[0, :8] = 0.0  # at 0 ReLU passes no gradient; sign(0) = 0 agrees
    weights = torch.randn(4, 64)
    expected_out, expected_grad = relu_and_gradient(nn.ReLU(), x, weights, compile=False)
    assert (expected_grad[0, :8] == 0).all()
    for compile in (False, True):
        torch._dynamo.reset()
        out, grad = relu_and_gradient(FloatMaskReLU(), x, weights, compile=compile)
        assert torch.equal(out, expected_out) and torch.equal(grad, expected_grad), compile


def test_float_mask_relu_compiles_under_vmap_as_torchrls_losses_call_critics():
    torch._dynamo.reset()
    x = torch.randn(3, 5, 8)  # [members, batch, features]

    def vmapped_sum(x: torch.Tensor) -> torch.Tensor:
        return torch.vmap(FloatMaskReLU())(x).sum()

    x_compiled, x_eager = x.clone().requires_grad_(), x.clone().requires_grad_()
    torch.compile(vmapped_sum)(x_compiled).backward()
    torch.relu(x_eager).sum().backward()
    assert torch.equal(x_compiled.grad, x_eager.grad)
