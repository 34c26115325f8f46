"""AWAC: advantage-weighted actor-critic (Nair et al., 2020), as a TorchRL LossModule."""

from __future__ import annotations

from typing import Literal

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import ProbabilisticTensorDictSequential, TensorDictModule, dispatch
from tensordict.utils import NestedKey
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives.common import LossModule
from torchrl.objectives.utils import _vmap_func, distance_loss

from torchrl_esr.objectives.baseline_utils import ActorCriticKeys, TDValueEstimatorMixin, check_probabilistic_actor


class AWACLoss(TDValueEstimatorMixin, LossModule):
    r"""AWAC loss: advantage-weighted regression actor, SAC-style twin-Q critic without entropy.

    Follows CORL's ``awac.py`` (the implementation behind the AntMaze numbers docs/method.md quotes)::

        A(s, a)      = min_k Q_k(s, a) - min_k Q_k(s, a_pi),   a_pi ~ pi(.|s)   (no gradient)
        w(s, a)      = min(exp(A / lambda), max_weight)
        loss_actor   = mean[ -w * log pi(a | s) ]
        y            = r + gamma * (1 - terminated) * min_k Qbar_k(s', a'),   a' ~ pi(.|s')
        loss_qvalue  = sum_k mean[ (Q_k(s, a) - y)^2 ]

    The weight clamp (``max_weight``, default 100, CORL's ``exp_adv_max`` and the value
    TorchRL's ``IQLLoss`` uses) keeps one large advantage from dominating the batch: with
    lambda = 0.1 an advantage of 0.5 already gives exp(5) ~ 148.

    Args:
        actor_network: a ``ProbabilisticActor`` (e.g. ``TanhNormal``).
        qvalue_network: a ``ValueOperator`` over (observation, action), or a list of
            ``num_qvalue_nets`` of them (independent initialisations).

    Keyword Args:
        num_qvalue_nets: critics in the ensemble (2 = twin Q).
        awac_lambda: temperature lambda of the advantage weights (AWAC / CORL: 0.1 for AntMaze).
        max_weight: upper clamp of the weights.
        loss_function: ``"l2"`` (CORL), ``"l1"`` or ``"smooth_l1"``.
        reduction: ``"mean"`` | ``"sum"`` | ``"none"`` (per-sample entries, output batch size the
            input's, as TorchRL's ``SACLoss``).
        delay_qvalue: keep target critics (default ``True``); ``False`` bootstraps from the critics.
        deactivate_vmap: loop instead of ``torch.vmap`` over the ensemble.
        use_prioritized_weights: weight per-sample losses by ``priority_weight`` when present.

    Targets (``target_qvalue_network_params``) are updated from outside by ``SoftUpdate``.
    ``forward`` returns ``loss_actor``, ``loss_qvalue`` and the detached diagnostics
    ``awr_weight`` (mean weight) and ``advantage`` (mean advantage); with ``reduction="none"``
    every entry is per sample and the output has the input's batch size.
    """

    _AcceptedKeys = ActorCriticKeys

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys

    actor_network: TensorDictModule
    actor_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    qvalue_network: TensorDictModule
    qvalue_network_params: TensorDictParams
    target_qvalue_network_params: TensorDictParams

    def __init__(
        self,
        actor_network: ProbabilisticTensorDictSequential,
        qvalue_network: TensorDictModule | list[TensorDictModule],
        *,
        num_qvalue_nets: int = 2,
        awac_lambda: float = 0.1,
        max_weight: float = 100.0,
        loss_function: str = "l2",
        reduction: str = "mean",
        delay_qvalue: bool = True,
        deactivate_vmap: bool = False,
        use_prioritized_weights: bool | Literal["auto"] = "auto",
    ) -> None:
        if awac_lambda <= 0:
            raise ValueError(f"awac_lambda must be > 0 (it divides the advantage), got {awac_lambda}.")
        if max_weight <= 0:
            raise ValueError(f"max_weight must be > 0, got {max_weight}.")
        super().__init__()
        check_probabilistic_actor(actor_network)
        self.use_prioritized_weights = use_prioritized_weights
        self.deactivate_vmap = deactivate_vmap
        self.awac_lambda = awac_lambda
        self.max_weight = max_weight
        self.loss_function = loss_function
        self.reduction = reduction
        self.num_qvalue_nets = num_qvalue_nets
        self.convert_to_functional(actor_network, "actor_network", create_target_params=False)
        self.delay_qvalue = delay_qvalue
        self.convert_to_functional(qvalue_network, "qvalue_network", num_qvalue_nets, create_target_params=delay_qvalue)
        self._make_vmap()

    out_keys = ["loss_actor", "loss_qvalue", "awr_weight", "advantage"]

    def _make_vmap(self) -> None:
        self._vmap_qvalue_networkN0 = _vmap_func(
            self.qvalue_network, (None, 0), randomness=self.vmap_randomness, pseudo_vmap=self.deactivate_vmap
        )

    @property
    def in_keys(self) -> list[NestedKey]:
        keys = [
            self.tensor_keys.action,
            ("next", self.tensor_keys.reward),
            ("next", self.tensor_keys.done),
            ("next", self.tensor_keys.terminated),
            *self.actor_network.in_keys,
            *[("next", key) for key in self.actor_network.in_keys],
            *self.qvalue_network.in_keys,
        ]
        return list(dict.fromkeys(keys))

    def _q_values(self, tensordict: TensorDictBase, action: torch.Tensor, params: TensorDictBase) -> torch.Tensor:
        td_q = tensordict.select(*self.qvalue_network.in_keys, strict=False)
        td_q.set(self.tensor_keys.action, action)
        return self._vmap_qvalue_networkN0(td_q, params).get(self.tensor_keys.state_action_value).squeeze(-1)

    def _sample_action(self, tensordict: TensorDictBase) -> torch.Tensor:
        with (
            set_exploration_type(ExplorationType.RANDOM),
            self.actor_network_params.to_module(self.actor_network, preserve_module_state=False),
        ):
            return self.actor_network.get_dist(tensordict).sample()

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """Advantage-weighted regression onto the dataset actions."""
        action = tensordict.get(self.tensor_keys.action)
        with torch.no_grad():
            params = self.qvalue_network_params.detach()
            q = self._q_values(tensordict, action, params).min(0).values  # [batch]
            v = self._q_values(tensordict, self._sample_action(tensordict), params).min(0).values  # [batch]
            advantage = q - v
            weight = torch.exp(advantage / self.awac_lambda).clamp_max(self.max_weight)  # [batch]
        with self.actor_network_params.to_module(self.actor_network, preserve_module_state=False):
            log_prob = self.actor_network.get_dist(tensordict).log_prob(action)  # [batch]
        loss = self._reduce_loss(
            -weight * log_prob, tensordict=tensordict, weights=self._maybe_get_priority_weight(tensordict)
        )
        if self.reduction == "none":
            return loss, {"awr_weight": weight, "advantage": advantage}  # [batch] each
        return loss, {"awr_weight": weight.mean(), "advantage": advantage.mean()}

    def qvalue_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """Twin-Q TD regression onto the min of the target critics at a' ~ pi(.|s')."""
        with torch.no_grad():
            td = tensordict.clone(False)
            next_td = td.get("next")
            next_action = self._sample_action(next_td)
            next_value = self._q_values(next_td, next_action, self.target_qvalue_network_params).min(0).values
            td.set(("next", self.tensor_keys.value), next_value.unsqueeze(-1))
            target = self.value_estimator.value_estimate(td).squeeze(-1)  # [batch]
        pred = self._q_values(
            tensordict, tensordict.get(self.tensor_keys.action), self.qvalue_network_params
        )  # [num_qvalue_nets, batch]
        loss = distance_loss(pred, target.expand_as(pred), loss_function=self.loss_function).sum(0)  # [batch]
        loss = self._reduce_loss(loss, tensordict=tensordict, weights=self._maybe_get_priority_weight(tensordict))
        return loss, {}

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Return ``loss_actor``, ``loss_qvalue`` and detached diagnostics."""
        loss_qvalue, _ = self.qvalue_loss(tensordict)
        loss_actor, metadata = self.actor_loss(tensordict)
        batch_size = tensordict.batch_size if self.reduction == "none" else []
        return TensorDict({"loss_actor": loss_actor, "loss_qvalue": loss_qvalue, **metadata}, batch_size=batch_size)
