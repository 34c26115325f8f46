"""Small pieces shared by the losses: the baselines (AWAC, Off2On, PROTO, PEX) and ESRLoss.

Nothing here is a loss on its own: a value-estimator mixin that gives a loss the
TorchRL ``make_value_estimator`` contract (TD0 by default; ESRLoss's too), and helpers that evaluate a
:class:`~torchrl.modules.ProbabilisticActor` over a stack of parameters in one
vmapped call.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from tensordict import NestedKey, TensorDictBase
from tensordict.nn import (
    ProbabilisticTensorDictSequential,
    TensorDictSequential,
)
from torch import distributions as d
from torchrl.objectives.utils import ValueEstimators, _vmap_func, dispatch_value_estimator


@dataclass
class ActorCriticKeys:
    """Tensordict keys of an actor-critic loss (AWAC, Off2On, ESRLoss's base); remap them with ``set_keys(...)``.

    Attributes:
        action: the dataset action. Defaults to ``"action"``.
        state_action_value: the critic's output. Defaults to ``"state_action_value"``.
        value: where the next-state value is written for the value estimator.
            Defaults to ``"state_value"``.
        reward, done, terminated: read under ``"next"``.
        priority_weight: importance weights of a prioritised buffer.
    """

    action: NestedKey = "action"
    state_action_value: NestedKey = "state_action_value"
    value: NestedKey = "state_value"
    reward: NestedKey = "reward"
    done: NestedKey = "done"
    terminated: NestedKey = "terminated"
    priority_weight: NestedKey = "priority_weight"


class TDValueEstimatorMixin:
    """``make_value_estimator`` for losses that bootstrap a value written under ``("next", value)``.

    The loss computes the next-state value itself, writes it to
    ``("next", tensor_keys.value)`` and calls ``self.value_estimator.value_estimate(td)``
    (as :class:`~torchrl.objectives.SACLoss` does), so the estimator needs no network; or,
    as :class:`~torchrl_esr.objectives.ESRLoss`, computes the TD(0) target itself with the
    estimator's ``gamma`` and narrows ``SUPPORTED_VALUE_ESTIMATORS`` to TD0.
    The loss class must define ``tensor_keys.value/reward/done/terminated`` and
    ``deactivate_vmap``.
    """

    default_value_estimator = ValueEstimators.TD0
    SUPPORTED_VALUE_ESTIMATORS = (ValueEstimators.TD0, ValueEstimators.TD1, ValueEstimators.TDLambda)

    def _value_estimator_keys(self) -> dict:
        return {
            "value_target": "value_target",
            "value": self.tensor_keys.value,
            "reward": self.tensor_keys.reward,
            "done": self.tensor_keys.done,
            "terminated": self.tensor_keys.terminated,
        }

    def make_value_estimator(self, value_type: ValueEstimators | None = None, **hyperparams):
        """Build the value estimator (TD0 by default; ``gamma`` is a hyperparameter, default 0.99)."""
        value_type, hp = self._prepare_value_estimator_kwargs(value_type, **hyperparams)
        if value_type is None:
            return self
        dispatch_value_estimator(
            self,
            value_type,
            supported=self.SUPPORTED_VALUE_ESTIMATORS,
            tensor_keys=self._value_estimator_keys(),
            value_network=None,
            deactivate_vmap=self.deactivate_vmap,
            **hp,
        )
        return self


def check_probabilistic_actor(actor, name: str = "actor_network") -> ProbabilisticTensorDictSequential:
    """Raise a clear error unless ``actor`` is a ProbabilisticActor-like module."""
    if not isinstance(actor, ProbabilisticTensorDictSequential):
        raise TypeError(
            f"{name} must be a torchrl ProbabilisticActor (a ProbabilisticTensorDictSequential "
            f"whose last module builds the distribution), got {type(actor).__name__}. "
            "Wrap the network with ProbabilisticActor(module, in_keys=['loc', 'scale'], "
            "distribution_class=TanhNormal)."
        )
    return actor


def actor_params_module(actor: ProbabilisticTensorDictSequential) -> TensorDictSequential:
    """The deterministic part of ``actor`` (everything before the distribution module).

    Its parameter tree is the actor's parameter tree (the distribution module holds no
    parameters), so parameters taken from the whole actor can drive it unchanged.
    """
    return TensorDictSequential(*actor.module[:-1])


def make_vmapped_dist(
    actor: ProbabilisticTensorDictSequential,
    deactivate_vmap: bool = False,
) -> Callable[[TensorDictBase, TensorDictBase], d.Distribution]:
    """Return ``f(tensordict, stacked_params) -> distribution`` with batch ``[n, *batch]``.

    The deterministic part of the actor is vmapped over the leading dim of the
    parameters (sampling inside vmap is not supported for shared inputs, so the
    distribution is built outside, from the stacked ``loc``/``scale``).
    """
    check_probabilistic_actor(actor)
    params_module = actor_params_module(actor)
    dist_module = actor.module[-1]
    vmapped = _vmap_func(params_module, (None, 0), randomness="error", pseudo_vmap=deactivate_vmap)

    def dist_fn(tensordict: TensorDictBase, params: TensorDictBase) -> d.Distribution:
        dist_params = vmapped(tensordict.select(*params_module.in_keys, strict=False), params)  # [n, *batch]
        return dist_module.get_dist(dist_params)

    return dist_fn


def dist_from_params(
    actor: ProbabilisticTensorDictSequential,
    params: TensorDictBase,
    tensordict: TensorDictBase,
) -> d.Distribution:
    """The distribution of ``actor`` under ``params`` (unstacked) at ``tensordict``."""
    with params.to_module(actor, preserve_module_state=False):
        return actor.get_dist(tensordict)


def moment_match(loc: torch.Tensor, scale: torch.Tensor, dim: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and std of the equal-weight mixture of Gaussians ``N(loc_k, scale_k^2)`` along ``dim``.

    mu = mean_k loc_k,  sigma^2 = mean_k (scale_k^2 + loc_k^2) - mu^2.
    """
    mean = loc.mean(dim)
    var = (scale.pow(2) + loc.pow(2)).mean(dim) - mean.pow(2)
    return mean, var.clamp_min(torch.finfo(var.dtype).tiny).sqrt()


__all__ = [
    "TDValueEstimatorMixin",
    "actor_params_module",
    "check_probabilistic_actor",
    "dist_from_params",
    "make_vmapped_dist",
    "moment_match",
]
