"""Off2On (Lee et al., 2021): N CQL-pre-trained agents, fine-tuned with plain SAC on balanced replay.

- Offline: ``num_members`` CQL agents (actor + twin Q each). Departure from docs/method.md /
  the paper, for the time budget: the N members are trained jointly, each by its own
  CQLLoss with its own initialisation, on the same batches (the paper runs N separate
  pre-trainings). Offline evaluation acts with the members' moment-matched policy.
- Online: :class:`~torchrl_esr.objectives.off2on.Off2OnLoss` (SAC, no CQL term) from the
  pre-trained pairs, acting with :class:`~torchrl_esr.objectives.off2on.Off2OnPolicy`.
- Balanced replay (:class:`BalancedReplay`): offline and online transitions sampled by
  priority ``w(s, a)^(1/T) / mean(w_off^(1/T))``, w a density-ratio network trained each
  update with the JS f-divergence loss on uniform offline and online batches. New online
  transitions enter with the largest priority so far. Priorities are not checkpointed: a
  resumed run restarts them at 1 (offline) and that maximum (online).
"""

from __future__ import annotations

import copy

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import TensorDictReplayBuffer
from torchrl.objectives import SoftUpdate

from torchrl_esr.config.schema import Off2OnConfig
from torchrl_esr.data import FinetuneReplayBuffer, OfflineDataset
from torchrl_esr.data.ted import TRANSITION_KEYS
from torchrl_esr.objectives.off2on import DensityRatioLoss, Off2OnLoss, Off2OnPolicy, balanced_priorities
from torchrl_esr.train.agent import AgentSpec, descend, trainable_parameters
from torchrl_esr.train.baselines.base import target_entropy
from torchrl_esr.train.baselines.networks import make_critics, make_density_ratio
from torchrl_esr.train.baselines.offline import make_cql_loss

REPLAY_INDEX, IS_ONLINE = "replay_index", "is_online"


class BalancedReplay:
    """Offline ∪ online transitions sampled with replacement by priority.

    Rows ``0..N_off-1`` are offline, ``N_off + i`` is row ``i`` of ``online_buffer``'s storage.
    ``sample()`` adds ``replay_index`` (that joint index, for :meth:`update_priority`) and
    ``is_online``. ``extend`` writes to ``online_buffer`` (the buffer the recipe checkpoints).
    """

    def __init__(self, offline: TensorDictBase, online_buffer: TensorDictReplayBuffer, *, batch_size: int):
        self.offline = offline.select(*TRANSITION_KEYS)
        self.online_buffer = online_buffer
        self.batch_size = batch_size
        self.offline_priority = torch.ones(len(offline), device=offline.device)  # [N_off]
        self.online_priority = torch.ones(online_buffer.storage.max_size, device=offline.device)  # [capacity]
        self.max_priority = 1.0

    def __len__(self) -> int:
        return len(self.offline) + len(self.online_buffer)

    def extend(self, data: TensorDictBase) -> torch.Tensor:
        index = self.online_buffer.extend(data)
        self.online_priority[index] = self.max_priority
        return index

    def _rows(self, index: torch.Tensor) -> TensorDictBase:
        """Transitions at joint ``index`` (sorted: offline rows first), with ``replay_index`` and ``is_online``."""
        index = index.sort().values
        n_off = len(self.offline)
        is_online = index >= n_off
        parts = [self.offline[index[~is_online]]]
        if is_online.any():
            parts.append(self.online_buffer.storage[index[is_online] - n_off].select(*TRANSITION_KEYS))
        rows = torch.cat(parts, 0)
        return rows.set(REPLAY_INDEX, index).set(IS_ONLINE, is_online)

    def sample(self, batch_size: int | None = None) -> TensorDictBase:
        """``batch_size`` transitions drawn with probability proportional to their priority."""
        priority = torch.cat([self.offline_priority, self.online_priority[: len(self.online_buffer)]])  # [N_off + N_on]
        return self._rows(torch.multinomial(priority, batch_size or self.batch_size, replacement=True))

    def sample_offline(self, batch_size: int) -> TensorDictBase:
        return self._rows(torch.randint(len(self.offline), (batch_size,), device=self.offline.device))

    def sample_online(self, batch_size: int) -> TensorDictBase:
        online = torch.randint(len(self.online_buffer), (batch_size,), device=self.offline.device)
        return self._rows(len(self.offline) + online)

    def update_priority(self, index: torch.Tensor, priority: torch.Tensor) -> None:
        """Set the priorities of joint rows ``index``."""
        n_off = len(self.offline)
        is_online = index >= n_off
        self.offline_priority[index[~is_online]] = priority[~is_online]
        self.online_priority[index[is_online] - n_off] = priority[is_online]
        self.max_priority = max(self.max_priority, float(priority.max()))


