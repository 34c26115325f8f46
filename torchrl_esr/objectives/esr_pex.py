"""ESR-O2O with policy expansion (PEX's policy set on ESR's Q heads; docs/method.md section 2.11).

At the switch the pre-trained actor is frozen as pi_0 and the loss's actor becomes pi_1 (fresh or a copy
of pi_0). The agent acts with :class:`ESRPEXPolicy`, and the TD targets draw a' from the same composite
policy (:meth:`PolicyExpansionESRLoss._next_actions`); pi_1 is trained by ESR's actor loss. The choice
between a_0 ~ pi_0 and a_1 ~ pi_1 is PEX's (:func:`~torchrl_esr.objectives.pex.expansion_choice`) on
the value ESR's actor maximises: the minimum over the Q heads on psi.
"""

from __future__ import annotations

import copy

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import Tensor
from torchrl.envs.utils import ExplorationType, exploration_type

from torchrl_esr.modules.actor import tanh_normal_network, tanh_normal_rsample
from torchrl_esr.objectives.esr import ESRLoss
from torchrl_esr.objectives.pex import expand_choice, expansion_choice

__all__ = ["ESRPEXPolicy", "PolicyExpansionESRLoss"]


class PolicyExpansionESRLoss(ESRLoss):
    """:class:`ESRLoss` whose TD targets, once :meth:`expand` has frozen pi_0 (at the switch), take a' from
    the policy set {pi_0, pi_1}:

    .. code-block:: text

        a'_0 ~ pi_0(.|s'),  a'_1 ~ pi_1(.|s')
        p     = softmax(inv_temperature * [V(s', a'_0), V(s', a'_1)]),   V = min_k Q_k(psi_k(s', .))
        w     ~ Categorical(p);   a' = a'_w,   log pi(a'|s') = log pi_w(a'_w|s')

    V is the value ESR's actor maximises (the heads' lower confidence bound, :meth:`expansion_value`),
    evaluated with the online heads, as the acting policy :class:`ESRPEXPolicy` does. Everything else,
    pi_1's actor loss included, is :class:`ESRLoss`'s. Until :meth:`expand` the loss and its state dict
    are :class:`ESRLoss`'s, so it pre-trains exactly as the paper's method and shares its pre-training.

    Args:
        *args, **kwargs: those of :class:`ESRLoss` (a tanh-normal actor).
        inv_temperature: the softmax's inverse temperature (PEX: 10).
    """

    def __init__(self, *args, inv_temperature: float, **kwargs):
        if inv_temperature < 0:
            raise ValueError(f"inv_temperature must be >= 0, got {inv_temperature}.")
        super().__init__(*args, **kwargs)
        if self._actor_net is None:
            raise ValueError("Policy expansion samples pi_0 on plain tensors: it needs a tanh-normal actor.")
        self.inv_temperature = inv_temperature
        self.offline_actor: TensorDictModuleBase | None = None
        self._offline_net = None  # pi_0's (net, key), found once: finding it reads the bounds on the host

    def expand(self) -> None:
        """The switch: freeze a copy of the current actor as pi_0 (its parameters take no gradient)."""
        self.offline_actor = copy.deepcopy(self.actor_network).requires_grad_(False)
        self._offline_net = tanh_normal_network(self.offline_actor)

    @property
    def expanded(self) -> bool:
        return self.offline_actor is not None

    @torch.no_grad()
    def expansion_value(self, tensordict: TensorDictBase, action: Tensor) -> Tensor:
        """``min_k Q_k(psi_k(s, action))`` on the online networks, ``[B]`` (the mean over psi members of the
        heads' minimum where every head reads every member, as ESR's actor objective)."""
        psi = self._psi((tensordict,), (action,), self.sf_network_params)  # [m, B, d]
        bound = self._heads_bound(self._q(psi, tensordict, self.qvalue_network_params))  # [(m,) B]
        return bound.mean(0) if self.variant.head_inputs == "all" else bound

    def sample_offline(self, tensordict: TensorDictBase) -> tuple[Tensor, Tensor]:
        """``a_0 ~ pi_0(.|s)`` and ``log pi_0(a_0|s)``: ``[B, A], [B]``."""
        net, key = self._offline_net
        loc, scale = net(tensordict.get(key))  # [B, A] each
        return tanh_normal_rsample(loc, scale, torch.randn_like(loc))

    def choose(
        self, tensordict: TensorDictBase, action_0: Tensor, action_1: Tensor, *, sample: bool
    ) -> tuple[Tensor, Tensor]:
        """PEX's choice between ``action_0`` and ``action_1`` on ``tensordict``'s states: probabilities
        ``[B, 2]`` and the choice ``[B]``."""
        values = torch.stack(
            [self.expansion_value(tensordict, action_0), self.expansion_value(tensordict, action_1)], -1
        )  # [B, 2]
        return expansion_choice(values, self.inv_temperature, sample=sample)

    def _next_actions(self, next_tensordict: TensorDictBase, action: Tensor, log_prob: Tensor) -> tuple[Tensor, Tensor]:
        if not self.expanded:
            return action, log_prob
        with torch.no_grad():
            action_0, log_prob_0 = self.sample_offline(next_tensordict)  # [B, A], [B]
            _, choice = self.choose(next_tensordict, action_0, action, sample=True)  # [B]
        return expand_choice(choice, action_0, action), expand_choice(choice, log_prob_0, log_prob)


