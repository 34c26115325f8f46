"""The floor of ``update_throughput.py``: ESR-O2O's update written as plain PyTorch, for comparison only.

The same networks as :func:`torchrl_esr.modules.make_esr_networks` (psi and the Q heads as batched-matmul
ensembles with LayerNorm, a tanh-normal actor), the same losses as ``algo=esr`` (independent targets, the
entropy backup, psi detached in the Q loss, the actor on the minimum over the heads), one fused Adam step
and one foreach Polyak lerp: the fewest ops this update can be written in, with no TensorDict, no loss
module and no options. It is not a second implementation to train with (``ESRLoss`` is that), and it
is not tested for the same numbers: it times what an update of these shapes costs at least. With
``compile=True`` its loss runs under ``torch.compile`` as ``ESRAgent(compile=True)``'s does, with the same
ReLU (:class:`~torchrl_esr.modules.activations.FloatMaskReLU`), so the compiled floor is compared like
for like.
"""

from __future__ import annotations

import itertools
import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from torchrl_esr.modules.activations import FloatMaskReLU

GAMMA, TAU, LR = 0.99, 0.005, 3e-4
_relu = FloatMaskReLU()  # torch.relu eagerly; no bool mask under torch.compile


def _ensemble_mlp(num_members: int, widths: list[int], device: torch.device) -> list[Tensor]:
    """Weights ``[n, in, out]``, biases ``[n, 1, out]`` and LayerNorm affines of every hidden layer."""
    params = []
    for i, (w_in, w_out) in enumerate(itertools.pairwise(widths)):
        bound = 1 / math.sqrt(w_in)
        params += [torch.empty(num_members, w_in, w_out, device=device).uniform_(-bound, bound)]
        params += [torch.empty(num_members, 1, w_out, device=device).uniform_(-bound, bound)]
        if i < len(widths) - 2:
            params += [
                torch.ones(num_members, 1, w_out, device=device),
                torch.zeros(num_members, 1, w_out, device=device),
            ]
    return [p.requires_grad_() for p in params]


def _forward(x: Tensor, params: list[Tensor]) -> Tensor:
    """``[1 or n, N, in] -> [n, N, out]``: baddbmm, LayerNorm, ReLU per hidden layer, then baddbmm."""
    layers = len(params) // 4 + 1
    unit = x.new_ones(params[0].shape[-1])
    for layer in range(layers):
        weight, bias = params[4 * layer], params[4 * layer + 1]
        x = torch.baddbmm(bias, x.expand(weight.shape[0], *x.shape[1:]), weight)
        if layer < layers - 1:
            ln_weight, ln_bias = params[4 * layer + 2], params[4 * layer + 3]
            x = _relu(torch.addcmul(ln_bias, F.layer_norm(x, (x.shape[-1],), unit[: x.shape[-1]]), ln_weight))
    return x


