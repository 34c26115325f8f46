"""The SAC-family actor: a tanh-squashed Gaussian policy as a TorchRL ``ProbabilisticActor``."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from tensordict.nn import (
    NormalParamExtractor,
    ProbabilisticTensorDictSequential,
    TensorDictModule,
    TensorDictModuleBase,
    TensorDictSequential,
)
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import TensorSpec
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal
from torchrl.modules.distributions.utils import safetanh_noeps

from torchrl_esr.modules.activations import FloatMaskReLU


def make_actor(
    observation_dim: int,
    action_spec: TensorSpec,
    num_cells: Sequence[int] = (256, 256),
    *,
    observation_key: str = "observation",
    scale_lb: float = 1e-4,
    activation: type[nn.Module] = FloatMaskReLU,
) -> ProbabilisticActor:
    """Tanh-normal actor reading ``observation_key`` and writing ``action`` (+ its log-prob).

    The MLP (hidden ``activation``: ReLU by default) outputs ``2 * |A|`` numbers split into ``loc`` and
    a softplus-positive ``scale``; the distribution is squashed into the bounds of ``action_spec``.
    """
    action_dim = action_spec.shape[-1]
    net = nn.Sequential(
        MLP(
            in_features=observation_dim,
            out_features=2 * action_dim,
            num_cells=list(num_cells),
            activation_class=activation,
        ),
        NormalParamExtractor(scale_mapping="biased_softplus_1.0", scale_lb=scale_lb),
    )
    params = TensorDictModule(net, in_keys=[observation_key], out_keys=["loc", "scale"])
    return ProbabilisticActor(
        module=TensorDictSequential(params),
        spec=action_spec,
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high},
        return_log_prob=True,
    )


class TanhNormalDeterministicAction(nn.Module):
    """``loc -> action``: what ``TanhNormal(loc, scale, low, high).deterministic_sample`` returns.

    The transforms are taken from a ``TanhNormal`` with the same bounds (a safe tanh, then the
    affine map onto ``[low, high]`` where the bounds are not ``[-1, 1]``) and applied to ``loc``
    exactly as ``deterministic_sample`` applies them to the root distribution's mean, so the
    numbers are the same bit for bit; ``scale`` is never read and nothing is scored.
    """

    def __init__(self, low: torch.Tensor | float = -1.0, high: torch.Tensor | float = 1.0):
        super().__init__()
        low, high = torch.as_tensor(low), torch.as_tensor(high)
        loc, scale = torch.zeros(low.shape, device=low.device), torch.ones(low.shape, device=low.device)
        self.transforms = TanhNormal(loc, scale, low=low, high=high).transforms

    def forward(self, loc: torch.Tensor) -> torch.Tensor:
        for transform in self.transforms:
            loc = transform(loc)
        return loc  # [*B, A]


def _tanh_normal_parts(policy: TensorDictModuleBase):
    """``(parameter modules, sampler)`` of a tanh-normal ``ProbabilisticActor`` on ``loc``/``scale``, else ``None``."""
    if not isinstance(policy, ProbabilisticTensorDictSequential):
        return None
    *param_modules, sampler = policy.module
    if (
        sampler.distribution_class is not TanhNormal
        or set(sampler.distribution_kwargs) - {"low", "high"}
        or list(sampler.in_keys) != ["loc", "scale"]
        or getattr(sampler, "safe", False)
    ):
        return None
    return param_modules, sampler


def tanh_normal_network(policy: TensorDictModuleBase) -> tuple[nn.Module, NestedKey] | None:
    """``(net, key)`` where ``net(tensordict[key])`` gives ``policy``'s ``(loc, scale)``, for plain-tensor sampling.

    Found for :func:`make_actor`'s actor and any tanh-normal ``ProbabilisticActor`` on ``[-1, 1]`` actions
    whose ``loc`` and ``scale`` come from one module on one input; ``None`` for any other policy (a loss
    then samples through TorchRL's distribution). Sample with :func:`tanh_normal_rsample`.
    """
    parts = _tanh_normal_parts(policy)
    if parts is None:
        return None
    param_modules, sampler = parts
    bounds = sampler.distribution_kwargs
    if any(torch.as_tensor(bounds.get(k, v)).ne(v).any() for k, v in (("low", -1.0), ("high", 1.0))):
        return None
    module = param_modules[0] if len(param_modules) == 1 else None
    while isinstance(module, TensorDictSequential) and len(module.module) == 1:
        module = module.module[0]
    if (
        not isinstance(module, TensorDictModule)
        or len(module.in_keys) != 1
        or list(module.out_keys) != ["loc", "scale"]
    ):
        return None
    return module.module, module.in_keys[0]


def tanh_normal_rsample(
    loc: torch.Tensor, scale: torch.Tensor, noise: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """A reparameterised tanh-normal draw on ``[-1, 1]`` and its log-probability, from standard normal ``noise``.

    The same numbers as TorchRL's ``TanhNormal(loc, scale).rsample_and_log_prob()`` when ``noise`` is the
    draw its base ``Normal`` makes (``torch.randn_like(loc)`` from the same generator state): the same
    safe tanh, the Normal's log-density and the tanh's log-Jacobian, term by term. ``[*B, A] -> [*B, A], [*B]``.
    """
    preimage = loc + noise * scale  # [*B, A]
    log_density = -((preimage - loc) ** 2) / (2 * scale**2) - scale.log() - math.log(math.sqrt(2 * math.pi))
    log_jacobian = 2.0 * (math.log(2.0) - preimage - F.softplus(-2.0 * preimage))  # of tanh, as TanhTransform's
    return safetanh_noeps(preimage), log_density.sum(-1) - log_jacobian.sum(-1)


def deterministic_policy(policy: TensorDictModuleBase) -> TensorDictModuleBase:
    """``policy``'s action under ``ExplorationType.DETERMINISTIC``, cheaper per call where possible.

    For a tanh-normal ``ProbabilisticActor`` (:func:`make_actor`'s, every SAC-family learner's),
    a ``TensorDictSequential`` of its own parameter module (shared, so it follows training) and
    :class:`TanhNormalDeterministicAction`: TorchRL's path also builds the distribution and scores
    the action, which in an evaluation rollout costs several times the network itself
    (``benchmarks/env_speed.py``). Any other policy is returned as it is.
    """
    parts = _tanh_normal_parts(policy)
    if parts is None:
        return policy
    param_modules, sampler = parts
    action = TensorDictModule(
        TanhNormalDeterministicAction(**sampler.distribution_kwargs), in_keys=["loc"], out_keys=sampler.out_keys[:1]
    )
    return TensorDictSequential(*param_modules, action)
