"""The SAC-family actor: a tanh-squashed Gaussian policy as a TorchRL ``ProbabilisticActor``."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import (
    NormalParamExtractor,
    ProbabilisticTensorDictSequential,
    TensorDictModule,
    TensorDictModuleBase,
    TensorDictSequential,
)
from torch import nn
from torchrl.data import TensorSpec
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal


def make_actor(
    observation_dim: int,
    action_spec: TensorSpec,
    num_cells: Sequence[int] = (256, 256),
    *,
    observation_key: str = "observation",
    scale_lb: float = 1e-4,
) -> ProbabilisticActor:
    """Tanh-normal actor reading ``observation_key`` and writing ``action`` (+ its log-prob).

    The MLP outputs ``2 * |A|`` numbers split into ``loc`` and a softplus-positive ``scale``;
    the distribution is squashed into the bounds of ``action_spec``.
    """
    action_dim = action_spec.shape[-1]
    net = nn.Sequential(
        MLP(
            in_features=observation_dim,
            out_features=2 * action_dim,
            num_cells=list(num_cells),
            activation_class=nn.ReLU,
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
        self.transforms = TanhNormal(torch.zeros(low.shape), torch.ones(low.shape), low=low, high=high).transforms

    def forward(self, loc: torch.Tensor) -> torch.Tensor:
        for transform in self.transforms:
            loc = transform(loc)
        return loc  # [*B, A]


def deterministic_policy(policy: TensorDictModuleBase) -> TensorDictModuleBase:
    """``policy``'s action under ``ExplorationType.DETERMINISTIC``, cheaper per call where possible.

    For a tanh-normal ``ProbabilisticActor`` (:func:`make_actor`'s, every SAC-family learner's),
    a ``TensorDictSequential`` of its own parameter module (shared, so it follows training) and
    :class:`TanhNormalDeterministicAction`: TorchRL's path also builds the distribution and scores
    the action, which in an evaluation rollout costs several times the network itself
    (``benchmarks/env_speed.py``). Any other policy is returned as it is.
    """
    if not isinstance(policy, ProbabilisticTensorDictSequential):
        return policy
    *param_modules, sampler = policy.module
    bounds = sampler.distribution_kwargs
    if (
        sampler.distribution_class is not TanhNormal
        or set(bounds) - {"low", "high"}
        or list(sampler.in_keys) != ["loc", "scale"]
        or getattr(sampler, "safe", False)
    ):
        return policy
    action = TensorDictModule(TanhNormalDeterministicAction(**bounds), in_keys=["loc"], out_keys=sampler.out_keys[:1])
    return TensorDictSequential(*param_modules, action)