class PlainESRUpdate:
    """One ESR-O2O update in plain PyTorch: ``update(obs, action, reward, next_obs, not_terminated)``.

    Args:
        observation_dim, action_dim: widths of the observation (= phi) and the action.
        num_members: ensemble size n.
        hidden: width of every hidden layer (psi 2 layers, Q head 1, actor 2).
        device: where the parameters live.
        compile: the loss (forward and, through AOTAutograd, backward) under ``torch.compile``; on CUDA
            ``mode="reduce-overhead"``, as ``ESRAgent(compile=True)``.
    """

    def __init__(
        self,
        observation_dim: int,
        action_dim: int,
        num_members: int,
        hidden: int,
        device: torch.device,
        compile: bool = False,
    ):
        self.action_dim = action_dim
        self._loss = (
            torch.compile(self.loss, mode="reduce-overhead" if device.type == "cuda" else None)
            if compile
            else self.loss
        )
        self.sf = _ensemble_mlp(num_members, [observation_dim + action_dim, hidden, hidden, observation_dim], device)
        self.q = _ensemble_mlp(num_members, [observation_dim, hidden, 1], device)
        self.sf_target = [p.detach().clone() for p in self.sf]
        self.q_target = [p.detach().clone() for p in self.q]
        self.actor = nn.Sequential(
            nn.Linear(observation_dim, hidden), FloatMaskReLU(), nn.Linear(hidden, hidden), FloatMaskReLU(),
            nn.Linear(hidden, 2 * action_dim),
        ).to(device)  # fmt: skip
        self.log_alpha = torch.zeros((), device=device, requires_grad=True)
        self.frozen = False
        self.optimizer = torch.optim.Adam(
            [*self.sf, *self.q, *self.actor.parameters(), self.log_alpha], lr=LR, fused=True
        )

    def freeze(self) -> None:
        """Fine-tuning: psi takes no gradient and its target is psi itself."""
        self.frozen = True
        for p in self.sf:
            p.requires_grad_(False)
        self.optimizer = torch.optim.Adam([*self.q, *self.actor.parameters(), self.log_alpha], lr=LR, fused=True)

    def _sample(self, observation: Tensor) -> tuple[Tensor, Tensor]:
        loc, pre_scale = self.actor(observation).chunk(2, -1)  # [B, A] each
        scale = F.softplus(pre_scale + 0.5413).clamp_min(1e-4)
        noise = torch.randn_like(loc)
        z = loc + noise * scale
        log_prob = (-0.5 * noise.pow(2) - scale.log() - 0.5 * math.log(2 * math.pi)).sum(-1)
        return torch.tanh(z), log_prob - (2 * (math.log(2) - z - F.softplus(-2 * z))).sum(-1)

    def loss(self, obs: Tensor, action: Tensor, reward: Tensor, next_obs: Tensor, not_terminated: Tensor) -> Tensor:
        """The sum of the four losses on one batch (``[B, o], [B, A], [B], [B, o], [B]``)."""
        alpha = self.log_alpha.detach().exp()
        actions, log_probs = self._sample(torch.cat([obs, next_obs]))  # [2B, A], [2B]
        action_pi, next_action = actions.chunk(2)
        log_prob_pi, next_log_prob = log_probs.chunk(2)
        now = torch.cat([obs, action], -1).unsqueeze(0)  # [1, B, o + A]
        after = torch.cat([next_obs, next_action], -1).unsqueeze(0)
        if self.frozen:
            with torch.no_grad():
                psi, next_psi = _forward(now, self.sf), _forward(after, self.sf)  # [n, B, d] each
            loss_sr = torch.zeros((), device=obs.device)
        else:
            psi = _forward(now, self.sf)  # [n, B, d]
            with torch.no_grad():
                next_psi = _forward(after, self.sf_target)
            target_psi = obs + GAMMA * not_terminated.unsqueeze(-1) * next_psi
            loss_sr = (psi - target_psi).pow(2).sum(-1).sum(0).mean()
        with torch.no_grad():
            next_q = _forward(next_psi, self.q_target).squeeze(-1) - alpha * next_log_prob  # [n, B]
            target_q = reward + GAMMA * not_terminated * next_q
        loss_q = (_forward(psi.detach(), self.q).squeeze(-1) - target_q).pow(2).sum(0).mean()
        psi_pi = _forward(torch.cat([obs, action_pi], -1).unsqueeze(0), [p.detach() for p in self.sf])
        q_pi = _forward(psi_pi, [p.detach() for p in self.q]).squeeze(-1).min(0).values  # [B]
        loss_actor = (alpha * log_prob_pi - q_pi).mean()
        loss_alpha = (-self.log_alpha.exp() * (log_prob_pi.detach() - self.action_dim / 2)).mean()
        return loss_sr + loss_q + loss_actor + loss_alpha

    def update(self, obs: Tensor, action: Tensor, reward: Tensor, next_obs: Tensor, not_terminated: Tensor) -> None:
        """Loss, backward, one fused Adam step, one foreach lerp of the targets."""
        value = self._loss(obs, action, reward, next_obs, not_terminated)
        self.optimizer.zero_grad(set_to_none=True)
        value.backward()
        self.optimizer.step()
        with torch.no_grad():
            torch._foreach_lerp_(self.q_target, self.q, TAU)
            if not self.frozen:
                torch._foreach_lerp_(self.sf_target, self.sf, TAU)
