"""WSRL's loss (Zhou et al., 2025): Cal-QL on RLPD's LayerNorm critic ensemble, then plain SAC on it.

WSRL pre-trains Cal-QL on an ensemble of LayerNorm critics whose TD target is the minimum of a random
subset (its ``--use_redq``) and fine-tunes the same networks with SAC, the conservative term off. The
ensemble SAC is TorchRL's :class:`~torchrl.objectives.REDQLoss` (this project's RLPD); the Cal-QL term is
:class:`~torchrl_esr.objectives.calql.CalQLLoss`'s, for every member.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import dispatch
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules.distributions.utils import rsample_and_log_prob
from torchrl.objectives import REDQLoss
from torchrl.objectives.utils import _vmap_func

__all__ = ["CalQLEnsembleLoss"]


class CalQLEnsembleLoss(REDQLoss):
    r""":class:`~torchrl.objectives.REDQLoss` plus Cal-QL's calibrated conservative term while ``conservative``.

    For every critic k, with ``num_random`` actions per state (uniform, ``pi(.|s)`` and ``pi(.|s')``, all
    scored at s) and ``V_mu(s)`` the dataset's Monte-Carlo return-to-go (``"mc_return"``)::

        push_down_k = T logsumexp_j([Q_k(s, a_rand_j) - log U, max(Q_k(s, a'_j), V_mu) - log pi(a'_j|s'),
                                     max(Q_k(s, a_j), V_mu) - log pi(a_j|s)] / T)
        loss_cql    = mean_{k, batch} min_q_weight (push_down_k - Q_k(s, a_data))

    (a mean over members, as REDQLoss's TD loss). ``conservative = False`` (WSRL's online phase) leaves
    REDQLoss alone, and ``loss_cql`` is 0 without a graph.

    Args:
        *args, **kwargs: :class:`~torchrl.objectives.REDQLoss`'s.
        min_q_weight: Cal-QL's alpha (CORL: 5).
        num_random: sampled actions per state of each kind (CORL: 10).
        cql_temperature: T of the log-sum-exp.
    """

    def __init__(self, *args, min_q_weight: float = 5.0, num_random: int = 10, cql_temperature: float = 1.0, **kwargs):
        super().__init__(*args, **kwargs)
        self.min_q_weight, self.num_random, self.cql_temperature = min_q_weight, num_random, cql_temperature
        self.conservative = True
        self._vmap_qvalue_networkN0 = _vmap_func(
            self.qvalue_network, (None, 0), randomness=self.vmap_randomness, pseudo_vmap=self.deactivate_vmap
        )

    def _policy_actions(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``num_random`` draws of pi per state, without gradient: ``[B * n, A], [B * n]``."""
        repeated = TensorDict({"observation": observation.repeat_interleave(self.num_random, 0)}, [])
        repeated.batch_size = repeated["observation"].shape[:1]
        with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
            return rsample_and_log_prob(self.actor_network.get_dist(repeated))

    def cql_loss(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The conservative term (a scalar)."""
        observation = tensordict.get("observation")  # [B, S]
        action = tensordict.get(self.tensor_keys.action)  # [B, A]
        batch, n, action_dim = observation.shape[0], self.num_random, action.shape[-1]
        bound = tensordict.get("mc_return").reshape(batch, 1)  # [B, 1]
        random_action = action.new_empty(batch * n, action_dim).uniform_(-1, 1)  # [B*n, A]
        curr_action, curr_log_pi = self._policy_actions(observation)
        next_action, next_log_pi = self._policy_actions(tensordict.get(("next", "observation")))
        states = observation.repeat_interleave(n, 0)  # [B*n, S]
        sampled = TensorDict(
            {
                "observation": states.expand(3, *states.shape),
                "action": torch.stack([random_action, curr_action, next_action]),
            },
            [3, batch * n],
        )
        params = self.qvalue_network_params
        q = self._vmap_qvalue_networkN0(sampled, params).get(self.tensor_keys.state_action_value)  # [N, 3, B*n, 1]
        q_random, q_curr, q_next = q.squeeze(-1).unflatten(-1, (batch, n)).unbind(1)  # 3 x [N, B, n]
        q_curr, q_next = torch.maximum(q_curr, bound), torch.maximum(q_next, bound)
        stacked = torch.cat(
            [
                q_random - math.log(0.5**action_dim),
                q_next - next_log_pi.view(batch, n),
                q_curr - curr_log_pi.view(batch, n),
            ],
            -1,
        )  # [N, B, 3n]
        push_down = torch.logsumexp(stacked / self.cql_temperature, dim=-1) * self.cql_temperature  # [N, B]
        data = tensordict.select("observation", self.tensor_keys.action)
        q_data = self._vmap_qvalue_networkN0(data, params).get(self.tensor_keys.state_action_value).squeeze(-1)
        return (self.min_q_weight * (push_down - q_data)).mean()  # over [N, B]

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """REDQLoss's output plus ``loss_cql``."""
        out = super().forward(tensordict)
        out.set("loss_cql", self.cql_loss(tensordict) if self.conservative else out["loss_qvalue"].new_zeros(()))
        return out
