"""PROTO (Li et al., 2023): SAC with an annealed trust region to a slowly moving copy of the policy."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import ProbabilisticTensorDictSequential, TensorDictModule, dispatch
from tensordict.utils import NestedKey
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import SACLoss
from torchrl.objectives.sac import compute_rsample_log_prob

from torchrl_esr.objectives.baseline_utils import check_probabilistic_actor, dist_from_params


class LinearAnneal:
    """Linear schedule from ``start`` to ``end`` over ``steps`` calls, then constant at ``end``.

    ``LinearAnneal(1.0, 0.1, 100)(50) == 0.55``; ``(t)`` for ``t >= steps`` is ``end``.
    Use it for PROTO's ``tau_on``: ``loss.tau_on = schedule(step)`` before each update.
    """

    def __init__(self, start: float, end: float, steps: int) -> None:
        if steps < 0:
            raise ValueError(f"steps must be >= 0, got {steps}.")
        self.start, self.end, self.steps = float(start), float(end), int(steps)

    def __call__(self, step: int) -> float:
        """The value after ``step`` updates."""
        if step < 0:
            raise ValueError(f"step must be >= 0, got {step}.")
        if self.steps == 0 or step >= self.steps:
            return self.end
        return self.start + (self.end - self.start) * step / self.steps

    def __repr__(self) -> str:
        return f"LinearAnneal(start={self.start}, end={self.end}, steps={self.steps})"


class PROTOLoss(SACLoss):
    r"""PROTO's online loss: SAC plus ``tau_on * (log pi - log pi_bar)``, pi_bar a slow EMA of the actor.

    ::

        loss_actor  = mean[ alpha log pi(a~|s) - min_k Q_k(s, a~) + tau_on (log pi(a~|s) - log pi_bar(a~|s)) ]
        y           = r + gamma (1 - terminated) [ min_k Qbar_k(s', a') - alpha log pi(a'|s')
                                                   - tau_on (log pi(a'|s') - log pi_bar(a'|s')) ]
        loss_qvalue = sum_k mean (Q_k(s, a) - y)^2,     loss_alpha as in SACLoss

    a~ ~ pi(.|s) (reparameterised: the trust-region term differentiates through a~ into
    the actor, never into pi_bar), a' ~ pi(.|s'). The regulariser enters the backup too, as
    in PROTO's iterative policy-regularised evaluation.

    pi_bar is the actor's target copy (``target_actor_network_params``, SACLoss with
    ``delay_actor=True``); ``SoftUpdate(loss, tau=...)`` moves it together with the critic
    targets (one Polyak rate for both; PROTO uses a slow one, e.g. 5e-3).

    ``tau_on`` is a schedulable buffer: set it every step from :class:`LinearAnneal`
    (``loss.tau_on = schedule(step)``), annealing from its initial value to a floor.
    All other keyword arguments are :class:`~torchrl.objectives.SACLoss`'s (no value network).

    ``forward`` returns SACLoss's entries plus ``tau_on`` and ``policy_log_ratio``
    (mean of log pi - log pi_bar at a~, a one-sample KL estimate), both detached.
    """

    @dataclass
    class _AcceptedKeys(SACLoss._AcceptedKeys):
        """SACLoss's keys plus ``log_ratio`` (per-sample log pi - log pi_bar written to the input)."""

        log_ratio: NestedKey = "proto_log_ratio"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    _schedulable_buffers = frozenset({"tau_on"})

    def __init__(
        self,
        actor_network: ProbabilisticTensorDictSequential,
        qvalue_network: TensorDictModule | list[TensorDictModule],
        *,
        tau_on: float = 1.0,
        **kwargs,
    ) -> None:
        check_probabilistic_actor(actor_network)
        if kwargs.pop("delay_actor", True) is not True:
            raise ValueError("PROTOLoss needs delay_actor=True: pi_bar is the target actor.")
        if kwargs.get("value_network") is not None:
            raise ValueError("PROTOLoss is SAC v2 (twin Q, no value network); drop value_network.")
        kwargs.pop("value_network", None)
        super().__init__(actor_network, qvalue_network, delay_actor=True, **kwargs)
        self.register_buffer("tau_on", torch.tensor(float(tau_on), device=self.alpha_init.device))

    @property
    def out_keys(self):
        return [*super().out_keys, "tau_on", "policy_log_ratio"]

    @out_keys.setter
    def out_keys(self, values):
        self._out_keys = values

    def _log_prob_bar(self, tensordict: TensorDictBase, action: torch.Tensor) -> torch.Tensor:
        with set_exploration_type(ExplorationType.RANDOM):
            return dist_from_params(self.actor_network, self.target_actor_network_params, tensordict).log_prob(action)

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """SAC's actor loss plus the trust-region term to pi_bar."""
        with (
            set_exploration_type(ExplorationType.RANDOM),
            self.actor_network_params.to_module(self.actor_network, preserve_module_state=False),
        ):
            action, log_prob = compute_rsample_log_prob(
                self.actor_network.get_dist(tensordict)
            )  # [batch, act], [batch]
        log_ratio = log_prob - self._log_prob_bar(tensordict, action)  # [batch]
        td_q = tensordict.select(*self.qvalue_network.in_keys, strict=False)
        td_q.set(self.tensor_keys.action, action)
        min_q = (
            self._vmap_qnetworkN0(td_q, self._cached_detached_qvalue_params)
            .get(self.tensor_keys.state_action_value)
            .min(0)
            .values.squeeze(-1)
        )  # [batch]
        loss = self._alpha * log_prob - min_q + self.tau_on * log_ratio
        tensordict.set(self.tensor_keys.log_ratio, log_ratio.detach())
        loss = self._reduce_loss(loss, tensordict=tensordict, weights=self._maybe_get_priority_weight(tensordict))
        return loss, {"log_prob": log_prob.detach()}

    def _compute_target_v2(self, tensordict: TensorDictBase) -> torch.Tensor:
        """Soft TD target with the trust-region term in the backup."""
        tensordict = tensordict.clone(False)
        with torch.no_grad():
            next_td = tensordict.get("next").copy()
            with (
                set_exploration_type(ExplorationType.RANDOM),
                self.actor_network_params.to_module(self.actor_network, preserve_module_state=False),
            ):
                next_action, next_log_prob = compute_rsample_log_prob(self.actor_network.get_dist(next_td))
            next_log_ratio = next_log_prob - self._log_prob_bar(next_td, next_action)  # [batch]
            next_td.set(self.tensor_keys.action, next_action)
            next_q = self._vmap_qnetworkN0(next_td, self.target_qvalue_network_params).get(
                self.tensor_keys.state_action_value
            )  # [num_qvalue_nets, batch, 1]
            next_value = next_q.min(0).values - (self._alpha * next_log_prob + self.tau_on * next_log_ratio).unsqueeze(
                -1
            )  # [batch, 1]
            tensordict.set(("next", self.value_estimator.tensor_keys.value), next_value)
            return self.value_estimator.value_estimate(tensordict).squeeze(-1)

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """SACLoss's output plus the detached ``tau_on`` and ``policy_log_ratio``."""
        out = super().forward(tensordict)
        log_ratio = tensordict.get(self.tensor_keys.log_ratio)
        if self.reduction == "none":  # per-sample output: SACLoss gives it the batch size of the input
            out.set("tau_on", self.tau_on.detach().expand(out.batch_size).clone())
            out.set("policy_log_ratio", log_ratio)
        else:
            out.set("tau_on", self.tau_on.detach().clone())
            out.set("policy_log_ratio", log_ratio.mean())
        return out