class ESRPEXPolicy(TensorDictModuleBase):
    """Act with the policy set {pi_0, pi_1} of a :class:`PolicyExpansionESRLoss` (after its switch).

    Exploring, ``a_0 ~ pi_0``, ``a_1 ~ pi_1`` and ``w ~ softmax(inv_temperature * [V(s, a_0), V(s, a_1)])``;
    under deterministic exploration (evaluation) the two modes and ``argmax``. Writes ``action``,
    ``pex_probs`` ``[*batch, 2]`` and ``pex_choice`` ``[*batch]`` (0: pi_0), as
    :class:`~torchrl_esr.objectives.pex.PEXPolicy`.
    """

    def __init__(self, loss: PolicyExpansionESRLoss):
        super().__init__()
        if not loss.expanded:
            raise ValueError("ESRPEXPolicy needs the loss's pi_0: call loss.expand() first.")
        self.loss = [loss]  # not a submodule: the loss's state is the agent's, saved once
        self.action_key = loss.tensor_keys.action
        self.in_keys = list(dict.fromkeys([*loss.actor_network.in_keys, *loss._sf_state_keys, *loss._q_extra_keys]))
        self.out_keys = [self.action_key, "pex_probs", "pex_choice"]

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        loss = self.loss[0]
        deterministic = exploration_type() in (
            ExplorationType.DETERMINISTIC,
            ExplorationType.MODE,
            ExplorationType.MEAN,
        )
        batch = tensordict.batch_size
        obs = tensordict.select(*self.in_keys, strict=False).reshape(-1)  # [B]
        flat = TensorDict({key: obs.get(key) for key in self.in_keys}, batch_size=obs.batch_size)
        net_0, key_0 = loss._offline_net
        net_1, key_1 = loss._actor_net
        loc_0, scale_0 = net_0(flat.get(key_0))  # [B, A] each
        loc_1, scale_1 = net_1(flat.get(key_1))
        draw = torch.zeros_like if deterministic else torch.randn_like  # zero noise: the mode, tanh(loc)
        action_0 = tanh_normal_rsample(loc_0, scale_0, draw(loc_0))[0]  # [B, A]
        action_1 = tanh_normal_rsample(loc_1, scale_1, draw(loc_1))[0]
        probs, choice = loss.choose(flat, action_0, action_1, sample=not deterministic)  # [B, 2], [B]
        action = expand_choice(choice, action_0, action_1)
        return tensordict.update(
            {
                self.action_key: action.reshape(*batch, -1),
                "pex_probs": probs.reshape(*batch, 2),
                "pex_choice": choice.reshape(batch),
            }
        )
