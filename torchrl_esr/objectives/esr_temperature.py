"""ESRLoss's temperature: ``log_alpha``, its bounds, the target entropy and ``L_alpha`` in either form."""

from __future__ import annotations

import math
from typing import Literal

import torch
from torch import Tensor
from torchrl.data import Composite

AlphaLossForm = Literal["log_alpha", "alpha"]


class Temperature:
    """alpha = exp(log_alpha) of :class:`~torchrl_esr.objectives.ESRLoss` (a mixin of that ``LossModule``).

    ``L_alpha = -log_alpha (log pi + H)`` (``SACLoss``'s, ``alpha_loss_form="log_alpha"``) or
    ``-alpha (log pi + H)`` (``"alpha"``, RLPD's, this project's learner's): docs/method.md section 2.12.
    """

    def _make_temperature(
        self, alpha_init: float, min_alpha: float | None, max_alpha: float | None, fixed_alpha: bool
    ) -> None:
        """``log_alpha``, a parameter (or a buffer with ``fixed_alpha``), and its bounds."""
        if alpha_init <= 0:
            raise ValueError(f"alpha_init must be positive, got {alpha_init}.")
        if max_alpha is not None and min_alpha is not None and max_alpha < min_alpha:
            raise ValueError(f"max_alpha ({max_alpha}) must be >= min_alpha ({min_alpha}).")
        self.fixed_alpha = fixed_alpha
        self.alpha_init = alpha_init
        log_alpha = torch.tensor(math.log(alpha_init), device=next(self.parameters()).device)  # the networks'
        if fixed_alpha:
            self.register_buffer("log_alpha", log_alpha)
        else:
            self.register_parameter("log_alpha", torch.nn.Parameter(log_alpha))
        self.min_log_alpha = None if min_alpha is None else math.log(min_alpha)
        self.max_log_alpha = None if max_alpha is None else math.log(max_alpha)

    @property
    def _alpha(self) -> Tensor:
        if self.min_log_alpha is not None or self.max_log_alpha is not None:
            self.log_alpha.data.clamp_(self.min_log_alpha, self.max_log_alpha)
        return self.log_alpha.detach().exp()

    @property
    def alpha(self) -> Tensor:
        """The temperature, detached (clamped to ``[min_alpha, max_alpha]``)."""
        return self._alpha

    @property
    def target_entropy(self) -> float:
        if self._target_entropy != "auto":
            return float(self._target_entropy)
        spec = self._action_spec if self._action_spec is not None else getattr(self.actor_network, "spec", None)
        if spec is None:
            raise RuntimeError("target_entropy='auto' needs the action spec: pass action_spec= or a number.")
        if isinstance(spec, Composite):  # the actor's spec: its sample key is the action
            keys = spec.keys(True)
            spec = spec[
                self.tensor_keys.action if self.tensor_keys.action in keys else self.actor_network.dist_sample_keys[0]
            ]
        return -self.target_entropy_scale * spec.shape[-1]

    def reset_temperature(self) -> None:
        """alpha back to ``alpha_init`` (``docs/method.md`` section 2.9)."""
        self.log_alpha.data.fill_(math.log(self.alpha_init))

    def _alpha_terms(self, log_prob: Tensor) -> Tensor:
        temperature = self.log_alpha if self.alpha_loss_form == "log_alpha" else self.log_alpha.exp()
        return -temperature * (log_prob.detach() + self.target_entropy)  # [B]
