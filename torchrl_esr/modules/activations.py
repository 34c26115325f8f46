"""``FloatMaskReLU``: ``nn.ReLU`` whose compiled backward keeps no boolean mask.

Why (the one place this project works around TorchInductor on a CPU): when a ReLU's output is not
needed by the backward for anything else (the actor's path through psi and the Q heads, whose
parameters are detached), AOTAutograd saves ``relu(x) <= 0`` as a ``bool`` tensor for
``threshold_backward``, and PyTorch 2.13's inductor writes that mask with ``VecMask::store(bool*)``,
which runs at about 12 ns an element on these CPUs: a fused forward kernel over a ``[6, 256, 128]``
activation took 2.3 ms against 0.06 ms without the mask, and made a compiled ESR update slower than
the eager one (``docs/speed.md``). Written as ``grad * sign(relu(x))``, the backward reads a float
that the partitioner saves or recomputes like any other, and no bool is stored.

Eager calls go to ``torch.relu`` (ATen's kernel and its ``threshold_backward``); only code that
``torch.compile`` traces takes the float-mask form. Both give the same outputs and the same
gradients: ``sign(relu(x))`` is 1 where ReLU passes the gradient and 0 where it does not.
"""

from __future__ import annotations

import torch
from torch import nn


class _ReLUFloatMask(torch.autograd.Function):
    """``relu(x)`` whose backward is ``grad * sign(relu(x))``."""

    generate_vmap_rule = True  # TorchRL's losses vmap their critics (SACLoss, CQLLoss)

    @staticmethod
    def forward(x: torch.Tensor) -> torch.Tensor:
        return torch.relu(x)

    @staticmethod
    def setup_context(ctx, inputs, output) -> None:
        ctx.save_for_backward(output)

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> torch.Tensor:
        (output,) = ctx.saved_tensors
        return grad * output.sign()


class FloatMaskReLU(nn.ReLU):
    """``nn.ReLU`` with a backward that ``torch.compile`` turns into fast CPU code (see the module docstring)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if torch.compiler.is_compiling():
            return _ReLUFloatMask.apply(x)
        return torch.relu(x)
