"""Methods without offline pre-training: SAC from scratch on M_j and RLPD.

Both have no offline phase (``SACConfig.pretrains``, which the start-up checks read too), so the
recipe skips it. SAC learns from online transitions only; RLPD samples 50/50 from the offline data
and the online buffer (``finetune_data: symmetric`` in ``algo/rlpd.yaml``).
"""

from __future__ import annotations

from torchrl.objectives import REDQLoss, SACLoss

from torchrl_esr.config.schema import RLPDConfig, SACConfig, WSRLConfig
from torchrl_esr.train.agent import Agent, AgentSpec, LossAgent
from torchrl_esr.train.baselines.base import target_entropy
from torchrl_esr.train.baselines.networks import make_critics, make_sac_actor

# RLPD tunes alpha without bounds; REDQLoss clamps log-alpha to [min, max] (REDQ's 0.1, 10).
_UNBOUNDED_ALPHA = {"min_alpha": 1e-8, "max_alpha": 1e8}


def critic_ensemble_loss_kwargs(algo: RLPDConfig | WSRLConfig, spec: AgentSpec) -> dict:
    """:class:`~torchrl.objectives.REDQLoss`'s arguments for ``num_members`` LayerNorm critics whose TD
    target is the min of ``subsample`` sampled target critics, and a fresh actor (RLPD's, WSRL's), on
    ``spec.device``."""
    return {  # the actor first: its weights are drawn before the critics'
        "actor_network": make_sac_actor(spec),
        "qvalue_network": make_critics(spec, algo.num_members, layer_norm=True),
        "num_qvalue_nets": algo.num_members,
        "sub_sample_len": algo.subsample,
        "loss_function": "l2",
        "alpha_init": algo.alpha_init,
        "target_entropy": target_entropy(algo.target_entropy, spec.action_dim),
        **_UNBOUNDED_ALPHA,
    }


class FromScratchAgent(LossAgent):
    """A LossAgent with no offline phase."""

    pretrains = SACConfig.pretrains  # False, for SAC and RLPD


def _sac_agent(algo: SACConfig, spec: AgentSpec) -> Agent:
    loss = SACLoss(
        make_sac_actor(spec),
        make_critics(spec, 2),
        num_qvalue_nets=2,
        loss_function="l2",
        alpha_init=algo.alpha_init,
        target_entropy=target_entropy(algo.target_entropy, spec.action_dim),
    )
    loss.make_value_estimator(gamma=algo.gamma)
    return FromScratchAgent(loss, loss.actor_network, lr=algo.lr, tau=algo.tau, compile=spec.compile)


def _rlpd_agent(algo: RLPDConfig, spec: AgentSpec) -> Agent:
    """RLPD: SAC with ``num_members`` LayerNorm critics, TD target = min of ``subsample`` sampled
    target critics, actor on the mean of all critics (TorchRL's REDQLoss does exactly this)."""
    loss = REDQLoss(**critic_ensemble_loss_kwargs(algo, spec))
    loss.select_out_keys("loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy")
    loss.make_value_estimator(gamma=algo.gamma)
    return FromScratchAgent(loss, loss.actor_network, lr=algo.lr, tau=algo.tau, compile=spec.compile)


__all__ = ["FromScratchAgent"]
