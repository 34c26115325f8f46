"""ESRLoss: the losses of ESR-O2O (ensemble successor representations) as a TorchRL LossModule.

The terms and their sum are here; the parameter groups (``esr_parameters``), the temperature
(``esr_temperature``) and the keys and diagnostics (``esr_keys``) are mixins beside it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from numbers import Number
from typing import Literal

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import TensorDictModule, dispatch
from tensordict.utils import NestedKey
from torch import Tensor
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor
from torchrl.modules.distributions.utils import rsample_and_log_prob
from torchrl.objectives.common import LossModule
from torchrl.objectives.utils import ValueEstimators, _vmap_func, distance_loss

from torchrl_esr.modules.actor import tanh_normal_rsample
from torchrl_esr.modules.features import BasicFeature, FeatureKind
from torchrl_esr.modules.successor import QHeadEnsemble, SuccessorFeatureEnsemble
from torchrl_esr.objectives.baseline_utils import ActorCriticKeys, TDValueEstimatorMixin
from torchrl_esr.objectives.esr_keys import ESRKeys, checked_scalar_output_mode, esr_diagnostics
from torchrl_esr.objectives.esr_parameters import ESRParameters
from torchrl_esr.objectives.esr_temperature import AlphaLossForm, Temperature
from torchrl_esr.objectives.esr_variant import ESRVariant


class ESRLoss(ESRParameters, Temperature, ESRKeys, TDValueEstimatorMixin, LossModule):
    r"""The ESR-O2O losses: successor features, Q heads on them, a SAC-style actor and temperature.

    On a batch ``(s, a, r, s', terminated)`` with ``a' ~ pi(.|s')`` and ``a~ ~ pi(.|s)``
    (paper, Algorithm 1; ``docs/method.md`` section 2):

    .. code-block:: text

        y_psi_k = phi(s, a) + gamma (1 - terminated) psi_bar_k(s', a')
        L_sr    = sum_k mean || psi_k(s, a) - y_psi_k ||^2
        y_q_k   = r + gamma (1 - terminated) (Q_bar_k(psi_bar_k(s', a')) - alpha log pi(a'|s'))
        L_q     = sum_k mean (Q_k(psi_k(s, a)) - y_q_k)^2
        L_actor = mean[alpha log pi(a~|s) - min_k Q_k(psi_k(s, a~))] + bc_coef mean ||a~ - a||^2
        L_alpha = mean[-log_alpha (log pi(a~|s) + target_entropy)]   (SACLoss's form; see alpha_loss_form)

    Member ``k`` bootstraps from its own target (as in MSG). Truncation keeps bootstrapping;
    only ``terminated`` stops it. ``L_q`` sees psi detached unless ``sr_grad_from_q=True``, so
    psi stays a reward-agnostic representation of the dynamics. The actor's gradient flows
    through psi and Q into ``a~`` only, never into their parameters. The BC term is the squared
    distance between the actor's sample and the dataset action (TD3+BC's form).

    **A drop-in for** ``SACLoss`` (``sr_in_critic=True``, the default): psi belongs to the critic, so a
    TorchRL SAC script trains all of ESR with its own optimisers and its own sum. ``qvalue_network_params``
    holds psi's parameters under ``"sf"`` and the Q heads' under ``"heads"`` (its target likewise, so
    ``SoftUpdate`` moves both), and ``loss_qvalue`` is ``L_q + L_sr``. Each parameter still gets the
    gradient of its own term only: ``L_q`` sees psi detached and ``L_sr`` never reads the heads. ``L_sr``
    alone is reported as the diagnostic ``sr_loss``. ``sr_in_critic=False`` (what
    :class:`~torchrl_esr.train.esr_agent.ESRAgent` uses) keeps psi apart: its parameters under
    ``sf_network_params``, its loss under ``loss_sr``, to be optimised and summed by the caller
    (``docs/method.md`` section 2.12). ``sf_network_params`` and ``target_sf_network_params`` name psi's
    parameters in both layouts.

    Args:
        actor_network: a ``ProbabilisticActor`` (tanh-normal); it reads its own ``in_keys``.
        sf_network: the successor features: a :class:`~torchrl_esr.modules.SuccessorFeatureEnsemble`
            (the fast path: all members in one batched matmul per layer), or any
            ``TensorDictModule`` reading (state, ``action``) entries and writing
            ``tensor_keys.successor_features`` (or a list of ``num_sf_nets`` of them), expanded to
            ``num_sf_nets`` members and evaluated by one vmapped call, as TorchRL's ``REDQLoss``.
        qvalue_network: the Q heads: a :class:`~torchrl_esr.modules.QHeadEnsemble` (fast path) or
            any ``TensorDictModule`` reading ``tensor_keys.successor_features`` and writing
            ``tensor_keys.state_action_value`` (or a list of ``num_qvalue_nets`` of them).

    Keyword Args:
        num_sf_nets: psi members of a plain module (``None``: ``num_qvalue_nets``; 1: one psi
            shared by the heads). Read from the module for a ``SuccessorFeatureEnsemble``.
        num_qvalue_nets: Q heads of a plain module (``None``: 10, the paper's ``n``). Read from
            the module for a ``QHeadEnsemble``.
        feature: basic feature phi, a :class:`BasicFeature` or its kind (default ``"observation"``).
        variant: the readings of these losses the project compared and did not adopt, an
            :class:`~torchrl_esr.objectives.ESRVariant` (``None``: the paper's text, the equations
            above): the vanilla-SR ablation's shared minimum target, the authors' released code.
        backup_entropy: subtract ``alpha log pi(a'|s')`` in the Q target (default ``True``).
        sr_grad_from_q: let ``L_q`` push gradients into psi (default ``False``).
        bc_coef: weight of the behaviour-cloning term of the actor loss (default 0).
        loss_function: the Q regression, ``"l2"`` (default), ``"l1"`` or ``"smooth_l1"``.
        alpha_init: initial temperature.
        min_alpha, max_alpha: bounds of the temperature (``None``: unbounded), as in ``SACLoss``.
        fixed_alpha: keep alpha at ``alpha_init`` (``loss_alpha`` then trains nothing).
        alpha_loss_form: ``"log_alpha"`` (default): ``SACLoss``'s ``-log_alpha (log pi + target_entropy)``;
            ``"alpha"``: ``-alpha (log pi + target_entropy)`` (RLPD's, the paper's code base), whose
            value has the opposite sign whenever alpha < 1 and whose gradient is alpha times SAC's
            (``docs/method.md`` section 2.12). Both move alpha the same way.
        target_entropy: ``"auto"`` (``-target_entropy_scale * |A|``) or a number.
        target_entropy_scale: the factor of ``"auto"`` (default 1: TorchRL's ``-|A|``; 0.5: the
            paper's and RLPD's ``-|A|/2``).
        action_spec: used for ``"auto"`` when the actor has no spec.
        delay_actor, delay_sf, delay_qvalue: keep target copies of the actor (default no), of
            psi and of the Q heads (default yes); without one, the target is the online network.
        sr_in_critic: psi is part of the critic (default ``True``, the ``SACLoss`` drop-in above), or a
            network of its own with its own ``loss_sr`` (``False``).
        separate_losses: parameters psi or the Q heads share with the actor (or Q with psi) are
            trained only by the actor's (psi's) loss.
        reduction: ``"mean"`` (default), ``"sum"`` or ``"none"`` over the batch. With ``"none"``
            the output has the input's batch size and holds the ``loss_*`` entries only, unless
            ``scalar_output_mode="non_tensor"`` (as ``SACLoss``).
        scalar_output_mode: ``"exclude"`` or ``"non_tensor"`` (diagnostics with ``reduction="none"``).
        deactivate_vmap: evaluate ensemble members one by one instead of in one batched or
            vmapped call (same numbers; for checks and benchmarks).
        use_prioritized_weights: weigh per-sample losses by the replay buffer's
            ``priority_weight`` when present (``"auto"``) or never (``False``).

    The optimistic actor screened for the switch (``docs/method.md`` section 2.9) is a subclass,
    :class:`~torchrl_esr.objectives.esr_optimistic.OptimisticESRLoss`. ``make_value_estimator`` is
    :class:`~torchrl_esr.objectives.baseline_utils.TDValueEstimatorMixin`'s, TD(0) only: the loss computes
    its TD(0) targets itself, with the estimator's ``gamma`` (default 0.99).

    ``forward`` returns ``loss_qvalue``, ``loss_actor``, ``loss_alpha``, ``loss_sr`` (with
    ``sr_in_critic=False``; 0 without graph once psi is frozen) and detached diagnostics. :meth:`sr_loss`,
    :meth:`qvalue_loss`, :meth:`actor_loss` and :meth:`alpha_loss` compute one term each, with
    their own action samples, for updates that step the networks one after the other.

    Examples:
        >>> from torchrl_esr.modules import make_esr_networks, specs_from_dims
        >>> nets = make_esr_networks(
        ...     *specs_from_dims(3, 2), num_members=4, sf_cells=(16,), head_cells=(16,), actor_cells=(16,)
        ... )
        >>> loss = ESRLoss(nets.actor, nets.successor_features, nets.qvalue, feature=nets.feature)
        >>> sorted(loss.qvalue_network_params.keys())  # what a SAC script's critic optimiser reads
        ['heads', 'sf']
        >>> batch = TensorDict({"observation": torch.randn(8, 3), "action": torch.rand(8, 2) * 2 - 1,
        ...     "next": {"observation": torch.randn(8, 3), "reward": torch.randn(8, 1),
        ...              "done": torch.zeros(8, 1, dtype=torch.bool),
        ...              "terminated": torch.zeros(8, 1, dtype=torch.bool)}}, [8])
        >>> out = loss(batch)
        >>> sorted(k for k in out.keys() if k.startswith("loss_"))
        ['loss_actor', 'loss_alpha', 'loss_qvalue']
    """

    @dataclass
    class _AcceptedKeys(ActorCriticKeys):
        """Tensordict keys the loss reads and writes; remap them with ``set_keys``.

        Those of :class:`~torchrl_esr.objectives.baseline_utils.ActorCriticKeys` (``action`` is also
        where sampled actions are written for psi; ``state_action_value`` the Q heads' output), and:

        Attributes:
            observation: the observation phi is computed from (and ``("next", observation)``).
                Defaults to ``"observation"``. The networks read their own ``in_keys``.
            priority: where the per-sample TD error is written. Defaults to ``"td_error"``.
            successor_features: psi's output, the Q heads' input. Defaults to ``"successor_features"``.
        """

        observation: NestedKey = "observation"
        priority: NestedKey = "td_error"
        successor_features: NestedKey = "successor_features"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    SUPPORTED_VALUE_ESTIMATORS = (ValueEstimators.TD0,)

    actor_network: ProbabilisticActor
    sf_network: TensorDictModule
    qvalue_network: TensorDictModule
    actor_network_params: TensorDictParams
    sf_network_params: TensorDictParams
    qvalue_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    target_sf_network_params: TensorDictParams
    target_qvalue_network_params: TensorDictParams

    def __init__(
        self,
        actor_network: ProbabilisticActor,
        sf_network: TensorDictModule | list[TensorDictModule],
        qvalue_network: TensorDictModule | list[TensorDictModule],
        *,
        num_sf_nets: int | None = None,
        num_qvalue_nets: int | None = None,
        feature: BasicFeature | FeatureKind = "observation",
        variant: ESRVariant | None = None,
        backup_entropy: bool = True,
        sr_grad_from_q: bool = False,
        bc_coef: float = 0.0,
        loss_function: str = "l2",
        alpha_init: float = 1.0,
        min_alpha: float | None = None,
        max_alpha: float | None = None,
        fixed_alpha: bool = False,
        alpha_loss_form: AlphaLossForm = "log_alpha",
        target_entropy: str | Number = "auto",
        target_entropy_scale: float = 1.0,
        action_spec=None,
        delay_actor: bool = False,
        delay_sf: bool = True,
        delay_qvalue: bool = True,
        sr_in_critic: bool = True,
        separate_losses: bool = False,
        reduction: str = "mean",
        scalar_output_mode: str | None = None,
        deactivate_vmap: bool = False,
        use_prioritized_weights: bool | Literal["auto"] = "auto",
    ):
        super().__init__()
        self._in_keys = None
        self._out_keys = None
        self.feature = feature if isinstance(feature, BasicFeature) else BasicFeature(feature)
        self.variant = ESRVariant() if variant is None else variant
        self.backup_entropy, self.sr_grad_from_q, self.bc_coef = backup_entropy, sr_grad_from_q, bc_coef
        self.loss_function = loss_function
        self.reduction = reduction
        self.scalar_output_mode = checked_scalar_output_mode(reduction, scalar_output_mode)
        self.use_prioritized_weights = use_prioritized_weights
        self.sr_frozen = False
        self.delay_actor, self.delay_sf, self.delay_qvalue = delay_actor, delay_sf, delay_qvalue
        if alpha_loss_form not in ("log_alpha", "alpha"):
            raise ValueError(f"alpha_loss_form must be 'log_alpha' (SACLoss's) or 'alpha', got {alpha_loss_form!r}.")
        self.alpha_loss_form = alpha_loss_form
        if sr_in_critic and delay_sf != delay_qvalue:
            raise ValueError(
                f"With sr_in_critic=True psi and the Q heads are one critic with one target, but delay_sf={delay_sf} "
                f"and delay_qvalue={delay_qvalue}: pass the same value for both, or sr_in_critic=False."
            )
        self.sr_in_critic = sr_in_critic
        self._convert_networks(actor_network, sf_network, qvalue_network, num_sf_nets, num_qvalue_nets, separate_losses)
        self.deactivate_vmap = deactivate_vmap
        self._make_temperature(alpha_init, min_alpha, max_alpha, fixed_alpha)
        self._target_entropy = target_entropy
        self.target_entropy_scale = target_entropy_scale
        self._action_spec = action_spec

    # ------------------------------------------------------------------ configuration
    @property
    def deactivate_vmap(self) -> bool:
        return self._deactivate_vmap

    @deactivate_vmap.setter
    def deactivate_vmap(self, value: bool) -> None:
        self._deactivate_vmap = value
        for network in (self.sf_network, self.qvalue_network):
            if isinstance(network, (SuccessorFeatureEnsemble, QHeadEnsemble)):
                network.vectorized = not value
        self._make_vmap()

    def _make_vmap(self) -> None:
        kwargs = {"randomness": self.vmap_randomness, "pseudo_vmap": self._deactivate_vmap}
        self._vmap_sf_networkN0 = _vmap_func(self.sf_network, (None, 0), **kwargs)
        self._vmap_qvalue_networkN0 = _vmap_func(self.qvalue_network, (None, 0), **kwargs)
        self._vmap_qvalue_network00 = _vmap_func(self.qvalue_network, (0, 0), **kwargs)

    # ------------------------------------------------------------------ network calls
    def _psi(self, sources: Sequence[TensorDictBase], actions: Sequence[Tensor], params: TensorDictBase) -> Tensor:
        """psi_k for every member on the states of ``sources`` with ``actions``, stacked along the batch.

        ``[*B_i]`` each -> ``[m, sum B_i, d]``. A :class:`SuccessorFeatureEnsemble` reads its input tensors
        straight from the sources (no tensordict is built); a plain module runs vmapped on a tensordict.
        """
        keys = self.tensor_keys
        if self._batched_sf:
            inputs = [
                _cat([action if key == keys.action else source.get(key) for source, action in zip(sources, actions)])
                for key in self.sf_network.in_keys
            ]
            return self.sf_network.features(*inputs, params=params)
        sf_input = torch.cat(
            [s.select(*self._sf_state_keys, strict=False).set(keys.action, a) for s, a in zip(sources, actions)], 0
        )
        out = self._vmap_sf_networkN0(sf_input.select(*self.sf_network.in_keys), params)  # [m, *B]
        return out.get(keys.successor_features)

    def _q(self, psi: Tensor, tensordict: TensorDictBase, params: TensorDictBase) -> Tensor:
        """Q heads on psi ``[m, *B, d]``: ``[n, *B]`` (own member) or ``[n, m, *B]`` (every member)."""
        if self.variant.head_inputs == "all":
            psi = psi.unsqueeze(0)  # [1, m, *B, d]: one input shared by the heads
        if self._batched_q:
            return self.qvalue_network.values(psi, params).squeeze(-1)
        shared = psi.shape[0] == 1
        inputs = psi[0] if shared else psi  # [*b, d]
        q_input = tensordict.select(*self._q_extra_keys, strict=False)
        q_input = (
            q_input.expand(*inputs.shape[:-1]).clone(False) if q_input.batch_size != inputs.shape[:-1] else q_input
        )
        q_input.set(self.tensor_keys.successor_features, inputs)
        vmapped = self._vmap_qvalue_networkN0 if shared else self._vmap_qvalue_network00
        return vmapped(q_input, params).get(self.tensor_keys.state_action_value).squeeze(-1)  # [n, *b]

    def _sample_actions(self, sources: Sequence[TensorDictBase], noise: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """``a ~ pi(.|s)`` and ``log pi(a|s)`` on the states of ``sources``, stacked: ``[sum B_i, A], [sum B_i]``.

        A tanh-normal actor (:func:`~torchrl_esr.modules.tanh_normal_network`) is sampled on plain tensors,
        from ``noise`` when given (standard normal, ``[sum B_i, A]``: what a compiled update draws outside
        its graph) or a fresh ``torch.randn``; any other actor through its TorchRL distribution.
        """
        if self._actor_net is not None:
            net, key = self._actor_net
            loc, scale = net(_cat([source.get(key) for source in sources]))  # [sum B_i, A] each
            return tanh_normal_rsample(loc, scale, torch.randn_like(loc) if noise is None else noise)
        if noise is not None:
            raise ValueError("noise= needs a tanh-normal actor on [-1, 1] actions (see tanh_normal_network).")
        actor_input = torch.cat([source.select(*self.actor_network.in_keys) for source in sources], 0)
        with set_exploration_type(ExplorationType.RANDOM):
            dist = self.actor_network.get_dist(actor_input)  # the module holds the live parameters
        return rsample_and_log_prob(dist)  # [*B, A], [*B]

    def action_noise(self, tensordict: TensorDictBase) -> Tensor | None:
        """Standard normal draws for :meth:`terms`' ``noise``: ``[2B, A]`` for a tanh-normal actor, else ``None``.

        The same numbers as the draws :meth:`terms` would make itself from the same generator state.
        """
        if self._actor_net is None:
            return None
        action = tensordict.get(self.tensor_keys.action)  # [B, A]
        return torch.randn((2 * action.shape[0], *action.shape[1:]), dtype=action.dtype, device=action.device)

    def _reduce_members(self, value: Tensor, dims: int) -> Tensor:
        """Combine the ``dims`` leading ensemble dimensions of a per-sample term (``term_reduction``)."""
        flat = value.flatten(0, dims - 1) if dims > 1 else value
        return flat.sum(0) if self.variant.term_reduction == "sum" else flat.mean(0)

    # ------------------------------------------------------------------ terms
    def _successor_features(
        self, tensordict: TensorDictBase, next_action: Tensor, *, with_target: bool = True
    ) -> tuple[Tensor, Tensor, Tensor | None]:
        """psi(s, a) (online), psi(s', a') for the Q target and psi_bar(s', a') for psi's own target.

        All ``[m, *B, d]``; the last two carry no gradient. With the Q target on the online psi,
        psi(s, a) and psi(s', a') are one call on the stacked inputs; with psi frozen its targets
        equal psi, so no target network is evaluated.
        """
        now, after = (tensordict, tensordict.get("next")), (tensordict.get(self.tensor_keys.action), next_action)
        if self.sr_frozen:  # two calls of B, not one of 2B: each one's activations stay in the CPU's cache
            with torch.no_grad():
                psi = self._psi(now[:1], after[:1], self.sf_network_params)  # [m, B, d]
                next_psi = self._psi(now[1:], after[1:], self.sf_network_params)
            return psi, next_psi, next_psi
        if self.variant.next_features_for_q == "online":
            psi, next_psi = self._psi(now, after, self.sf_network_params).chunk(2, dim=1)
            next_psi = next_psi.detach()  # [m, B, d]
        else:
            psi = self._psi(now[:1], after[:1], self.sf_network_params)  # [m, B, d]
            next_psi = None
        next_psi_bar = None
        if with_target or next_psi is None:
            with torch.no_grad():
                next_psi_bar = self._psi(now[1:], after[1:], self.target_sf_network_params)  # [m, B, d]
        return psi, (next_psi_bar if next_psi is None else next_psi), next_psi_bar

    def _not_terminated(self, tensordict: TensorDictBase) -> Tensor:
        return ~tensordict.get(("next", self.tensor_keys.terminated)).squeeze(-1)  # [B]

    def _sr_terms(self, tensordict: TensorDictBase, psi: Tensor, next_psi_bar: Tensor) -> tuple[Tensor, Tensor]:
        """Per-sample ``L_sr`` ``[B]`` (0 when frozen) and the mean squared error per entry."""
        keys = self.tensor_keys
        with torch.no_grad():
            phi = self.feature(
                tensordict.get(keys.observation),
                tensordict.get(keys.action),
                tensordict.get(("next", keys.observation)),
            )  # [B, d]
            not_terminated = self._not_terminated(tensordict).unsqueeze(-1).to(next_psi_bar.dtype)  # [B, 1]
            target_psi = phi + self.value_estimator.gamma * not_terminated * next_psi_bar  # [m, B, d]
        squared = (psi - target_psi).pow(2)  # [m, B, d]
        loss = squared.sum(-1).sum(0) if self.variant.term_reduction == "sum" else squared.mean(-1).mean(0)  # [B]
        sr_error = squared.detach().sum(-1).mean() / psi.shape[-1]
        return (torch.zeros_like(loss) if self.sr_frozen else loss), sr_error

    def _q_target(self, tensordict: TensorDictBase, next_psi: Tensor, next_log_prob: Tensor) -> Tensor:
        """``y_q = r + gamma (1 - terminated) next_value`` (TD(0)): ``[n, B]`` (own member) or ``[n, m, B]``."""
        with torch.no_grad():
            next_q = self._q(next_psi, tensordict.get("next"), self._target_heads_params)  # [n, (m,) B]
            if self.variant.target == "min":
                next_q = next_q.min(0, keepdim=True).values.expand_as(next_q)
            if self.backup_entropy:
                next_q = next_q - self._alpha * next_log_prob
            reward = tensordict.get(("next", self.tensor_keys.reward)).squeeze(-1)  # [B]
            # TorchRL's td0_return_estimate, term for term: the same digits without expanding a tensordict
            return reward + self.value_estimator.gamma * self._not_terminated(tensordict).int() * next_q

    def _qvalue_terms(
        self, tensordict: TensorDictBase, psi: Tensor, next_psi: Tensor, next_log_prob: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        """Per-sample ``L_q`` ``[B]``, Q and its target (``[n, (m,) B]``); writes the priority."""
        target_q = self._q_target(tensordict, next_psi, next_log_prob)
        q = self._q(psi if self.sr_grad_from_q else psi.detach(), tensordict, self._heads_params)
        ensemble_dims = q.ndim - tensordict.ndim
        loss = self._reduce_members(distance_loss(q, target_q, loss_function=self.loss_function), ensemble_dims)
        td_error = (q - target_q).detach().abs().flatten(0, ensemble_dims - 1).max(0).values  # [B]
        tensordict.set(self.tensor_keys.priority, td_error)
        return loss, q, target_q

    def _actor_terms(self, tensordict: TensorDictBase, action_pi: Tensor, log_prob_pi: Tensor) -> Tensor:
        """Per-sample ``L_actor`` ``[B]``: gradients reach psi and Q through ``a~`` only."""
        psi_pi = self._psi((tensordict,), (action_pi,), self._detached_sf_params)  # [m, B, d]
        q_heads = self._q(psi_pi, tensordict, self._detached_qvalue_params)  # [n, (m,) B]
        q_pi = self._heads_bound(q_heads)  # [(m,) B]
        if self.variant.head_inputs == "all":
            q_pi = q_pi.mean(0)  # [B]: mean over members of the heads' bound
        loss = self._alpha * log_prob_pi - q_pi
        if self.bc_coef:
            bc = (action_pi - tensordict.get(self.tensor_keys.action)).pow(2)  # [B, A]
            loss = loss + self.bc_coef * (bc.sum(-1) if self.variant.term_reduction == "sum" else bc.mean(-1))
        return loss

    def _next_actions(self, next_tensordict: TensorDictBase, action: Tensor, log_prob: Tensor) -> tuple[Tensor, Tensor]:
        """a' and log pi(a'|s') of the TD targets from the actor's sample at s' (``[B, A], [B]``): the sample
        itself; a subclass that acts with another policy draws its a' here (policy expansion)."""
        return action, log_prob

    def _heads_bound(self, q_heads: Tensor) -> Tensor:
        """The actor's value of ``a~`` from the heads ``[n, (m,) B]``: their minimum, a lower confidence bound."""
        return q_heads.min(0).values

    def _reduce(self, loss: Tensor, tensordict: TensorDictBase) -> Tensor:
        return self._reduce_loss(loss, tensordict, weights=self._maybe_get_priority_weight(tensordict))

    # ------------------------------------------------------------------ the losses
    def sr_loss(self, tensordict: TensorDictBase) -> tuple[Tensor, dict[str, Tensor]]:
        """``L_sr`` alone, with its own ``a' ~ pi(.|s')``; metadata: ``sr_error``."""
        next_action, _ = self._next_actions(tensordict.get("next"), *self._sample_actions((tensordict.get("next"),)))
        psi, _, next_psi_bar = self._successor_features(tensordict, next_action)
        loss, sr_error = self._sr_terms(tensordict, psi, next_psi_bar)
        return self._reduce(loss, tensordict), {"sr_error": sr_error}

    def qvalue_loss(self, tensordict: TensorDictBase) -> tuple[Tensor, dict[str, Tensor]]:
        """``L_q`` alone, with its own ``a' ~ pi(.|s')``; writes the priority; metadata: Q and its target."""
        next_action, next_log_prob = self._next_actions(
            tensordict.get("next"), *self._sample_actions((tensordict.get("next"),))
        )
        psi, next_psi, _ = self._successor_features(tensordict, next_action, with_target=False)
        loss, q, target_q = self._qvalue_terms(tensordict, psi, next_psi, next_log_prob)
        return self._reduce(loss, tensordict), {"q": q.detach(), "target_q": target_q}

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[Tensor, dict[str, Tensor]]:
        """``L_actor`` alone, with its own ``a~ ~ pi(.|s)``; metadata: ``log_prob`` of ``a~`` (detached)."""
        action_pi, log_prob_pi = self._sample_actions((tensordict,))
        loss = self._actor_terms(tensordict, action_pi, log_prob_pi)
        return self._reduce(loss, tensordict), {"log_prob": log_prob_pi.detach()}

    def alpha_loss(self, log_prob: Tensor) -> Tensor:
        """Per-sample ``L_alpha`` for the actor's log-probabilities (unreduced, as ``SACLoss.alpha_loss``)."""
        return self._alpha_terms(log_prob)

    def terms(
        self, tensordict: TensorDictBase, *, noise: Tensor | None = None, diagnostics: bool = True
    ) -> dict[str, Tensor]:
        """The four ``loss_*`` terms (reduced as ``reduction`` says) and, with ``diagnostics``, the detached
        diagnostics, as a plain dict: what :meth:`forward` returns, without building a tensordict.

        ``noise``: the standard normal draws of ``a~ ~ pi(.|s)`` and ``a' ~ pi(.|s')``, ``[2B, A]`` (see
        :meth:`_sample_actions`); ``None`` draws them here. The hot path of
        :class:`~torchrl_esr.train.esr_agent.ESRAgent` calls this with ``diagnostics`` only on logging steps.
        """
        sampled, log_prob = self._sample_actions((tensordict, tensordict.get("next")), noise)  # [2B, A], [2B]
        action_pi, next_action = sampled.chunk(2)  # [B, A] each
        log_prob_pi, next_log_prob = log_prob.chunk(2)  # [B] each
        next_action, next_log_prob = self._next_actions(tensordict.get("next"), next_action, next_log_prob)

        psi, next_psi, next_psi_bar = self._successor_features(tensordict, next_action)
        loss_sr, sr_error = self._sr_terms(tensordict, psi, next_psi_bar)
        loss_qvalue, q, target_q = self._qvalue_terms(tensordict, psi, next_psi, next_log_prob)
        losses = {
            "loss_sr": loss_sr,
            "loss_qvalue": loss_qvalue,
            "loss_actor": self._actor_terms(tensordict, action_pi, log_prob_pi),
            "loss_alpha": self._alpha_terms(log_prob_pi),
        }
        out = {name: self._reduce(value, tensordict) for name, value in losses.items()}
        if self.sr_in_critic:  # L_q sees psi detached and L_sr never reads the heads: each keeps its gradient
            loss_sr = out.pop("loss_sr")
            out["loss_qvalue"] = out["loss_qvalue"] + loss_sr
            if diagnostics:
                out["sr_loss"] = loss_sr.detach().mean()
        if diagnostics:
            out.update(esr_diagnostics(self._alpha, log_prob_pi, q, target_q, sr_error))
        return out

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        values = self.terms(tensordict)
        if self.reduction != "none":
            return TensorDict(values, batch_size=[])
        td_out = TensorDict({name: values[name] for name in self._loss_keys}, batch_size=tensordict.batch_size)
        if self.scalar_output_mode == "non_tensor":
            for name in self._diagnostic_keys:
                td_out.set_non_tensor(name, values[name])
        return td_out


def _cat(tensors: Sequence[Tensor]) -> Tensor:
    """``torch.cat`` along the batch, without a copy for a single tensor."""
    return tensors[0] if len(tensors) == 1 else torch.cat(list(tensors), 0)
