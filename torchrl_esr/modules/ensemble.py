"""Ensembles of MLPs whose members run in one batched matmul per layer.

Every parameter carries a leading member dimension ``n``: a layer's weight is
``[n, in, out]``, so the whole ensemble is one ``torch.baddbmm`` per layer instead of
``n`` separate ``F.linear`` calls. ``vectorized=False`` runs the same parameters
member by member (the loop path), which gives the same numbers and exists to check
the vectorised path and to benchmark it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase
from torch import nn

from torchrl_esr.modules.activations import FloatMaskReLU


def _own_or_given(module: nn.Module, params: TensorDictBase | None, *names: str) -> list[torch.Tensor | None]:
    """The module's own tensors, or the ones of the same names in ``params``.

    Passing parameters explicitly (targets, detached copies) is a plain function call:
    no module state is swapped, so it costs nothing and compiles without graph breaks.
    """
    if params is None:
        return [getattr(module, name) for name in names]
    return [params.get(name, None) for name in names]


class EnsembleLinear(nn.Module):
    """``n`` independent affine maps ``x_k @ W_k + b_k``.

    Args:
        num_members: ensemble size ``n``.
        in_features: input width.
        out_features: output width.
        bias: whether to add a per-member bias.

    The input is ``[m, N, in]`` with ``m`` equal to ``n`` (one input per member) or to
    1 (one input shared by all members); the output is ``[n, N, out]``. Each member is
    initialised like ``nn.Linear`` (uniform in ``+-1/sqrt(in)``), independently.
    """

    def __init__(self, num_members: int, in_features: int, out_features: int, bias: bool = True):
        super().__init__()
        self.num_members = num_members
        self.in_features = in_features
        self.out_features = out_features
        self.weight = nn.Parameter(torch.empty(num_members, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(num_members, 1, out_features)) if bias else None
        self.reset_parameters()

    def reset_parameters(self) -> None:
        bound = 1.0 / math.sqrt(self.in_features)
        nn.init.uniform_(self.weight, -bound, bound)
        if self.bias is not None:
            nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor, params: TensorDictBase | None = None) -> torch.Tensor:
        weight, bias = _own_or_given(self, params, "weight", "bias")
        x = x.expand(self.num_members, *x.shape[1:])  # [n, N, in] (a view when shared)
        if bias is None:
            return torch.bmm(x, weight)  # [n, N, out]
        return torch.baddbmm(bias, x, weight)  # [n, N, out]

    def forward_member(self, x: torch.Tensor, k: int, params: TensorDictBase | None = None) -> torch.Tensor:
        """Member ``k`` alone: ``[N, in] -> [N, out]``."""
        weight, bias = _own_or_given(self, params, "weight", "bias")
        return F.linear(x, weight[k].T, None if bias is None else bias[k, 0])

    def extra_repr(self) -> str:
        return (
            f"num_members={self.num_members}, in_features={self.in_features}, "
            f"out_features={self.out_features}, bias={self.bias is not None}"
        )


class EnsembleLayerNorm(nn.Module):
    """LayerNorm over the last dimension with a separate affine transform per member."""

    def __init__(self, num_members: int, features: int, eps: float = 1e-5):
        super().__init__()
        self.features = features
        self.eps = eps
        self.weight = nn.Parameter(torch.ones(num_members, 1, features))
        self.bias = nn.Parameter(torch.zeros(num_members, 1, features))

    def forward(self, x: torch.Tensor, params: TensorDictBase | None = None) -> torch.Tensor:
        weight, bias = _own_or_given(self, params, "weight", "bias")
        # a unit weight gives the same numbers as none, by a faster ATen kernel (about 1.5x on CPU)
        normalized = F.layer_norm(x, (self.features,), x.new_ones(self.features), eps=self.eps)
        return torch.addcmul(bias, normalized, weight)  # [n, N, features]

    def forward_member(self, x: torch.Tensor, k: int, params: TensorDictBase | None = None) -> torch.Tensor:
        weight, bias = _own_or_given(self, params, "weight", "bias")
        return F.layer_norm(x, (self.features,), weight[k, 0], bias[k, 0], self.eps)


class EnsembleMLP(nn.Module):
    """``n`` independent MLPs: Linear -> [LayerNorm] -> activation per hidden layer, then Linear.

    Args:
        num_members: ensemble size ``n``.
        in_features: input width.
        out_features: output width of every member.
        num_cells: hidden widths (``()`` makes each member a single affine map).
        layer_norm: LayerNorm after every hidden Linear (the paper's choice).
        activation: activation class (ReLU; :class:`FloatMaskReLU` compiles to faster CPU code).
        bias_out: whether the last Linear has a bias (``False`` for ``Q = psi^T w``).
        vectorized: ``True`` evaluates all members in one batched call per layer;
            ``False`` loops over members (same numbers, slower).

    Input ``[m, *batch, in]`` with ``m in {1, n}`` (1: shared input); output ``[n, *batch, out]``.
    ``forward(x, params)`` evaluates other parameters of the same structure
    (``TensorDict.from_module(mlp)``: target or detached copies) without touching the module.
    """

    def __init__(
        self,
        num_members: int,
        in_features: int,
        out_features: int,
        num_cells: Sequence[int] = (256, 256),
        *,
        layer_norm: bool = True,
        activation: type[nn.Module] = FloatMaskReLU,
        bias_out: bool = True,
        vectorized: bool = True,
    ):
        super().__init__()
        if num_members < 1:
            raise ValueError(f"An ensemble needs at least one member, got num_members={num_members}.")
        self.num_members = num_members
        self.in_features = in_features
        self.out_features = out_features
        self.vectorized = vectorized
        widths = [in_features, *num_cells]
        self.hidden = nn.ModuleList(
            EnsembleLinear(num_members, w_in, w_out) for w_in, w_out in itertools.pairwise(widths)
        )
        self.norms = nn.ModuleList(EnsembleLayerNorm(num_members, w) for w in num_cells) if layer_norm else None
        self.activation = activation()
        self.out = EnsembleLinear(num_members, widths[-1], out_features, bias=bias_out)

    def forward(self, x: torch.Tensor, params: TensorDictBase | None = None) -> torch.Tensor:
        if x.shape[0] not in (1, self.num_members):
            raise ValueError(
                f"EnsembleMLP with {self.num_members} members got an input whose leading (member) "
                f"dimension is {x.shape[0]}; expected 1 (shared input) or {self.num_members}."
            )
        batch = x.shape[1:-1]
        x = x.reshape(x.shape[0], -1, x.shape[-1])  # [m, N, in]
        y = self._forward_vectorized(x, params) if self.vectorized else self._forward_loop(x, params)
        return y.reshape(self.num_members, *batch, self.out_features)  # [n, *batch, out]

    def _forward_vectorized(self, x: torch.Tensor, params: TensorDictBase | None) -> torch.Tensor:
        for i, layer in enumerate(self.hidden):
            x = layer(x, _sub(params, "hidden", i))  # [n, N, width]
            if self.norms is not None:
                x = self.norms[i](x, _sub(params, "norms", i))
            x = self.activation(x)
        return self.out(x, _sub(params, "out"))  # [n, N, out]

    def _forward_loop(self, x: torch.Tensor, params: TensorDictBase | None) -> torch.Tensor:
        members = []
        for k in range(self.num_members):
            h = x[k if x.shape[0] > 1 else 0]  # [N, in]
            for i, layer in enumerate(self.hidden):
                h = layer.forward_member(h, k, _sub(params, "hidden", i))
                if self.norms is not None:
                    h = self.norms[i].forward_member(h, k, _sub(params, "norms", i))
                h = self.activation(h)
            members.append(self.out.forward_member(h, k, _sub(params, "out")))
        return torch.stack(members)  # [n, N, out]


def _sub(params: TensorDictBase | None, *key) -> TensorDictBase | None:
    return None if params is None else params.get(tuple(str(k) for k in key))
