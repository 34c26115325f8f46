"""The SAC-family actor: a tanh-squashed Gaussian policy as a TorchRL ``ProbabilisticActor``."""

from __future__ import annotations

from collections.abc import Sequence

from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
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
