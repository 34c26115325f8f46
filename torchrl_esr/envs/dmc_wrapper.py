"""A TorchRL wrapper for any dm_env built on MuJoCo, suite or composer, with physics export.

torchrl's ``DMControlWrapper`` only accepts ``dm_control.rl.control.Environment`` and
seeds it by replacing the suite task's private ``_random``; composer envs (Jaco) keep
their random state on the environment, and neither path exports the physics state.
``PhysicsDMEnvWrapper`` keeps DMControlWrapper's step/termination logic and changes
those three things in one place:

- any ``dm_env.Environment`` with a ``physics`` is accepted (action wrappers included);
- ``set_seed`` re-seeds the env's own ``RandomState`` in place (suite: ``task.random``,
  composer: ``env.random_state``);
- the observation dict is flattened and concatenated, in the env's own key order (the
  order dm_control's ``flat_observation`` and the UTDS datasets use), into one float32
  ``"observation"``; with ``with_physics=True`` a float64 ``"physics"`` entry holds
  ``physics.get_state()`` (the initial state at reset, the state after the step after a step).
"""

import dm_env
import numpy as np
import torch
from dm_control import composer
from torchrl.data import Composite, Unbounded
from torchrl.envs.libs.dm_control import DMControlWrapper


class PhysicsDMEnvWrapper(DMControlWrapper):
    """DMControlWrapper for suite and composer envs with flat observations and physics.

    Args:
        env: a dm_env whose ``physics`` attribute is a dm_control ``Physics``.
        with_physics: also output ``"physics"`` (float64 ``[P]``).
        **kwargs: passed to ``DMControlWrapper`` (``device``, ...).
    """

    def __init__(self, env, *, with_physics: bool = False, **kwargs):
        self.with_physics = with_physics
        super().__init__(env=env, **kwargs)

    def _check_kwargs(self, kwargs: dict):
        env = kwargs.get("env")
        if not isinstance(env, dm_env.Environment) or not hasattr(env, "physics"):
            raise TypeError(f"env must be a dm_env.Environment with a `physics`, got {type(env).__name__}.")

    def _random_state(self) -> np.random.RandomState:
        env = self._env
        while hasattr(env, "_env"):  # unwrap action/observation wrappers
            env = env._env
        return env.random_state if isinstance(env, composer.Environment) else env.task.random

    def _set_seed(self, _seed: int | None) -> None:
        if _seed is None:
            return
        self._random_state().seed(_seed)
        self.reset()

    def _make_specs(self, env) -> None:
        super()._make_specs(env)
        obs_dim = sum(int(np.prod(spec.shape)) for spec in env.observation_spec().values())
        observation_spec = Composite(
            observation=Unbounded(shape=(obs_dim,), dtype=torch.float32, device=self.device),
            device=self.device,
        )
        if self.with_physics:
            state_dim = env.physics.get_state().shape[0]
            observation_spec["physics"] = Unbounded(shape=(state_dim,), dtype=torch.float64, device=self.device)
        self.observation_spec = observation_spec

    def _output_transform(self, timestep_tuple):
        observation, reward, terminated, truncated, done, info = super()._output_transform(timestep_tuple)
        flat = {
            "observation": np.concatenate(
                [np.asarray(value, dtype=np.float32).reshape(-1) for value in observation.values()]
            )
        }
        if self.with_physics:
            flat["physics"] = self._env.physics.get_state().copy()
        return flat, reward, terminated, truncated, done, info
