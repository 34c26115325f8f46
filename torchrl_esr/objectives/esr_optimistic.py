"""OptimisticESRLoss: ESRLoss with an optimistic actor after the switch (docs/method.md section 2.9).

One of the exploration options the screen (``experiment=exploration_screen``) tried and did not
adopt; it lives beside :class:`~torchrl_esr.objectives.ESRLoss` rather than in it.
"""

from __future__ import annotations

import torch
from torch import Tensor

from torchrl_esr.objectives.esr import ESRLoss


class OptimisticESRLoss(ESRLoss):
    """:class:`ESRLoss` whose actor, once :meth:`start_optimism` is called (at the switch), maximises
    ``mean_k Q_k + beta_t std_k Q_k`` over the heads (sample std) instead of ``min_k Q_k``.

    Args:
        *args, **kwargs: those of :class:`ESRLoss` (at least two Q heads).
        optimism_beta: ``beta_0`` (> 0).
        optimism_updates: ``T``: ``beta_t = beta_0 max(0, 1 - t / T)`` after ``t`` optimistic updates,
            counted by :meth:`advance` in the ``optimism_step`` buffer; ``None``: constant ``beta_0``.

    Until :meth:`start_optimism` the loss and its state dict are :class:`ESRLoss`'s, so a pre-training
    of the paper's method and one of this loss load into each other (a grid shares them). The
    ``optimism_step`` buffer is made at the switch and saved with every later checkpoint.
    """

    def __init__(self, *args, optimism_beta: float, optimism_updates: int | None = None, **kwargs):
        if optimism_beta <= 0:
            raise ValueError(f"optimism_beta must be > 0, got {optimism_beta}; use ESRLoss for no optimism.")
        if optimism_updates is not None and optimism_updates < 1:
            raise ValueError(f"optimism_updates must be None or >= 1, got {optimism_updates}.")
        super().__init__(*args, **kwargs)
        if self.num_members < 2:
            raise ValueError("optimism_beta > 0 needs the spread of at least two Q heads; use num_members >= 2.")
        self.optimism_beta = optimism_beta
        self.optimism_updates = optimism_updates
        self.optimistic = False

    def start_optimism(self) -> None:
        """The switch: the actor turns optimistic, with the schedule at ``t = 0``."""
        if not hasattr(self, "optimism_step"):
            self.register_buffer("optimism_step", torch.zeros((), dtype=torch.long, device=self.log_alpha.device))
        self.optimistic = True

    def advance(self) -> None:
        """One optimistic update done: ``t += 1``."""
        self.optimism_step.add_(1)

    @property
    def optimism_coef(self) -> Tensor:
        """``beta_t`` (``docs/method.md`` section 2.9)."""
        if self.optimism_updates is None:
            return torch.full((), float(self.optimism_beta), device=self.log_alpha.device)
        return self.optimism_beta * (1 - self.optimism_step / self.optimism_updates).clamp(min=0)

    def _heads_bound(self, q_heads: Tensor) -> Tensor:
        if not self.optimistic:
            return super()._heads_bound(q_heads)
        return q_heads.mean(0) + self.optimism_coef * q_heads.std(0)  # [(m,) B]
