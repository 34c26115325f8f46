"""Critic, value and deterministic-actor networks of the baselines, sized by the ``network:`` section.

Widths: actors use ``network.actor_cells``; critics, value functions and the Off2On
density-ratio network use ``network.critic_cells`` (each scale sets it to the width of one
ESR successor-feature member, so a baseline critic is as wide as one psi_k).
"""

from __future__ import annotations

from collections.abc import Sequence

from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import MLP, AdditiveGaussianModule, TanhModule, ValueOperator

from torchrl_esr.modules.activations import FloatMaskReLU


def _mlp(in_features: int, cells: Sequence[int], *, layer_norm: bool = False, out_features: int = 1) -> MLP:
    cells = list(cells)
    norm = {"norm_class": nn.LayerNorm, "norm_kwargs": [{"normalized_shape": c} for c in cells]} if layer_norm else {}
    return MLP(
        in_features=in_features, out_features=out_features, num_cells=cells, activation_class=FloatMaskReLU, **norm
    )


def make_critics(
    obs_dim: int,
    action_dim: int,
    cells: Sequence[int],
    num: int,
    *,
    layer_norm: bool = False,
    out_key: str = "state_action_value",
) -> list[ValueOperator]:
    """``num`` independently initialised Q(s, a) ValueOperators over concat(observation, action).

    ``layer_norm``: LayerNorm after every hidden Linear (RLPD's critics).
    """
    return [
        ValueOperator(
            _mlp(obs_dim + action_dim, cells, layer_norm=layer_norm),
            in_keys=["observation", "action"],
            out_keys=[out_key],
        )
        for _ in range(num)
    ]


def make_value(obs_dim: int, cells: Sequence[int]) -> ValueOperator:
    """V(s) writing ``state_value`` (IQL's value network)."""
    return ValueOperator(_mlp(obs_dim, cells), in_keys=["observation"])


def make_density_ratio(obs_dim: int, action_dim: int, cells: Sequence[int]) -> TensorDictSequential:
    """w(s, a) = softplus(MLP(s, a)) > 0 writing ``density_ratio`` (Off2On's balanced replay)."""
    return TensorDictSequential(
        ValueOperator(_mlp(obs_dim + action_dim, cells), in_keys=["observation", "action"], out_keys=["density_logit"]),
        TensorDictModule(nn.Softplus(), in_keys=["density_logit"], out_keys=["density_ratio"]),
    )


def make_deterministic_actor(obs_dim: int, action_spec: Bounded, cells: Sequence[int]) -> TensorDictSequential:
    """a = tanh(MLP(s)) squashed into the bounds of ``action_spec`` (TD3+BC's actor)."""
    action_dim = action_spec.shape[-1]
    return TensorDictSequential(
        TensorDictModule(_mlp(obs_dim, cells, out_features=action_dim), in_keys=["observation"], out_keys=["param"]),
        TanhModule(in_keys=["param"], out_keys=["action"], spec=action_spec),
    )


def with_gaussian_noise(actor: TensorDictSequential, action_spec: Bounded, std: float) -> TensorDictSequential:
    """``actor`` plus N(0, std^2) action noise when exploring (clipped to the bounds; off in evaluation)."""
    noise = AdditiveGaussianModule(spec=action_spec, sigma_init=1.0, sigma_end=1.0, std=std, action_key="action")
    return TensorDictSequential(actor, noise)