class Off2OnAgent:
    """Off2On: jointly pre-trained CQL members, then SAC fine-tuning of the ensemble on balanced replay."""

    name = "off2on"
    pretrains = Off2OnConfig.pretrains

    def __init__(self, algo: Off2OnConfig, spec: AgentSpec):
        if spec.compile:
            raise ValueError(
                "algo=off2on does not support compile=true (its updates are not one compiled step); set compile=false."
            )
        self.algo, self.spec = algo, spec
        self.members = nn.ModuleList([make_cql_loss(algo, spec) for _ in range(algo.num_members)])
        self.updaters = [SoftUpdate(member, tau=algo.tau) for member in self.members]
        self.optimizer = torch.optim.Adam(trainable_parameters(self.members), lr=algo.lr)
        self.loss: Off2OnLoss | None = None
        self.replay: BalancedReplay | None = None

    @property
    def policy(self) -> Off2OnPolicy:
        """The members' moment-matched policy (offline: a snapshot of the current actors)."""
        if self.loss is not None:
            return self._online_policy
        params = torch.stack([member.actor_network_params.data for member in self.members])  # [N, ...]
        return Off2OnPolicy(self.members[0].actor_network, params)

    def prepare_buffers(
        self, offline_data: OfflineDataset, offline_buffer, finetune_buffer: FinetuneReplayBuffer
    ) -> tuple:
        """Pre-train on the recipe's offline buffer; fine-tune on balanced replay over offline ∪ online."""
        offline = offline_data.data.to(finetune_buffer.online_buffer.storage.device)
        self.replay = BalancedReplay(offline, finetune_buffer.online_buffer, batch_size=finetune_buffer.batch_size)
        return offline_buffer, self.replay

    def update(self, batch: TensorDictBase, *, diagnostics: bool = True) -> TensorDictBase:
        return self._online_update(batch) if self.loss is not None else self._offline_update(batch)

    def _offline_update(self, batch: TensorDictBase) -> TensorDictBase:
        outputs = [member(batch) for member in self.members]
        total = sum(
            value for out in outputs for key, value in out.items() if key.startswith("loss_") and key != "loss_actor_bc"
        )  # one flat sum over members, in member order
        descend(total, self.optimizer)
        for updater in self.updaters:
            updater.step()
        return torch.stack([out.detach() for out in outputs]).mean(0)  # member means

    def _online_update(self, batch: TensorDictBase) -> TensorDictBase:
        metrics = self.loss(batch)
        descend(metrics["loss_actor"] + metrics["loss_qvalue"] + metrics["loss_alpha"], self.optimizer)
        self.updater.step()
        metrics = metrics.detach()
        if not batch[IS_ONLINE].any() or self.replay is None or not len(self.replay.online_buffer):
            return metrics
        size = batch.shape[0]
        offline, online = self.replay.sample_offline(size), self.replay.sample_online(size)
        density = self.density_loss(torch.cat([offline, online], 0))
        descend(density["loss_density_ratio"], self.density_optimizer)
        with torch.no_grad():
            w_batch, w_offline = self._density(batch), self._density(offline)  # [batch], [batch]
            priority = balanced_priorities(w_batch, w_offline, self.algo.temperature)
        self.replay.update_priority(batch[REPLAY_INDEX], priority)
        return metrics.update(density.detach()).set("priority", priority.mean())

    def _density(self, batch: TensorDictBase) -> torch.Tensor:
        loss = self.density_loss
        with loss.density_network_params.to_module(loss.density_network):
            return loss.density_network(batch.select(*loss.density_network.in_keys)).get("density_ratio").squeeze(-1)

    def start_finetuning(self) -> None:
        """SAC on the pre-trained (actor, Q1, Q2) members, a new density-ratio network, fresh optimisers."""
        n = self.algo.num_members
        loss = Off2OnLoss(
            [copy.deepcopy(member.actor_network) for member in self.members],
            make_critics(self.spec, 2 * n),
            num_members=n,
            alpha_init=self.algo.alpha_init,
            target_entropy=target_entropy(self.algo.target_entropy, self.spec.action_dim),
        )
        loss.make_value_estimator(gamma=self.algo.gamma)
        for name in ("qvalue_network_params", "target_qvalue_network_params"):  # [2N, ...] = pairs in member order
            getattr(loss, name).data.update_(torch.cat([getattr(member, name).data for member in self.members]))
        self.loss = loss
        self.updater = SoftUpdate(loss, tau=self.algo.tau)
        self.optimizer = torch.optim.Adam(trainable_parameters(loss), lr=self.algo.lr)
        self._online_policy = Off2OnPolicy.from_loss(loss)
        self.density_loss = DensityRatioLoss(make_density_ratio(self.spec))
        self.density_optimizer = torch.optim.Adam(trainable_parameters(self.density_loss), lr=self.algo.lr)

    def state_modules(self) -> dict[str, nn.Module]:
        if self.loss is None:
            return {"members": self.members}
        return {"loss": self.loss, "density_ratio": self.density_loss}

    def state_optimizers(self) -> dict[str, torch.optim.Optimizer]:
        if self.loss is None:
            return {"optimizer": self.optimizer}
        return {"optimizer": self.optimizer, "density_optimizer": self.density_optimizer}


__all__ = ["BalancedReplay", "Off2OnAgent"]
