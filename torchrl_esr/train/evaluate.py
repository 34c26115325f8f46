"""Deterministic evaluation: N episodes, mean return, success rate and normalised score.

:func:`evaluate` runs the episodes one after the other in one env; :class:`BatchedEvaluator`
steps all of them together (one policy call per step) in envs built once per run, with the
episodes :func:`evaluate` would run on a fresh env; :class:`FreshEnvEvaluator` runs :func:`evaluate`
on a fresh env per call (Meta-World). Both evaluators also give the episodes' own returns
(``per_episode(agent, step)``, an :class:`Episodes`), the metrics' raw material. All step through
:class:`~torchrl_esr.train.rollout.EnvStepper`, at the cost of the simulator and the policy.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_esr.envs.dmc_wrapper import PhysicsDMEnvWrapper
from torchrl_esr.modules import deterministic_policy
from torchrl_esr.train.device import HOST, on_device
from torchrl_esr.train.rollout import EnvStepper, check_lean

__all__ = ["BatchedEvaluator", "Episodes", "FreshEnvEvaluator", "evaluate", "evaluate_episodes"]


@dataclass(frozen=True)
class Episodes:
    """The outcome of each of an evaluation's episodes.

    Attributes:
        returns: each episode's undiscounted return.
        successes: whether each succeeded at any step, where the env reports ``"success"`` (else ``None``).
    """

    returns: list[float]
    successes: list[bool] | None = None

    def metrics(self) -> dict[str, float]:
        """``return`` (mean), ``return_std``, and where successes are reported ``success`` (their
        fraction) and ``score`` (success x 100, the AntMaze normalised score)."""
        result = {"return": float(np.mean(self.returns)), "return_std": float(np.std(self.returns))}
        if self.successes is not None:
            result["success"] = float(np.mean(self.successes))
            result["score"] = 100.0 * result["success"]
        return result


def _episodes(
    envs: Sequence[TransformedEnv], starts: Sequence[TensorDictBase], policy: TensorDictModuleBase, max_steps: int
) -> Episodes:
    """One episode in each env, stepped together (one policy call per step) until done or ``max_steps``.

    ``starts[k]`` is ``envs[k]``'s reset tensordict. A finished episode stops counting: its env
    is stepped no more. Returns each episode's undiscounted return (summed as TorchRL's
    ``rollout(...)["next", "reward"].sum()`` sums it: the episode's rewards contiguous) and,
    where the envs report ``"success"``, whether each succeeded at any step (else ``None``).
    """
    step = EnvStepper(envs[0])
    n, device = len(envs), envs[0].device
    tensordict = torch.stack(list(starts))  # [n]
    rewards = torch.zeros(n, max_steps, dtype=envs[0].reward_spec.dtype, device=device)  # [n, T]
    lengths = torch.zeros(n, dtype=torch.long, device=device)  # [n]
    success = torch.zeros(n, dtype=torch.bool, device=device) if "success" in tensordict.keys() else None  # [n]
    rows = torch.arange(n, device=device)  # [m]: row i of the batch steps episode rows[i]
    running = list(envs)  # [m]
    for t in range(max_steps):
        next_td = step(running, policy(tensordict))
        rewards[rows, t] = next_td["reward"].squeeze(-1)  # [m]
        lengths[rows] += 1
        if success is not None:
            success[rows] |= next_td["success"].squeeze(-1)
        done = next_td["done"].squeeze(-1)  # [m]
        if done.any():
            keep = ~done
            running = [env for env, kept in zip(running, keep.tolist()) if kept]
            if not running:
                break
            rows, next_td = rows[keep], next_td[keep]
        tensordict = next_td
    returns = [rewards[k, : lengths[k]].sum().item() for k in range(n)]
    return Episodes(returns, None if success is None else success.tolist())


def evaluate(env: EnvBase, policy: TensorDictModuleBase, episodes: int, max_steps: int) -> dict[str, float]:
    """Roll out ``policy``'s deterministic action (the tanh of the mean) for ``episodes`` episodes,
    one after the other in ``env`` (each from ``env.reset()``, at most ``max_steps`` steps).

    Returns ``return`` (mean undiscounted return), ``return_std``, and, where the env
    reports ``success``, ``success`` (fraction of episodes that succeeded at any step) and
    ``score`` (success x 100, the AntMaze normalised score). The numbers of TorchRL's
    ``env.rollout(max_steps, policy, break_when_any_done=True)``, episode by episode.
    """
    return evaluate_episodes(env, policy, episodes, max_steps).metrics()


@torch.no_grad()
def evaluate_episodes(
    env: EnvBase, policy: TensorDictModuleBase, episodes: int, max_steps: int, *, device: torch.device = HOST
) -> Episodes:
    """The episodes of :func:`evaluate`, each one's return (and success) kept; ``policy`` on ``device``
    (the env on the CPU: :func:`~torchrl_esr.train.device.on_device`)."""
    policy = on_device(deterministic_policy(policy), device)  # the same actions, without building distributions
    returns, successes = [], []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(episodes):
            episode = _episodes([env], [env.reset()], policy, max_steps)
            returns += episode.returns
            successes += episode.successes or []
    return Episodes(returns, successes or None)


class _SeededEvaluator:
    """``(agent, step) -> metrics`` on the episodes of seed ``seed + step``; a subclass runs them (``per_episode``).
    The agent's policy acts on ``device``, the envs on the CPU."""

    def __init__(
        self,
        make_env: Callable[[int], EnvBase],
        *,
        episodes: int,
        max_steps: int,
        seed: int,
        device: torch.device = HOST,
    ):
        self.make_env, self.episodes, self.max_steps, self.seed = make_env, episodes, max_steps, seed
        self.device = device

    def __call__(self, agent, step: int) -> dict[str, float]:
        """The metrics of ``agent.policy`` on the episodes of seed ``seed + step``."""
        return self.per_episode(agent, step).metrics()

    def per_episode(self, agent, step: int) -> Episodes:
        raise NotImplementedError


