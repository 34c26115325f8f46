"""WSRL (docs/method.md section 5): Cal-QL pre-training on a LayerNorm critic ensemble, a warm-up of the
pre-trained policy, then online-only SAC on the same networks at a high critic update-to-data ratio.

The warm-up is the pipeline's (``algo.warmup_frames``, ``docs/method.md`` section 2.11); what this module
adds is WSRL's online update: each call makes ``critic_updates`` critic steps (each followed by the target
update) on consecutive minibatches of one batch of ``critic_updates x batch_size`` online transitions, then
one actor and temperature step on the whole batch, as WSRL's ``update_high_utd`` does.
"""

from __future__ import annotations

import warnings

from tensordict import TensorDictBase

from torchrl_esr.config.schema import WSRLConfig
from torchrl_esr.data import FinetuneReplayBuffer, OfflineDataset
from torchrl_esr.objectives.calql import discounted_returns_to_go
from torchrl_esr.objectives.wsrl import CalQLEnsembleLoss
from torchrl_esr.train.agent import Agent, AgentSpec, LossAgent, descend
from torchrl_esr.train.baselines.calql import WithMCReturn
from torchrl_esr.train.baselines.online import critic_ensemble_loss_kwargs

__all__ = ["Minibatches", "WSRLAgent"]


class Minibatches:
    """The fine-tuning buffer, sampled ``factor`` batches at a time (one batch of ``factor x batch_size``)."""

    def __init__(self, buffer: FinetuneReplayBuffer, factor: int):
        self.buffer, self.factor = buffer, factor

    def extend(self, data: TensorDictBase):
        return self.buffer.extend(data)

    def sample(self) -> TensorDictBase:
        with warnings.catch_warnings():  # the reader's batch size is the run's; this one is factor times it
            warnings.filterwarnings("ignore", message="Got conflicting batch_sizes", category=UserWarning)
            return self.buffer.sample(self.factor * self.buffer.batch_size)

    def __len__(self) -> int:
        return len(self.buffer)


class WSRLAgent(LossAgent):
    """WSRL on :class:`~torchrl_esr.objectives.wsrl.CalQLEnsembleLoss`: Cal-QL offline, SAC online.

    Args:
        loss: the loss (its value estimator made).
        gamma: the discount of the Monte-Carlo returns.
        critic_updates: critic steps per actor step online (WSRL: 4).
        lr, tau, compile: :class:`~torchrl_esr.train.agent.LossAgent`'s.
    """

    name = "wsrl"

    def __init__(
        self, loss: CalQLEnsembleLoss, *, gamma: float, critic_updates: int, lr: float, tau: float, compile=False
    ):
        if critic_updates < 1:
            raise ValueError(f"critic_updates must be >= 1, got {critic_updates}.")
        super().__init__(loss, loss.actor_network, lr=lr, tau=tau, compile=compile)
        self.gamma, self.critic_updates = gamma, critic_updates

    def prepare_buffers(self, offline_data: OfflineDataset, offline_buffer, finetune_buffer) -> tuple:
        """Offline batches with their Monte-Carlo returns; online, the online transitions only (no offline
        data retained), ``critic_updates`` batches at a time."""
        if finetune_buffer.mode != "online":
            raise ValueError(
                f"WSRL fine-tunes on online data only (it retains no offline data), got finetune.data="
                f"{finetune_buffer.mode}. Fix: finetune.data=auto (algo/wsrl.yaml says online) or online."
            )
        data = offline_data.data
        mc_return = discounted_returns_to_go(data["next", "reward"], data["next", "done"], self.gamma)  # [N, 1]
        return WithMCReturn(offline_buffer, mc_return), Minibatches(finetune_buffer, self.critic_updates)

    def start_finetuning(self) -> None:
        """The conservative term off; a fresh Adam."""
        self.loss.conservative = False
        super().start_finetuning()

    def update(self, batch: TensorDictBase, *, diagnostics: bool = True) -> TensorDictBase:
        if self.loss.conservative:  # offline: one Cal-QL step on the sum of the losses
            return super().update(batch, diagnostics=diagnostics)
        for minibatch in batch.split(batch.shape[0] // self.critic_updates):
            metrics = self.loss(minibatch)
            descend(metrics["loss_qvalue"], self.optimizer)  # the actor and alpha get no gradient from it
            self.target_updater.step()
        metrics = self.loss(batch)
        descend(metrics["loss_actor"] + metrics["loss_alpha"], self.optimizer)  # critics: detached in REDQLoss
        return metrics.detach()


def _wsrl_agent(algo: WSRLConfig, spec: AgentSpec) -> Agent:
    loss = CalQLEnsembleLoss(
        **critic_ensemble_loss_kwargs(algo, spec),
        min_q_weight=algo.min_q_weight,
        num_random=algo.num_random,
        cql_temperature=algo.cql_temperature,
    )
    loss.make_value_estimator(gamma=algo.gamma)
    return WSRLAgent(
        loss, gamma=algo.gamma, critic_updates=algo.critic_updates, lr=algo.lr, tau=algo.tau, compile=spec.compile
    )
