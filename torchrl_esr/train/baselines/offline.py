"""Offline-to-online baselines whose loss is the same in both phases: IQL, CQL, TD3+BC, AWAC, Cal-QL.

Each is TorchRL's loss (IQL, CQL, TD3+BC) or this project's (AWAC, Cal-QL) behind a
:class:`~torchrl_esr.train.agent.LossAgent`; the switch to online keeps the loss and
rebuilds the optimiser. Defaults are in ``recipes/config/algo/<name>.yaml``.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.objectives import CQLLoss, IQLLoss, TD3BCLoss

from torchrl_esr.config.schema import AWACConfig, CQLConfig, IQLConfig, TD3BCConfig
from torchrl_esr.objectives.awac import AWACLoss
from torchrl_esr.train.agent import Agent, AgentSpec, LossAgent, adam, trainable_parameters
from torchrl_esr.train.baselines.base import BaselineAgent, target_entropy
from torchrl_esr.train.baselines.networks import (
    action_spec_on,
    make_critics,
    make_deterministic_actor,
    make_sac_actor,
    make_value,
    with_gaussian_noise,
)


def make_iql_loss(algo: IQLConfig, spec: AgentSpec, loss_class=IQLLoss) -> IQLLoss:
    """IQL (or a subclass, e.g. PEXLoss) on a fresh actor, twin critics and V(s), on ``spec.device``."""
    loss = loss_class(
        make_sac_actor(spec),
        make_critics(spec, 2),
        make_value(spec),
        num_qvalue_nets=2,
        expectile=algo.expectile,
        temperature=algo.temperature,
        loss_function="l2",
    )
    loss.make_value_estimator(gamma=algo.gamma)
    return loss


def _iql_agent(algo: IQLConfig, spec: AgentSpec) -> Agent:
    loss = make_iql_loss(algo, spec)
    return LossAgent(loss, loss.actor_network, lr=algo.lr, tau=algo.tau, compile=spec.compile)


def make_cql_loss(algo: CQLConfig, spec: AgentSpec, loss_class=CQLLoss) -> CQLLoss:
    """CQL (or Cal-QL) on a fresh actor and twin critics on ``spec.device``, its value estimator made."""
    loss = loss_class(
        make_sac_actor(spec),
        make_critics(spec, 2),
        loss_function="l2",
        min_q_weight=algo.min_q_weight,
        num_random=algo.num_random,
        temperature=algo.cql_temperature,
        deterministic_backup=not algo.backup_entropy,
        target_entropy=target_entropy(algo.target_entropy, spec.action_dim),
        with_lagrange=False,
    )
    loss.make_value_estimator(gamma=algo.gamma)
    return loss


class CQLAgent(BaselineAgent):
    """CQL: CQLLoss's actor, critic (TD + conservative term) and temperature losses; its
    ``loss_actor_bc`` (a BC warm-up the recipes do not use) is logged, not trained."""

    name = "cql"
    ignored_losses = ("loss_actor_bc",)


def _cql_agent(algo: CQLConfig, spec: AgentSpec) -> Agent:
    loss = make_cql_loss(algo, spec)
    return CQLAgent(loss, loss.actor_network, lr=algo.lr, tau=algo.tau, compile=spec.compile)


def _awac_agent(algo: AWACConfig, spec: AgentSpec) -> Agent:
    loss = AWACLoss(
        make_sac_actor(spec),
        make_critics(spec, 2),
        awac_lambda=algo.awac_lambda,
        max_weight=algo.max_weight,
    )
    loss.make_value_estimator(gamma=algo.gamma)
    return LossAgent(loss, loss.actor_network, lr=algo.lr, tau=algo.tau, compile=spec.compile)


class TD3BCAgent(LossAgent):
    """TD3+BC: critic every step, actor and targets every ``policy_delay`` steps (TD3's delayed update).

    Acts online with the deterministic actor plus N(0, ``exploration_std``^2) noise; the
    evaluation (deterministic exploration) sees the noiseless actor.
    """

    name = "td3bc"

    def __init__(self, loss: TD3BCLoss, policy, *, lr: float, tau: float, policy_delay: int, compile: bool = False):
        if policy_delay < 1:
            raise ValueError(f"algo.policy_delay must be >= 1, got {policy_delay}.")
        super().__init__(loss, policy, lr=lr, tau=tau, compile=compile)
        self.policy_delay = policy_delay
        self.updates = 0
        self._make_optimizers()

    def _make_optimizers(self) -> None:
        self.optimizer = adam(trainable_parameters(self.loss.qvalue_network_params), self.lr)
        self.actor_optimizer = adam(trainable_parameters(self.loss.actor_network_params), self.lr)

    def _gradient_step(self, batch: TensorDictBase) -> TensorDictBase:
        metrics = self.loss(batch)
        self.optimizer.zero_grad(set_to_none=True)
        self.actor_optimizer.zero_grad(set_to_none=True)
        actor_step = self.updates % self.policy_delay == 0
        (metrics["loss_qvalue"] + metrics["loss_actor"] if actor_step else metrics["loss_qvalue"]).backward()
        self.optimizer.step()
        if actor_step:
            self.actor_optimizer.step()
        return metrics.detach()

    def update(self, batch: TensorDictBase, *, diagnostics: bool = True) -> TensorDictBase:
        metrics = self._step(batch)
        if self.updates % self.policy_delay == 0:
            self.target_updater.step()
        self.updates += 1
        return metrics

    def start_finetuning(self) -> None:
        self._make_optimizers()

    def state_optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"optimizer": self.optimizer, "actor_optimizer": self.actor_optimizer}


def _td3bc_agent(algo: TD3BCConfig, spec: AgentSpec) -> Agent:
    action_spec = action_spec_on(spec.action_dim, spec.device)
    actor = make_deterministic_actor(spec.obs_dim, action_spec, spec.network.actor_cells)
    loss = TD3BCLoss(
        actor,
        make_critics(spec, 2),
        action_spec=action_spec,
        alpha=algo.alpha,
        policy_noise=algo.policy_noise,
        noise_clip=algo.noise_clip,
        loss_function="l2",
    )
    loss.make_value_estimator(gamma=algo.gamma)
    policy = with_gaussian_noise(actor, action_spec, algo.exploration_std)
    return TD3BCAgent(loss, policy, lr=algo.lr, tau=algo.tau, policy_delay=algo.policy_delay, compile=spec.compile)


__all__ = ["CQLAgent", "TD3BCAgent", "make_cql_loss", "make_iql_loss"]
