"""Cal-QL: calibrated conservative Q-learning (Nakamoto et al., 2023) on top of TorchRL's CQLLoss."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import dispatch
from tensordict.utils import NestedKey
from torchrl.objectives import CQLLoss
from torchrl.objectives.value.functional import reward2go


def discounted_returns_to_go(reward: torch.Tensor, done: torch.Tensor, gamma: float) -> torch.Tensor:
    r"""Discounted Monte-Carlo return-to-go of every transition of a flat TED dataset.

    ``G_t = r_t + gamma * (1 - done_t) * G_{t+1}``: the sum restarts after every
    ``done`` (terminated or truncated), and the last transition closes an episode
    whether or not it is flagged. This is the ``V_mu`` that Cal-QL reads from
    ``"mc_return"``; store it next to the dataset (e.g. ``td["mc_return"] =
    discounted_returns_to_go(td["next", "reward"], td["next", "done"], 0.99)``).

    Computed by :func:`torchrl.objectives.value.functional.reward2go`, which drops
    discount factors below 1e-7 (gamma = 0.99: terms beyond ~1600 steps).

    Departure from CORL: CORL replaces the return of an AntMaze trajectory that never
    reaches the goal by ``r / (1 - gamma)`` (the infinite-horizon value of a constant
    reward); here every trajectory gets its plain truncated sum.

    Args:
        reward: ``[T]`` or ``[T, 1]`` rewards in dataset order (``("next", "reward")``).
        done: same shape, True on the last transition of each episode (``("next", "done")``).
        gamma: discount in [0, 1].

    Returns:
        the returns-to-go, with the shape of ``reward``.
    """
    if reward.shape != done.shape:
        raise ValueError(
            f"reward and done must have the same shape, got {tuple(reward.shape)} and {tuple(done.shape)}; "
            "pass td['next', 'reward'] and td['next', 'done'] of the same dataset."
        )
    if reward.ndim not in (1, 2) or (reward.ndim == 2 and reward.shape[-1] != 1):
        raise ValueError(f"expected a flat dataset of shape [T] or [T, 1], got {tuple(reward.shape)}.")
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}.")
    if gamma == 0.0:
        # torchrl 0.15's reward2go raises an IndexError for gamma = 0 (a one-term series).
        return reward.clone()
    column = reward.reshape(-1, 1).float()  # [T, 1]
    done = done.reshape(-1, 1).bool().clone()  # [T, 1]
    done[-1] = True
    return reward2go(column, done, gamma, time_dim=-2).reshape(reward.shape)


class CalQLLoss(CQLLoss):
    r"""Cal-QL: CQL whose push-down term is calibrated by the behaviour policy's Monte-Carlo return.

    Identical to :class:`~torchrl.objectives.CQLLoss` except in the conservative term:
    the Q-values of the policy's actions (at s, and of pi(.|s') evaluated at s) are
    replaced by ``max(Q(s, a_pi), V_mu(s))`` before the log-sum-exp, so the regulariser
    never pushes Q below the value of the data-collecting policy::

        push_down = T * logsumexp_j( [ Q(s, a_rand_j) - log U,
                                        max(Q(s, a'_j), V_mu(s)) - log pi(a'_j | s'),
                                        max(Q(s, a_j),  V_mu(s)) - log pi(a_j | s) ] / T )
        loss_cql  = sum_k  min_q_weight * ( push_down_k - Q_k(s, a_data) )

    ``V_mu(s)`` is read from ``tensor_keys.mc_return`` (default ``"mc_return"``, shape
    ``[batch]`` or ``[batch, 1]``): the discounted return-to-go of the dataset trajectory
    (:func:`discounted_returns_to_go`). Online transitions have no such return: give
    them 0 (docs/method.md and the Cal-QL paper's online phase) or ``-inf``, which switches the
    bound off for that sample and leaves plain CQL.

    Defaults follow CORL's Cal-QL: ``min_q_weight = 5`` (CORL's ``cql_alpha``) and 10
    sampled actions (``num_random``). All other arguments are :class:`CQLLoss`'s.

    ``forward`` returns CQLLoss's entries plus ``calql_bound_rate``: the fraction of policy
    Q-values the bound lifted (CORL's ``bound_rate``), detached.
    """

    @dataclass
    class _AcceptedKeys(CQLLoss._AcceptedKeys):
        """CQLLoss's keys plus ``mc_return`` (V_mu, default ``"mc_return"``) and
        ``bound_rate`` (where the per-sample bound rate is written, default ``"calql_bound_rate"``)."""

        mc_return: NestedKey = "mc_return"
        bound_rate: NestedKey = "calql_bound_rate"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys

    def __init__(self, actor_network, qvalue_network, *, min_q_weight: float = 5.0, num_random: int = 10, **kwargs):
        super().__init__(actor_network, qvalue_network, min_q_weight=min_q_weight, num_random=num_random, **kwargs)

    @property
    def in_keys(self):
        return [*super().in_keys, self.tensor_keys.mc_return]

    @property
    def out_keys(self):
        return [*super().out_keys, "calql_bound_rate"]

    @out_keys.setter
    def out_keys(self, values):
        self._out_keys = values

    def _mc_return(self, tensordict: TensorDictBase) -> torch.Tensor:
        key = self.tensor_keys.mc_return
        mc_return = tensordict.get(key, None)
        if mc_return is None:
            raise KeyError(
                f"CalQLLoss needs the Monte-Carlo return-to-go under {key!r}. Compute it for the dataset with "
                "discounted_returns_to_go(td['next', 'reward'], td['next', 'done'], gamma), give online "
                "transitions 0 (or -inf to disable the bound), or remap the key with set_keys(mc_return=...)."
            )
        if mc_return.shape not in (tensordict.shape, (*tensordict.shape, 1)):
            raise ValueError(
                f"{key!r} must have shape {tuple(tensordict.shape)} or {(*tensordict.shape, 1)}, "
                f"got {tuple(mc_return.shape)}."
            )
        return mc_return.reshape(tensordict.shape)

    def cql_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """The conservative term with the Cal-QL lower bound (call after ``q_loss``, as in CQLLoss)."""
        if tensordict.ndim != 1:
            raise ValueError(f"CalQLLoss expects a flat batch of transitions, got batch size {tensordict.shape}.")
        pred_q = torch.stack(
            [tensordict.get(self.tensor_keys.pred_q1), tensordict.get(self.tensor_keys.pred_q2)]
        ).squeeze(-1)  # [2, batch]
        bound = self._mc_return(tensordict).unsqueeze(-1)  # [batch, 1]
        batch, n = tensordict.shape[0], self.num_random

        action_dim = tensordict.get(self.tensor_keys.action).shape[-1]
        # same random-number order as CQLLoss.cql_loss: uniform actions, then pi(.|s), then pi(.|s')
        random_action = pred_q.new_empty(batch * n, action_dim).uniform_(-1, 1)  # [batch*n, act]
        curr_td, curr_log_pi = self._get_policy_actions(tensordict.copy(), self.actor_network_params, n)  # [batch*n]
        next_td, next_log_pi = self._get_policy_actions(tensordict.get("next").copy(), self.actor_network_params, n)
        random_td = curr_td.clone(False).set(self.tensor_keys.action, random_action)
        next_at_curr_td = curr_td.clone(False).set(self.tensor_keys.action, next_td.get(self.tensor_keys.action))
        stacked = torch.stack([random_td, curr_td, next_at_curr_td], 0)  # [3, batch*n]
        q = self._vmap_qvalue_networkN0(stacked, self.qvalue_network_params).get(self.tensor_keys.state_action_value)
        q_random, q_curr, q_next = q.squeeze(-1).unflatten(-1, (batch, n)).unbind(1)  # 3 x [2, batch, n]

        bound_rate = ((q_curr < bound).float().mean((0, 2)) + (q_next < bound).float().mean((0, 2))) / 2  # [batch]
        q_curr = torch.maximum(q_curr, bound)
        q_next = torch.maximum(q_next, bound)

        random_density = np.log(0.5**action_dim)
        sampled_q = torch.cat(
            [
                q_random - random_density,
                q_next - next_log_pi.detach().view(batch, n),
                q_curr - curr_log_pi.detach().view(batch, n),
            ],
            -1,
        )  # [2, batch, 3n]
        push_down = torch.logsumexp(sampled_q / self.temperature, dim=-1) * self.temperature  # [2, batch]
        cql = self.min_q_weight * (push_down - pred_q)  # [2, batch]
        tensordict.set(self.tensor_keys.cql_q1_loss, cql[0])
        tensordict.set(self.tensor_keys.cql_q2_loss, cql[1])
        tensordict.set(self.tensor_keys.bound_rate, bound_rate.detach())
        cql_q_loss = cql.sum(0)  # [batch]
        if self.with_lagrange:
            cql_q_loss = self._alpha_prime.detach() * (cql_q_loss - 2 * self.target_action_gap)
        cql_q_loss = self._reduce_loss(
            cql_q_loss, tensordict=tensordict, weights=self._maybe_get_priority_weight(tensordict)
        )
        return cql_q_loss, {}

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """CQLLoss's output plus the detached ``calql_bound_rate``."""
        out = super().forward(tensordict)
        rate = tensordict.get(self.tensor_keys.bound_rate)
        out.set("calql_bound_rate", rate if self.reduction == "none" else rate.mean())
        return out