class BatchedEvaluator(_SeededEvaluator):
    """``(agent, step) -> metrics``: :func:`evaluate` of ``episodes`` episodes of a fresh env seeded
    ``seed + step``, the episodes stepped together.

    The ``episodes`` envs are built on the first call and reseeded at every one, env k to start
    the episode that the fresh env starts after k episodes; so the episodes are those of
    :func:`evaluate` on the fresh env, and the returns equal its returns but for the last bits
    of the actions, which a batched matmul rounds differently from an unbatched one (a few
    1e-6 of the return on an untrained actor; see the tests). Seeding from the step gives a
    resumed run the same evaluation episodes as an uninterrupted one.

    Reseeding assumes that an env draws its randomness at reset only, never in a step, as
    every family of :mod:`torchrl_esr.envs` does. A DMC env's generator (its task's
    ``RandomState``) is seeded as ``make_env`` seeds it and handed on from env k to env k+1
    after env k's reset: one reset per episode, as :func:`evaluate` makes. A Gym env (AntMaze)
    is reseeded with ``env.set_seed(seed)`` (as ``make_env`` ends) and reset k times before
    its episode. Meta-World draws its task at construction, which no reseeding repeats: use
    :func:`evaluate` on a fresh env there.

    Args:
        make_env: ``seed -> env``.
        episodes: episodes per evaluation.
        max_steps: the most steps of an episode.
        seed: evaluations are seeded ``seed + step``.
        device: where the agent's policy acts (the envs are on the CPU).
    """

    def __init__(
        self,
        make_env: Callable[[int], EnvBase],
        *,
        episodes: int,
        max_steps: int,
        seed: int,
        device: torch.device = HOST,
    ):
        super().__init__(make_env, episodes=episodes, max_steps=max_steps, seed=seed, device=device)
        self.envs: list[TransformedEnv] = []

    @torch.no_grad()
    def per_episode(self, agent, step: int) -> Episodes:
        """Each episode's return (and success) of ``agent.policy`` on the episodes of seed ``seed + step``."""
        if not self.envs:
            self.envs = [self.make_env(self.seed + step) for _ in range(self.episodes)]
            for env in self.envs:
                check_lean(env)
        policy = on_device(deterministic_policy(agent.policy), self.device)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            return _episodes(self.envs, self._starts(self.seed + step), policy, self.max_steps)

    def _starts(self, seed: int) -> list[TensorDictBase]:
        """Resets env k where a fresh env seeded ``seed`` stands after k episodes; returns the reset tensordicts."""
        starts = []
        if isinstance(self.envs[0].base_env, PhysicsDMEnvWrapper):
            state = np.random.RandomState(seed).get_state()  # dmc.load(seed)'s generator, before any reset
            for env in self.envs:
                generator = env.base_env._random_state()
                generator.set_state(state)
                starts.append(env.reset())
                state = generator.get_state()
            return starts
        for k, env in enumerate(self.envs):
            env.set_seed(seed)
            for _ in range(k):
                env.reset()
            starts.append(env.reset())
        return starts


class FreshEnvEvaluator(_SeededEvaluator):
    """``(agent, step) -> metrics``: :func:`evaluate` of ``episodes`` episodes, one after the other, in a
    fresh env seeded ``seed + step`` and closed after; for envs that draw their randomness when built
    (Meta-World), which :class:`BatchedEvaluator` cannot reseed.

    Args:
        make_env: ``seed -> env``.
        episodes: episodes per evaluation.
        max_steps: the most steps of an episode.
        seed: evaluations are seeded ``seed + step``.
        device: where the agent's policy acts (the env is on the CPU).
    """

    def per_episode(self, agent, step: int) -> Episodes:
        """Each episode's return (and success) of ``agent.policy`` on the episodes of seed ``seed + step``."""
        env = self.make_env(self.seed + step)
        try:
            return evaluate_episodes(env, agent.policy, self.episodes, self.max_steps, device=self.device)
        finally:
            env.close()
