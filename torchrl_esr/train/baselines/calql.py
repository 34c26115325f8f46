"""Cal-QL (docs/method.md section 5): CQL whose push-down term is bounded below by the data's Monte-Carlo return.

The loss is :class:`~torchrl_esr.objectives.calql.CalQLLoss`; what this module adds is the
data side. Offline batches carry ``mc_return``, the discounted return-to-go of the
dataset trajectory (computed once from ``("next", "done")``, looked up by the sampler's
``index``); online transitions get 0. Fine-tuning batches mix offline and online rows
(50/50 by default, ``finetune_data: symmetric`` in ``algo/calql.yaml``).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import ImmutableDatasetWriter, TensorDictReplayBuffer, TensorStorage

from torchrl_esr.config.schema import CQLConfig
from torchrl_esr.data import FinetuneReplayBuffer, OfflineDataset
from torchrl_esr.data.ted import TRANSITION_KEYS
from torchrl_esr.objectives.calql import CalQLLoss, discounted_returns_to_go
from torchrl_esr.train.agent import Agent, AgentSpec
from torchrl_esr.train.baselines.offline import CQLAgent, make_cql_loss

MC_RETURN = "mc_return"


class WithMCReturn:
    """Offline sampler: ``buffer.sample()`` plus ``mc_return[index]`` of every sampled row."""

    def __init__(self, buffer: TensorDictReplayBuffer, mc_return: torch.Tensor):
        self.buffer = buffer
        self.mc_return = mc_return  # [N, 1]

    def sample(self) -> TensorDictBase:
        batch = self.buffer.sample()
        return batch.set(MC_RETURN, self.mc_return[batch["index"]])


class CalQLFinetuneBuffer:
    """Fine-tuning batches of ``round(offline_fraction * batch_size)`` offline rows with their
    ``mc_return`` and the rest online with ``mc_return = 0`` (all offline while no online data).

    ``extend`` writes to ``online_buffer`` (the buffer the recipe checkpoints).
    """

    def __init__(
        self,
        online_buffer: TensorDictReplayBuffer,
        offline: TensorDictBase,
        *,
        batch_size: int,
        offline_fraction: float,
    ):
        if not 0.0 <= offline_fraction <= 1.0:
            raise ValueError(f"offline_fraction must be in [0, 1], got {offline_fraction}.")
        self.online_buffer = online_buffer
        self._online_reader = TensorDictReplayBuffer(storage=online_buffer.storage)  # sample(n) of any n
        self.offline = TensorDictReplayBuffer(storage=TensorStorage(offline), writer=ImmutableDatasetWriter())
        self.batch_size = batch_size
        self.offline_fraction = offline_fraction

    def extend(self, data: TensorDictBase) -> torch.Tensor:
        return self.online_buffer.extend(data)

    def sample(self, batch_size: int | None = None) -> TensorDictBase:
        batch_size = batch_size or self.batch_size
        online_rows = len(self.online_buffer)
        n_offline = round(self.offline_fraction * batch_size) if online_rows else batch_size
        parts = []
        if n_offline:
            parts.append(self.offline.sample(n_offline).exclude("index"))
        if n_offline < batch_size:
            online = self._online_reader.sample(batch_size - n_offline).exclude("index")
            parts.append(online.set(MC_RETURN, torch.zeros(online.shape[0], 1, device=online.device)))
        return torch.cat(parts, 0)

    def __len__(self) -> int:
        return len(self.online_buffer) + (len(self.offline) if self.offline_fraction > 0 else 0)


class CalQLAgent(CQLAgent):
    """Cal-QL: :class:`CalQLLoss` trained on batches that carry ``mc_return`` in both phases."""

    name = "calql"

    def __init__(self, loss: CalQLLoss, *, gamma: float, lr: float, tau: float, compile: bool = False):
        super().__init__(loss, loss.actor_network, lr=lr, tau=tau, compile=compile)
        self.gamma = gamma

    def prepare_buffers(
        self, offline_data: OfflineDataset, offline_buffer, finetune_buffer: FinetuneReplayBuffer
    ) -> tuple:
        """Offline batches with their Monte-Carlo returns; fine-tuning batches mixed as the recipe's."""
        if finetune_buffer.mode == "relabeled":
            raise ValueError(
                "Cal-QL's Monte-Carlo bound needs the returns of the rewards it trains on; relabeled offline "
                "rewards are not supported. Use finetune.data=symmetric (the Cal-QL default) or online."
            )
        data = offline_data.data
        mc_return = discounted_returns_to_go(data["next", "reward"], data["next", "done"], self.gamma)  # [N, 1]
        offline = (
            data.select(*TRANSITION_KEYS).set(MC_RETURN, mc_return).to(finetune_buffer.online_buffer.storage.device)
        )
        return (
            WithMCReturn(offline_buffer, mc_return.to(offline.device)),
            CalQLFinetuneBuffer(
                finetune_buffer.online_buffer,
                offline,
                batch_size=finetune_buffer.batch_size,
                offline_fraction=finetune_buffer.offline_fraction,
            ),
        )


def _calql_agent(algo: CQLConfig, spec: AgentSpec) -> Agent:
    loss = make_cql_loss(algo, spec, loss_class=CalQLLoss)
    return CalQLAgent(loss, gamma=algo.gamma, lr=algo.lr, tau=algo.tau, compile=spec.compile)


__all__ = ["CalQLAgent", "CalQLFinetuneBuffer", "WithMCReturn"]
