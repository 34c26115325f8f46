"""Critic, value and actor networks of the baselines, sized by an
:class:`~torchrl_esr.train.agent.AgentSpec` (its ``network`` section and the env's sizes).

Widths: actors use ``network.actor_cells``; critics, value functions and the Off2On
density-ratio network use ``network.critic_cells`` (each scale sets it to the width of one
ESR successor-feature member, so a baseline critic is as wide as one psi_k). Each is built on
``spec.device``, initialised on the CPU (:func:`~torchrl_esr.train.device.built_on`).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import MLP, AdditiveGaussianModule, TanhModule, ValueOperator

from torchrl_esr.modules import make_actor, specs_from_dims
from torchrl_esr.modules.activations import FloatMaskReLU
from torchrl_esr.train.agent import AgentSpec
from torchrl_esr.train.device import built_on


def _mlp(in_features: int, cells: Sequence[int], *, layer_norm: bool = False, out_features: int = 1) -> MLP:
    cells = list(cells)
    norm = {"norm_class": nn.LayerNorm, "norm_kwargs": [{"normalized_shape": c} for c in cells]} if layer_norm else {}
    return MLP(
        in_features=in_features, out_features=out_features, num_cells=cells, activation_class=FloatMaskReLU, **norm
    )


def action_spec_on(action_dim: int, device: torch.device) -> Bounded:
    """The ``[-1, 1]`` action spec on ``device`` (an actor's bounds live with it)."""
    return specs_from_dims(1, action_dim, device=device)[1]


def make_sac_actor(spec: AgentSpec) -> nn.Module:
    """The tanh-normal actor (:func:`~torchrl_esr.modules.make_actor`), ``network.actor_cells`` wide."""
    action_spec = action_spec_on(spec.action_dim, spec.device)
    return built_on(spec.device, lambda: make_actor(spec.obs_dim, action_spec, spec.network.actor_cells))


def make_critics(
    spec: AgentSpec, num: int, *, layer_norm: bool = False, out_key: str = "state_action_value"
) -> list[ValueOperator]:
    """``num`` independently initialised Q(s, a) ValueOperators over concat(observation, action),
    ``network.critic_cells`` wide.

    ``layer_norm``: LayerNorm after every hidden Linear (RLPD's critics).
    """
    return [
        built_on(
            spec.device,
            lambda: ValueOperator(
                _mlp(spec.obs_dim + spec.action_dim, spec.network.critic_cells, layer_norm=layer_norm),
                in_keys=["observation", "action"],
                out_keys=[out_key],
            ),
        )
        for _ in range(num)
    ]


def make_value(spec: AgentSpec) -> ValueOperator:
    """V(s) writing ``state_value`` (IQL's value network), ``network.critic_cells`` wide."""
    return built_on(
        spec.device, lambda: ValueOperator(_mlp(spec.obs_dim, spec.network.critic_cells), in_keys=["observation"])
    )


def make_density_ratio(spec: AgentSpec) -> TensorDictSequential:
    """w(s, a) = softplus(MLP(s, a)) > 0 writing ``density_ratio`` (Off2On's balanced replay),
    ``network.critic_cells`` wide."""
    return built_on(
        spec.device,
        lambda: TensorDictSequential(
            ValueOperator(
                _mlp(spec.obs_dim + spec.action_dim, spec.network.critic_cells),
                in_keys=["observation", "action"],
                out_keys=["density_logit"],
            ),
            TensorDictModule(nn.Softplus(), in_keys=["density_logit"], out_keys=["density_ratio"]),
        ),
    )


def make_deterministic_actor(obs_dim: int, action_spec: Bounded, cells: Sequence[int]) -> TensorDictSequential:
    """a = tanh(MLP(s)) squashed into the bounds of ``action_spec`` (TD3+BC's actor), on the spec's device."""
    action_dim = action_spec.shape[-1]
    return built_on(
        action_spec.device,
        lambda: TensorDictSequential(
            TensorDictModule(
                _mlp(obs_dim, cells, out_features=action_dim), in_keys=["observation"], out_keys=["param"]
            ),
            TanhModule(in_keys=["param"], out_keys=["action"], spec=action_spec),
        ),
    )


def with_gaussian_noise(actor: TensorDictSequential, action_spec: Bounded, std: float) -> TensorDictSequential:
    """``actor`` plus N(0, std^2) action noise when exploring (clipped to the bounds; off in evaluation), on
    the spec's device."""
    noise = built_on(
        action_spec.device,
        lambda: AdditiveGaussianModule(spec=action_spec, sigma_init=1.0, sigma_end=1.0, std=std, action_key="action"),
    )
    return TensorDictSequential(actor, noise)
