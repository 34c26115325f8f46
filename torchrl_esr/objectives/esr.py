"""ESRLoss: the losses of ESR-O2O (ensemble successor representations) as a TorchRL LossModule."""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Number
from typing import Literal

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import dispatch
from tensordict.utils import NestedKey
from torch import Tensor
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor
from torchrl.modules.distributions.utils import rsample_and_log_prob
from torchrl.objectives.common import LossModule
from torchrl.objectives.utils import ValueEstimators, _cache_values, dispatch_value_estimator

from torchrl_esr.modules.features import BasicFeature, FeatureKind
from torchrl_esr.modules.successor import QHeadEnsemble, SuccessorFeatureEnsemble

TargetKind = Literal["independent", "min"]


class ESRLoss(LossModule):
    r"""The ESR-O2O losses: successor features, Q heads on them, a SAC-style actor and temperature.

    On a batch ``(s, a, r, s', terminated)`` with ``a' ~ pi(.|s')`` and ``a~ ~ pi(.|s)``:

    .. code-block:: text

        y_psi_k = phi(s, a) + gamma (1 - terminated) psi_bar_k(s', a')
        L_sr    = sum_k mean || psi_k(s, a) - y_psi_k ||^2
        y_q_k   = r + gamma (1 - terminated) (Q_bar_k(psi_bar_k(s', a')) - alpha log pi(a'|s'))
        L_q     = sum_k mean (Q_k(psi_k(s, a)) - y_q_k)^2
        L_actor = mean[alpha log pi(a~|s) - min_k Q_k(psi_k(s, a~))] + bc_coef mean ||a~ - a||^2
        L_alpha = mean[-alpha (log pi(a~|s) + target_entropy)]

    Member ``k`` bootstraps from its own target (``target="independent"``, as in MSG) or all
    heads from the minimum over target heads (``target="min"``, the vanilla-SR ablation).
    Truncation keeps bootstrapping; only ``terminated`` stops it. ``L_q`` sees psi detached
    unless ``sr_grad_from_q=True``, so psi stays a reward-agnostic representation of the
    dynamics. The actor's gradient flows through psi and Q into ``a~`` only, never into their
    parameters.

    The BC term is the squared distance between the actor's sample and the dataset action
    (TD3+BC's form); ESR_SPEC leaves its form open.

    Args:
        actor_network: a ``ProbabilisticActor`` (tanh-normal) reading the observation.
        sf_network: the successor-feature ensemble, ``n`` members (or 1 for a shared psi).
        qvalue_network: the Q heads, ``n`` of them; head ``k`` reads psi member ``k`` (or the
            shared psi).

    Keyword Args:
        feature: basic feature phi, a :class:`BasicFeature` or its kind (default ``"observation"``).
        target: ``"independent"`` (default) or ``"min"``.
        backup_entropy: subtract ``alpha log pi(a'|s')`` in the Q target (default ``True``).
        sr_grad_from_q: let ``L_q`` push gradients into psi (default ``False``).
        bc_coef: weight of the behaviour-cloning term of the actor loss (default 0).
        alpha_init: initial temperature.
        fixed_alpha: keep alpha at ``alpha_init`` (``loss_alpha`` is then 0 for gradients).
        target_entropy: ``"auto"`` (``-|A|/2``, RLPD's choice) or a number.
        action_spec: used for ``"auto"`` when the actor has no spec.
        reduction: ``"mean"`` (default), ``"sum"`` or ``"none"`` over the batch.
        deactivate_vmap: evaluate ensemble members one by one instead of in one batched
            call (same numbers; for checks and benchmarks).
        use_prioritized_weights: weigh per-sample losses by the replay buffer's
            ``priority_weight`` when present (``"auto"``) or never (``False``).

    The ensembles are vectorised by batched matmuls over stacked member parameters
    (:class:`~torchrl_esr.modules.EnsembleMLP`) rather than ``torch.vmap``: the same
    arithmetic, fewer dispatches, and it compiles without vmap's randomness rules.

    Examples:
        >>> from torchrl_esr.modules import make_esr_networks, specs_from_dims
        >>> nets = make_esr_networks(
        ...     *specs_from_dims(3, 2), num_members=4, sf_cells=(16,), head_cells=(16,), actor_cells=(16,)
        ... )
        >>> loss = ESRLoss(nets.actor, nets.successor_features, nets.qvalue, feature=nets.feature)
        >>> batch = TensorDict({"observation": torch.randn(8, 3), "action": torch.rand(8, 2) * 2 - 1,
        ...     "next": {"observation": torch.randn(8, 3), "reward": torch.randn(8, 1),
        ...              "done": torch.zeros(8, 1, dtype=torch.bool),
        ...              "terminated": torch.zeros(8, 1, dtype=torch.bool)}}, [8])
        >>> out = loss(batch)
        >>> sorted(k for k in out.keys() if k.startswith("loss_"))
        ['loss_actor', 'loss_alpha', 'loss_qvalue', 'loss_sr']
    """

    @dataclass
    class _AcceptedKeys:
        """Tensordict keys the loss reads and writes; remap them with ``set_keys``.

        Attributes:
            observation: observation (and ``("next", observation)``). Defaults to ``"observation"``.
            action: the dataset action. Defaults to ``"action"``.
            reward: reward, read under ``"next"``. Defaults to ``"reward"``.
            done: done flag, read under ``"next"``. Defaults to ``"done"``.
            terminated: termination flag, read under ``"next"``. Defaults to ``"terminated"``.
            value: next-state value handed to the value estimator. Defaults to ``"state_value"``.
            priority: where the per-sample TD error is written. Defaults to ``"td_error"``.
            priority_weight: importance weights of a prioritised buffer. Defaults to ``"priority_weight"``.
        """

        observation: NestedKey = "observation"
        action: NestedKey = "action"
        reward: NestedKey = "reward"
        done: NestedKey = "done"
        terminated: NestedKey = "terminated"
        value: NestedKey = "state_value"
        priority: NestedKey = "td_error"
        priority_weight: NestedKey = "priority_weight"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    default_value_estimator = ValueEstimators.TD0
    SUPPORTED_VALUE_ESTIMATORS = (ValueEstimators.TD0,)
    out_keys = [
        "loss_sr",
        "loss_qvalue",
        "loss_actor",
        "loss_alpha",
        "alpha",
        "entropy",
        "q_mean",
        "q_std",
        "q_target_mean",
        "sr_error",
    ]

    actor_network: ProbabilisticActor
    sf_network: SuccessorFeatureEnsemble
    qvalue_network: QHeadEnsemble
    actor_network_params: TensorDictParams
    sf_network_params: TensorDictParams
    qvalue_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    target_sf_network_params: TensorDictParams
    target_qvalue_network_params: TensorDictParams

    def __init__(
        self,
        actor_network: ProbabilisticActor,
        sf_network: SuccessorFeatureEnsemble,
        qvalue_network: QHeadEnsemble,
        *,
        feature: BasicFeature | FeatureKind = "observation",
        target: TargetKind = "independent",
        backup_entropy: bool = True,
        sr_grad_from_q: bool = False,
        bc_coef: float = 0.0,
        alpha_init: float = 1.0,
        fixed_alpha: bool = False,
        target_entropy: str | Number = "auto",
        action_spec=None,
        reduction: str = "mean",
        deactivate_vmap: bool = False,
        use_prioritized_weights: bool | Literal["auto"] = "auto",
    ):
        super().__init__()
        if target not in ("independent", "min"):
            raise ValueError(f"target must be 'independent' or 'min', got {target!r}.")
        if sf_network.num_members not in (1, qvalue_network.num_members):
            raise ValueError(
                f"The successor-feature ensemble has {sf_network.num_members} members and the Q heads "
                f"{qvalue_network.num_members}: use one psi per head, or a single psi shared by all heads."
            )
        if alpha_init <= 0:
            raise ValueError(f"alpha_init must be positive, got {alpha_init}.")
        self.feature = feature if isinstance(feature, BasicFeature) else BasicFeature(feature)
        self.target = target
        self.backup_entropy = backup_entropy
        self.sr_grad_from_q = sr_grad_from_q
        self.bc_coef = bc_coef
        self.reduction = reduction
        self.use_prioritized_weights = use_prioritized_weights
        self.sr_frozen = False
        self._in_keys = None

        self.convert_to_functional(actor_network, "actor_network")
        self.convert_to_functional(sf_network, "sf_network", create_target_params=True)
        self.convert_to_functional(qvalue_network, "qvalue_network", create_target_params=True)
        self.num_members = qvalue_network.num_members
        self.deactivate_vmap = deactivate_vmap

        self.fixed_alpha = fixed_alpha
        log_alpha = torch.tensor(math.log(alpha_init))
        if fixed_alpha:
            self.register_buffer("log_alpha", log_alpha)
        else:
            self.register_parameter("log_alpha", torch.nn.Parameter(log_alpha))
        self._target_entropy = target_entropy
        self._action_spec = action_spec

    # ------------------------------------------------------------------ configuration
    @property
    def deactivate_vmap(self) -> bool:
        return not self.sf_network.vectorized

    @deactivate_vmap.setter
    def deactivate_vmap(self, value: bool) -> None:
        self.sf_network.vectorized = not value
        self.qvalue_network.vectorized = not value

    @property
    def alpha(self) -> Tensor:
        return self.log_alpha.detach().exp()

    @property
    def target_entropy(self) -> float:
        if self._target_entropy != "auto":
            return float(self._target_entropy)
        spec = self._action_spec if self._action_spec is not None else getattr(self.actor_network, "spec", None)
        if spec is None:
            raise RuntimeError("target_entropy='auto' needs the action spec: pass action_spec= or a number.")
        if "action" in getattr(spec, "keys", lambda: ())():
            spec = spec["action"]
        return -spec.shape[-1] / 2

    def freeze_successor_features(self) -> None:
        """Fine-tuning mode: psi gets no loss, no gradient, and its targets equal psi.

        Build the optimiser after calling this (from ``p for p in loss.parameters() if
        p.requires_grad``) so that it holds no state for psi.
        """
        for p in self.sf_network_params.parameters():
            p.requires_grad_(False)
        self.target_sf_network_params.data.copy_(self.sf_network_params.data)
        self.sr_frozen = True

    def unfreeze_successor_features(self) -> None:
        """Undo :meth:`freeze_successor_features` (pre-training mode)."""
        for p in self.sf_network_params.parameters():
            p.requires_grad_(True)
        self.sr_frozen = False

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        if self._value_estimator is not None:
            self._value_estimator.set_keys(
                value=self.tensor_keys.value,
                reward=self.tensor_keys.reward,
                done=self.tensor_keys.done,
                terminated=self.tensor_keys.terminated,
            )
        self._set_in_keys()

    def make_value_estimator(self, value_type: ValueEstimators = None, **hyperparams):
        """TD(0) targets (``gamma`` defaults to 0.99); the next value is computed by the loss."""
        dispatch_value_estimator(
            self,
            value_type if value_type is not None else self.default_value_estimator,
            supported=self.SUPPORTED_VALUE_ESTIMATORS,
            tensor_keys={
                "value": self.tensor_keys.value,
                "reward": self.tensor_keys.reward,
                "done": self.tensor_keys.done,
                "terminated": self.tensor_keys.terminated,
            },
            value_network=None,
            **hyperparams,
        )

    def _set_in_keys(self):
        keys = self.tensor_keys
        self._in_keys = [
            keys.observation,
            keys.action,
            ("next", keys.observation),
            ("next", keys.reward),
            ("next", keys.done),
            ("next", keys.terminated),
        ]

    @property
    def in_keys(self):
        if self._in_keys is None:
            self._set_in_keys()
        return self._in_keys

    @in_keys.setter
    def in_keys(self, values):
        self._in_keys = values

    # ------------------------------------------------------------------ network calls
    @property
    @_cache_values
    def _detached_sf_params(self):
        return self.sf_network_params.detach()

    @property
    @_cache_values
    def _detached_qvalue_params(self):
        return self.qvalue_network_params.detach()

    def _psi(self, params: TensorDictBase, observation: Tensor, action: Tensor) -> Tensor:
        return self.sf_network.features(observation, action, params)  # [m, B, d]

    def _q(self, params: TensorDictBase, psi: Tensor) -> Tensor:
        return self.qvalue_network.values(psi, params)  # [n, B, 1]

    def _sample_actions(self, observation: Tensor) -> tuple[Tensor, Tensor]:
        actor_input = TensorDict({self.actor_network.in_keys[0]: observation}, observation.shape[:-1])
        with set_exploration_type(ExplorationType.RANDOM):
            dist = self.actor_network.get_dist(actor_input)  # the module holds the live parameters
        action, log_prob = rsample_and_log_prob(dist)
        return action, log_prob  # [2B, A], [2B]

    # ------------------------------------------------------------------ the losses
    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.tensor_keys
        observation = tensordict.get(keys.observation)  # [B, o]
        action = tensordict.get(keys.action)  # [B, A]
        next_observation = tensordict.get(("next", keys.observation))  # [B, o]

        sampled, log_prob = self._sample_actions(torch.cat([observation, next_observation], 0))
        action_pi, next_action = sampled.chunk(2)  # [B, A] each
        log_prob_pi, next_log_prob = log_prob.chunk(2)  # [B] each

        psi, next_psi = self._successor_features(observation, action, next_observation, next_action)
        phi = self.feature(observation, action, next_observation)  # [B, d]
        target_psi, target_q = self._targets(tensordict, phi, next_psi, next_log_prob)
        q = self._q(self.qvalue_network_params, psi if self.sr_grad_from_q else psi.detach())  # [n, B, 1]

        sr_sq_error = (psi - target_psi).pow(2).sum(-1)  # [m, B]
        loss_sr = sr_sq_error.sum(0)  # [B]
        q_error = (q - target_q).squeeze(-1)  # [n, B]
        loss_qvalue = q_error.pow(2).sum(0)  # [B]
        loss_actor = self._actor_loss(observation, action, action_pi, log_prob_pi)  # [B]
        loss_alpha = -self.log_alpha.exp() * (log_prob_pi.detach() + self.target_entropy)  # [B]

        tensordict.set(keys.priority, q_error.detach().abs().max(0).values)
        weights = self._maybe_get_priority_weight(tensordict)
        losses = {"loss_qvalue": loss_qvalue, "loss_actor": loss_actor, "loss_alpha": loss_alpha}
        if not self.sr_frozen:
            losses = {"loss_sr": loss_sr, **losses}
        out = {name: self._reduce_loss(value, tensordict, weights=weights) for name, value in losses.items()}
        q_detached = q.detach().squeeze(-1)  # [n, B]
        out.update(
            alpha=self.alpha,
            entropy=-log_prob_pi.detach().mean(),
            q_mean=q_detached.mean(),
            q_std=q_detached.std(0).mean() if self.num_members > 1 else torch.zeros(()),
            q_target_mean=target_q.mean(),
            sr_error=sr_sq_error.detach().mean() / psi.shape[-1],
        )
        return TensorDict(out, batch_size=[])

    def _successor_features(
        self, observation: Tensor, action: Tensor, next_observation: Tensor, next_action: Tensor
    ) -> tuple[Tensor, Tensor]:
        """psi(s, a) (online) and psi_bar(s', a') (target, no gradient), both ``[m, B, d]``.

        With psi frozen both come from the same parameters and need no gradient, so they
        are one call on the stacked inputs.
        """
        if self.sr_frozen:
            with torch.no_grad():
                both = self._psi(
                    self.sf_network_params, torch.cat([observation, next_observation]), torch.cat([action, next_action])
                )  # [m, 2B, d]
            return both.chunk(2, dim=1)
        psi = self._psi(self.sf_network_params, observation, action)  # [m, B, d]
        with torch.no_grad():
            next_psi = self._psi(self.target_sf_network_params, next_observation, next_action)  # [m, B, d]
        return psi, next_psi

    def _targets(
        self, tensordict: TensorDictBase, phi: Tensor, next_psi: Tensor, next_log_prob: Tensor
    ) -> tuple[Tensor, Tensor]:
        """TD targets ``y_psi [m, B, d]`` and ``y_q [n, B, 1]`` from psi_bar(s', a'), without gradients."""
        with torch.no_grad():
            next_q = self._q(self.target_qvalue_network_params, next_psi)  # [n, B, 1]
            if self.target == "min":
                next_q = next_q.min(0, keepdim=True).values.expand_as(next_q)  # [n, B, 1]
            if self.backup_entropy:
                next_q = next_q - self.alpha * next_log_prob.unsqueeze(-1)  # [n, B, 1]
            keys = self.tensor_keys
            step = tensordict.select(*[("next", key) for key in (keys.reward, keys.done, keys.terminated)])
            target_q = self.value_estimator.value_estimate(
                step.expand(next_q.shape[0], *step.batch_size), next_value=next_q
            )  # [n, B, 1]
            not_terminated = (~tensordict.get(("next", self.tensor_keys.terminated))).to(next_psi.dtype)  # [B, 1]
            target_psi = phi + self.value_estimator.gamma * not_terminated * next_psi  # [m, B, d]
        return target_psi, target_q

    def _actor_loss(self, observation: Tensor, action: Tensor, action_pi: Tensor, log_prob_pi: Tensor) -> Tensor:
        psi_pi = self._psi(self._detached_sf_params, observation, action_pi)  # [m, B, d]
        q_pi = self._q(self._detached_qvalue_params, psi_pi).squeeze(-1)  # [n, B]
        loss = self.alpha * log_prob_pi - q_pi.min(0).values  # [B]
        if self.bc_coef:
            loss = loss + self.bc_coef * (action_pi - action).pow(2).sum(-1)
        return loss
