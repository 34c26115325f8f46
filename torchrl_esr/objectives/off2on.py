"""Off2On (Lee et al., 2021): pessimistic Q-ensemble fine-tuning and balanced replay.

- :class:`Off2OnLoss`: SAC on an ensemble of N agents, each an actor and a (Q1, Q2) pair
  (pre-trained with CQL offline; load them by passing the pre-trained modules as lists).
- :class:`Off2OnPolicy`: acts with the moment-matched Gaussian of the N actors.
- :class:`DensityRatioLoss` and :func:`balanced_priorities`: the density-ratio network
  w(s, a) ~ d_online / d_offline and the replay priorities computed from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import ProbabilisticTensorDictSequential, TensorDictModule, TensorDictModuleBase, dispatch
from tensordict.utils import NestedKey
from torchrl.data import Composite
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor
from torchrl.modules.distributions.utils import rsample_and_log_prob
from torchrl.objectives.common import LossModule
from torchrl.objectives.utils import _vmap_func, distance_loss

from torchrl_esr.objectives.baseline_utils import (
    ActorCriticKeys,
    TDValueEstimatorMixin,
    actor_params_module,
    check_probabilistic_actor,
    make_vmapped_dist,
    moment_match,
)


class Off2OnLoss(TDValueEstimatorMixin, LossModule):
    r"""SAC fine-tuning of an ensemble of N agents (actor pi_k, critics Q_k1, Q_k2), no CQL term.

    ::

        Q_k(s, a)   = min(Q_k1(s, a), Q_k2(s, a))                          (pair k's pessimistic value)
        y_k         = r + gamma (1 - terminated) [ min(Qbar_k1, Qbar_k2)(s', a'_k) - alpha log pi_k(a'_k|s') ],
                      a'_k ~ pi_k(.|s')                                     (each pair bootstraps alone)
        loss_qvalue = sum_{k, i} mean (Q_ki(s, a) - y_k)^2
        loss_actor  = sum_k mean[ alpha log pi_k(a~_k|s) - (1/N) sum_j Q_j(s, a~_k) ],  a~_k ~ pi_k(.|s)
        loss_alpha  = mean_k mean[ -log alpha (log pi_k(a~_k|s) + target_entropy) ]

    The actor objective is the paper's pessimistic ensemble value (the mean over the N
    pairs of each pair's min); one temperature alpha is shared by the members.

    Args:
        actor_network: one ``ProbabilisticActor`` (expanded to ``num_members`` independent
            initialisations) or a list of ``num_members`` of them (e.g. pre-trained).
        qvalue_network: one critic (expanded to ``2 * num_members``) or a list of
            ``2 * num_members``, ordered pair by pair: ``[Q_11, Q_12, Q_21, Q_22, ...]``.

    Keyword Args:
        num_members: N (Off2On: 5).
        alpha_init, fixed_alpha, target_entropy: SAC's temperature (``"auto"``:
            ``-target_entropy_scale * |A|``, with ``target_entropy_scale`` 1 by default: SACLoss's -|A|).
        min_alpha, max_alpha: bounds of the temperature (``None``: unbounded), as in ``SACLoss``.
        loss_function: critic regression loss (default ``"l2"``, as the reference code).
        delay_qvalue: keep target critics (default ``True``); ``False`` bootstraps from the critics.
        reduction: ``"mean"``, ``"sum"`` or ``"none"`` (per-sample losses with the input's batch
            size, diagnostics left out, as ``SACLoss``).
        deactivate_vmap, use_prioritized_weights: as in TorchRL losses.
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
        actor_network: ProbabilisticTensorDictSequential | list[ProbabilisticTensorDictSequential],
        qvalue_network: TensorDictModule | list[TensorDictModule],
        *,
        num_members: int = 5,
        alpha_init: float = 1.0,
        fixed_alpha: bool = False,
        target_entropy: float | Literal["auto"] = "auto",
        target_entropy_scale: float = 1.0,
        min_alpha: float | None = None,
        max_alpha: float | None = None,
        loss_function: str = "l2",
        delay_qvalue: bool = True,
        reduction: str = "mean",
        deactivate_vmap: bool = False,
        use_prioritized_weights: bool | Literal["auto"] = "auto",
    ) -> None:
        if num_members < 1:
            raise ValueError(f"num_members must be >= 1, got {num_members}.")
        for name, modules, expected in (
            ("actor_network", actor_network, num_members),
            ("qvalue_network", qvalue_network, 2 * num_members),
        ):
            if isinstance(modules, (list, tuple)) and len(modules) != expected:
                raise ValueError(
                    f"{name} is a list of {len(modules)} modules but num_members={num_members} needs {expected}."
                )
        super().__init__()
        first_actor = actor_network[0] if isinstance(actor_network, (list, tuple)) else actor_network
        check_probabilistic_actor(first_actor)
        self.num_members = num_members
        self.use_prioritized_weights = use_prioritized_weights
        self.deactivate_vmap = deactivate_vmap
        self.loss_function = loss_function
        self.reduction = reduction
        self.convert_to_functional(actor_network, "actor_network", num_members, create_target_params=False)
        self.delay_qvalue = delay_qvalue
        self.convert_to_functional(qvalue_network, "qvalue_network", 2 * num_members, create_target_params=delay_qvalue)
        if target_entropy == "auto":
            spec = getattr(first_actor, "spec", None)
            if spec is None:
                raise ValueError("target_entropy='auto' needs the actor's action spec; pass target_entropy=-|A|.")
            if isinstance(spec, Composite):
                spec = spec[self.tensor_keys.action]
            target_entropy = -target_entropy_scale * float(spec.shape[-1])
        device = next(self.parameters()).device  # the networks'
        self.register_buffer("target_entropy", torch.tensor(float(target_entropy), device=device))
        log_alpha = torch.tensor(math.log(alpha_init), device=device)
        if fixed_alpha:
            self.register_buffer("log_alpha", log_alpha)
        else:
            self.log_alpha = torch.nn.Parameter(log_alpha)
        self.min_log_alpha = None if min_alpha is None else math.log(min_alpha)
        self.max_log_alpha = None if max_alpha is None else math.log(max_alpha)
        self._make_vmap()

    @property
    def out_keys(self) -> list[str]:
        losses = ["loss_actor", "loss_qvalue", "loss_alpha"]
        return losses if self.reduction == "none" else [*losses, "alpha", "entropy"]

    def _make_vmap(self) -> None:
        self._actor_dist = make_vmapped_dist(self.actor_network, self.deactivate_vmap)
        self._vmap_qvalue_network00 = _vmap_func(
            self.qvalue_network, (0, 0), randomness=self.vmap_randomness, pseudo_vmap=self.deactivate_vmap
        )

    @property
    def _alpha(self) -> torch.Tensor:
        if self.min_log_alpha is not None or self.max_log_alpha is not None:
            self.log_alpha.data.clamp_(self.min_log_alpha, self.max_log_alpha)
        return self.log_alpha.detach().exp()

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

    def _sample(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """a_k ~ pi_k(.|s) for every member: ``[N, *batch, act]`` and log-probs ``[N, *batch]``."""
        with set_exploration_type(ExplorationType.RANDOM):
            return rsample_and_log_prob(self._actor_dist(tensordict, self.actor_network_params))

    def _q_all(self, tensordict: TensorDictBase, action: torch.Tensor, params: TensorDictBase) -> torch.Tensor:
        """Every critic at ``action`` ``[2N, *shape, act]`` (critic j reads ``action[j]``): ``[2N, *shape]``."""
        td_q = tensordict.select(*self.qvalue_network.in_keys, strict=False)
        td_q = td_q.expand(action.shape[:-1]).clone(False).set(self.tensor_keys.action, action)
        return self._vmap_qvalue_network00(td_q, params).get(self.tensor_keys.state_action_value).squeeze(-1)

    def qvalue_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """Each pair regresses onto its own min-of-pair soft target under its own actor."""
        n = self.num_members
        with torch.no_grad():
            next_td = tensordict.get("next")
            next_action, next_log_prob = self._sample(next_td)  # [N, batch, act], [N, batch]
            next_q = self._q_all(next_td, next_action.repeat_interleave(2, 0), self.target_qvalue_network_params)
            next_value = next_q.unflatten(0, (n, 2)).min(1).values - self._alpha * next_log_prob  # [N, batch]
            td = tensordict.select(*self.in_keys, strict=False).expand(n, *tensordict.shape).clone(False)
            td.set(("next", self.tensor_keys.value), next_value.unsqueeze(-1))
            target = self.value_estimator.value_estimate(td).squeeze(-1)  # [N, batch]
        action = tensordict.get(self.tensor_keys.action).expand(2 * n, *tensordict.get(self.tensor_keys.action).shape)
        pred = self._q_all(tensordict, action, self.qvalue_network_params)  # [2N, batch]
        loss = distance_loss(pred, target.repeat_interleave(2, 0), loss_function=self.loss_function).sum(0)
        loss = self._reduce_loss(loss, tensordict=tensordict, weights=self._maybe_get_priority_weight(tensordict))
        return loss, {}

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """Each actor maximises the ensemble's pessimistic value plus entropy."""
        n = self.num_members
        action, log_prob = self._sample(tensordict)  # [N, batch, act], [N, batch]
        every_critic_action = action.expand(2 * n, *action.shape)  # [2N, N, batch, act]
        q = self._q_all(tensordict, every_critic_action, self.qvalue_network_params.detach())  # [2N, N, batch]
        q_ensemble = q.unflatten(0, (n, 2)).min(1).values.mean(0)  # [N, batch]
        loss = (self._alpha * log_prob - q_ensemble).sum(0)  # [batch]
        loss = self._reduce_loss(loss, tensordict=tensordict, weights=self._maybe_get_priority_weight(tensordict))
        return loss, {"log_prob": log_prob.detach()}

    def alpha_loss(self, log_prob: torch.Tensor, tensordict: TensorDictBase | None = None) -> torch.Tensor:
        """``-log_alpha (log pi + target_entropy)`` averaged over members ``[N, batch] -> [batch]``,
        then reduced over the batch (``reduction``)."""
        return self._reduce_loss((-self.log_alpha * (log_prob + self.target_entropy)).mean(0), tensordict=tensordict)

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Return ``loss_actor``, ``loss_qvalue``, ``loss_alpha`` and the detached ``alpha``, ``entropy``."""
        loss_qvalue, _ = self.qvalue_loss(tensordict)
        loss_actor, metadata = self.actor_loss(tensordict)
        log_prob = metadata["log_prob"]
        losses = {
            "loss_actor": loss_actor,
            "loss_qvalue": loss_qvalue,
            "loss_alpha": self.alpha_loss(log_prob, tensordict),
        }
        if self.reduction == "none":
            return TensorDict(losses, batch_size=tensordict.batch_size)
        return TensorDict({**losses, "alpha": self._alpha, "entropy": -log_prob.mean()}, batch_size=[])


class _MomentMatchedParams(TensorDictModuleBase):
    """Run the N members' distribution-parameter nets and write the moment-matched loc and scale."""

    def __init__(self, actor: ProbabilisticTensorDictSequential, params: TensorDictParams, deactivate_vmap: bool):
        super().__init__()
        dist_keys = list(actor.module[-1].in_keys)
        if len(dist_keys) != 2:
            raise ValueError(f"Off2OnPolicy needs a (loc, scale) distribution, the actor's reads {dist_keys}.")
        self.params_module = actor_params_module(actor)
        self.params = params
        self.in_keys = list(self.params_module.in_keys)
        self.out_keys = dist_keys
        self._vmapped = _vmap_func(self.params_module, (None, 0), randomness="error", pseudo_vmap=deactivate_vmap)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        loc_key, scale_key = self.out_keys
        members = self._vmapped(tensordict.select(*self.in_keys, strict=False), self.params)  # [N, *batch]
        loc, scale = moment_match(members.get(loc_key), members.get(scale_key), dim=0)  # [*batch, act]
        return tensordict.set(loc_key, loc).set(scale_key, scale)


class Off2OnPolicy(ProbabilisticActor):
    r"""The Off2On ensemble policy: one Gaussian moment-matched to the N members', then squashed.

    With member k's pre-tanh Gaussian N(mu_k, sigma_k^2) (the ``loc``/``scale`` a
    ``TanhNormal`` actor outputs)::

        mu = mean_k mu_k,   sigma^2 = mean_k (sigma_k^2 + mu_k^2) - mu^2,   a = tanh(N(mu, sigma^2))

    Matching happens in pre-tanh space (as the Off2On reference code, whose members are
    tanh-Gaussian policies); the squashing, bounds and sampling are the members' own
    distribution module's (class, kwargs, default interaction type).

    Args:
        actor_network: the members' actor module (e.g. ``loss.actor_network``).
        actor_params: the members' stacked parameters ``[N, ...]`` (e.g.
            ``loss.actor_network_params``; shared, not copied).
        deactivate_vmap: loop instead of ``torch.vmap`` over the members.
    """

    def __init__(
        self,
        actor_network: ProbabilisticTensorDictSequential,
        actor_params: TensorDictParams,
        *,
        deactivate_vmap: bool = False,
    ) -> None:
        check_probabilistic_actor(actor_network)
        if actor_params.ndim != 1:
            raise ValueError(f"actor_params must be stacked [N, ...], got batch {actor_params.batch_size}.")
        dist_module = actor_network.module[-1]
        sample_keys = list(actor_network.dist_sample_keys)
        spec = getattr(actor_network, "spec", None)
        if isinstance(spec, Composite):  # the members' spec also covers loc, scale and log-prob
            spec = Composite({key: spec[key] for key in sample_keys})
        super().__init__(
            module=_MomentMatchedParams(actor_network, actor_params, deactivate_vmap),
            in_keys=list(dist_module.in_keys),
            out_keys=sample_keys,
            spec=spec,
            distribution_class=dist_module.distribution_class,
            distribution_kwargs=dist_module.distribution_kwargs,
            return_log_prob=dist_module.return_log_prob,
            default_interaction_type=dist_module.default_interaction_type,
        )

    @classmethod
    def from_loss(cls, loss: Off2OnLoss, **kwargs) -> Off2OnPolicy:
        """The ensemble policy of ``loss``'s actors (parameters shared with the loss)."""
        return cls(loss.actor_network, loss.actor_network_params, **kwargs)


class DensityRatioLoss(LossModule):
    r"""Train w(s, a) ~ d_online(s, a) / d_offline(s, a) with the Jensen-Shannon f-divergence bound.

    With f(y) = y log y - (1 + y) log((1 + y) / 2), f'(w) = log(2w / (1 + w)) and
    f*(f'(w)) = -log(2 / (1 + w)); the variational bound is maximised by the density ratio::

        loss_density_ratio = mean_offline[ -log(2 / (w + 1) + eps) ] - mean_online[ log(2 w / (w + 1) + eps) ]

    (eps = 1e-10, as the Off2On reference code). The batch mixes both sources; the boolean
    ``is_online`` entry (``[batch]`` or ``[batch, 1]``) says which is which, so the data side
    must write it. ``density_network`` must output w > 0 (e.g. a softplus last layer) under
    ``tensor_keys.density_ratio``.

    ``forward`` returns ``loss_density_ratio`` and the detached means ``w_online``, ``w_offline``.
    """

    @dataclass
    class _AcceptedKeys:
        """Keys: ``is_online`` (source flag, default ``"is_online"``), ``density_ratio``
        (the network's output, default ``"density_ratio"``)."""

        is_online: NestedKey = "is_online"
        density_ratio: NestedKey = "density_ratio"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    out_keys = ["loss_density_ratio", "w_online", "w_offline"]
    EPS = 1e-10

    density_network: TensorDictModule
    density_network_params: TensorDictParams
    target_density_network_params: TensorDictParams

    def __init__(self, density_network: TensorDictModule) -> None:
        super().__init__()
        self.convert_to_functional(density_network, "density_network", create_target_params=False)

    @property
    def in_keys(self) -> list[NestedKey]:
        return [*self.density_network.in_keys, self.tensor_keys.is_online]

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        """No value estimator: nothing to forward."""

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """The JS density-ratio loss on a mixed offline/online batch."""
        is_online = tensordict.get(self.tensor_keys.is_online, None)
        if is_online is None:
            raise KeyError(
                f"DensityRatioLoss needs a boolean {self.tensor_keys.is_online!r} entry marking online transitions; "
                "write it when sampling the mixed batch (True for online, False for offline)."
            )
        is_online = is_online.reshape(tensordict.shape).bool()  # [batch]
        if is_online.all() or not is_online.any():
            raise ValueError("DensityRatioLoss needs both online and offline transitions in the batch.")
        td = tensordict.select(*self.density_network.in_keys, strict=False)
        with self.density_network_params.to_module(self.density_network, preserve_module_state=False):
            w = self.density_network(td).get(self.tensor_keys.density_ratio).reshape(tensordict.shape)  # [batch]
        w_online, w_offline = w[is_online], w[~is_online]
        f_star_offline = -torch.log(2.0 / (w_offline + 1.0) + self.EPS)
        f_prime_online = torch.log(2.0 * w_online / (w_online + 1.0) + self.EPS)
        return TensorDict(
            {
                "loss_density_ratio": f_star_offline.mean() - f_prime_online.mean(),
                "w_online": w_online.detach().mean(),
                "w_offline": w_offline.detach().mean(),
            },
            batch_size=[],
        )


def balanced_priorities(
    w_online: torch.Tensor,
    w_offline: torch.Tensor,
    temperature: float = 5.0,
    clamp: tuple[float, float] = (1e-3, 1e3),
) -> torch.Tensor:
    r"""Off2On replay priorities: ``w^(1/T) / mean(w_off^(1/T))``, clamped to ``[1e-3, 1e3]``.

    Args:
        w_online: density ratios of the transitions to prioritise (any shape).
        w_offline: density ratios of a batch of offline transitions (the normaliser).
        temperature: T (Off2On: 5).
        clamp: (min, max) of the priorities.

    Returns:
        priorities with the shape of ``w_online``.
    """
    if temperature <= 0:
        raise ValueError(f"temperature must be > 0, got {temperature}.")
    if w_offline.numel() == 0:
        raise ValueError("w_offline is empty: the priorities are normalised by offline density ratios.")
    normaliser = w_offline.pow(1.0 / temperature).mean()
    return (w_online.pow(1.0 / temperature) / normaliser).clamp(*clamp)
