"""The keys ESRLoss reads and writes: its ``in_keys``, its ``loss_*`` entries, its diagnostics (built here, once)."""

from __future__ import annotations

import warnings

from tensordict.utils import NestedKey
from torch import Tensor

LOSS_KEYS = ("loss_sr", "loss_qvalue", "loss_actor", "loss_alpha")  # sr_in_critic=False
CRITIC_LOSS_KEYS = ("loss_qvalue", "loss_actor", "loss_alpha")  # sr_in_critic=True: SACLoss's keys
DIAGNOSTIC_KEYS = ("alpha", "entropy", "q_mean", "q_std", "q_target_mean", "sr_error")


def esr_diagnostics(
    alpha: Tensor, log_prob_pi: Tensor, q: Tensor, target_q: Tensor, sr_error: Tensor
) -> dict[str, Tensor]:
    """The detached diagnostics of an update (``DIAGNOSTIC_KEYS``), from the temperature, ``log pi(a~|s)`` ``[B]``,
    the Q heads' values and their targets ``[n, (m,) B]`` and psi's mean squared error."""
    q = q.detach()  # [n, (m,) B]
    return {
        "alpha": alpha,
        "entropy": -log_prob_pi.detach().mean(),
        "q_mean": q.mean(),
        "q_std": q.std(0).mean() if q.shape[0] > 1 else q.new_zeros(()),  # over the heads
        "q_target_mean": target_q.mean(),
        "sr_error": sr_error,
    }


class ESRKeys:
    """``in_keys`` and ``out_keys`` of :class:`~torchrl_esr.objectives.ESRLoss` (a mixin of that ``LossModule``)."""

    def _set_in_keys(self):
        keys = self.tensor_keys
        state_keys = [
            *self.actor_network.in_keys,
            *self._sf_state_keys,
            *self._q_extra_keys,
            keys.observation,
        ]
        self._in_keys = list(
            dict.fromkeys(
                [
                    keys.action,
                    *state_keys,
                    *[("next", key) for key in state_keys],
                    ("next", keys.reward),
                    ("next", keys.done),
                    ("next", keys.terminated),
                ]
            )
        )

    @property
    def in_keys(self):
        if self._in_keys is None:
            self._set_in_keys()
        return self._in_keys

    @in_keys.setter
    def in_keys(self, values):
        self._in_keys = values

    @property
    def out_keys(self):
        if self._out_keys is not None:
            return self._out_keys
        if self.reduction == "none" and self.scalar_output_mode != "non_tensor":
            return list(self._loss_keys)
        return [*self._loss_keys, *self._diagnostic_keys]

    @out_keys.setter
    def out_keys(self, values):
        self._out_keys = values

    @property
    def _loss_keys(self) -> tuple[str, ...]:
        return CRITIC_LOSS_KEYS if self.sr_in_critic else LOSS_KEYS

    @property
    def _diagnostic_keys(self) -> tuple[str, ...]:
        return (*DIAGNOSTIC_KEYS, "sr_loss") if self.sr_in_critic else DIAGNOSTIC_KEYS

    @property
    def _sf_state_keys(self) -> list[NestedKey]:
        return [key for key in self.sf_network.in_keys if key != self.tensor_keys.action]

    @property
    def _q_extra_keys(self) -> list[NestedKey]:
        return [key for key in self.qvalue_network.in_keys if key != self.tensor_keys.successor_features]


def checked_scalar_output_mode(reduction: str, mode: str | None) -> str | None:
    """``scalar_output_mode`` checked; ``reduction="none"`` without one: ``"exclude"`` and a warning, as ``SACLoss``."""
    if mode not in (None, "exclude", "non_tensor"):
        raise ValueError(f"scalar_output_mode must be one of (None, 'exclude', 'non_tensor'), got {mode!r}.")
    if reduction == "none" and mode is None:
        warnings.warn(
            "ESRLoss with reduction='none' leaves the scalar diagnostics (alpha, entropy, q_mean, ...) out of "
            "its output, as SACLoss does. Pass scalar_output_mode='exclude' to silence this warning or "
            "'non_tensor' to keep them as non-tensor entries.",
            category=UserWarning,
            stacklevel=3,
        )
        return "exclude"
    return mode
