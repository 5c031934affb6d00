"""A stable-baselines3 ``VecEnv`` over the native vector environment.

SB3 does not accept Gymnasium vector envs; :class:`AeroSB3VecEnv` gives it one batched core
instead of ``DummyVecEnv([gym.make(...)] * n)``, with SB3's semantics:

* ``seed(s)`` then ``reset()`` seeds car i with ``s + i`` (as ``DummyVecEnv`` seeds env i), and
  ``reset()`` without a pending seed continues every car's generator;
* same-step auto-reset: the observation returned at the end of an episode is the new
  episode's first; the last one is ``infos[i]["terminal_observation"]``;
* ``infos[i]["TimeLimit.truncated"]`` is True for truncated episodes (all of them: the
  environment never terminates), and ``infos[i]["metrics"]`` holds the episode's metrics
  (the same dict a single env puts in ``info["metrics"]``, condition included);
* ``get_attr`` / ``set_attr`` / ``env_method`` act on the vector env (one object serves every
  index: ``get_attr`` returns its value once per index; ``set_attr`` sets it once);
  ``env_is_wrapped`` is False; ``render`` is not supported (``NotImplementedError``: use a
  single environment for video).

Rewards are float32 and observations float32, as ``DummyVecEnv`` returns them.  Unlike a
single env's info, the per-step infos carry no ``reward_terms`` (build them from
``venv.core.terms()`` if needed): SB3 never reads them and one dict per car per step is what
makes ``DummyVecEnv`` slow.

Example::

    from stable_baselines3 import PPO
    from aero_env.sb3 import AeroSB3VecEnv

    env = AeroSB3VecEnv(64, duration_s=10.0)
    model = PPO("MlpPolicy", env, seed=0).learn(100_000)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from aero_env import ENV_ID
from aero_env.vector_env import AeroQuarterCarVectorEnv


class AeroSB3VecEnv(VecEnv):
    """``num_envs`` cars of ``AeroQuarterCar-v0`` (or of a variant: ``vehicle="full_car"`` is
    ``AeroFullCar-v0``, 35 observations and 4 actions per car) as one SB3 ``VecEnv``.

    Parameters
    ----------
    num_envs : int
    max_episode_steps : int, optional
        As for the vector env (default: the episode length, ``duration_s * control_hz``).
    **env_kwargs
        Keyword arguments of :class:`aero_env.vector_env.AeroQuarterCarVectorEnv` (the
        environment's keywords, ``metrics=``, ``backend=``, ``threads=``).
    """

    def __init__(self, num_envs: int, max_episode_steps: int | None = None, **env_kwargs: Any) -> None:
        if "autoreset_mode" in env_kwargs:
            raise TypeError("AeroSB3VecEnv always auto-resets in the same step (SB3's convention)")
        self.venv = AeroQuarterCarVectorEnv(num_envs, max_episode_steps=max_episode_steps,
                                            autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs)
        self.render_mode = None
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self._actions: np.ndarray | None = None
        self._empty_infos = [{} for _ in range(num_envs)]

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        # a pending seed s + i (``seed()``) re-seeds car i; None continues its generator
        obs, _ = self.venv.reset(seed=list(self._seeds))
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        obs, reward, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        if not dones.any():
            return obs, reward.astype(np.float32), dones, [{} for _ in range(self.num_envs)]
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        final = info.get("final_obs")
        metrics = info.get("metrics", {})
        for i in np.flatnonzero(dones):
            d = infos[i]
            d["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            d["terminal_observation"] = final[i]
            if metrics:
                d["metrics"] = self._car_metrics(metrics, int(i))
        return obs, reward.astype(np.float32), dones, infos

    def _car_metrics(self, metrics: dict[str, np.ndarray], i: int) -> dict[str, Any]:
        """Car i's metrics as a single env reports them (the car has already been reset, so
        its condition is taken from the metric arrays, not from the core)."""
        cfg = self.venv.config
        out: dict[str, Any] = {k: float(v[i]) for k, v in metrics.items()}
        out["road_model"] = cfg.road.model
        out["metric_convention"] = cfg.metric_convention
        if self.venv.metrics == "streaming":
            out["metrics_mode"] = "streaming"  # as the single env labels its streaming metrics
        if cfg.road.model != "shaped":
            out["iri"] = None
        return out

    # ------------------------------------------------------------------ resume support
    def get_rng_states(self) -> list[dict[str, Any]] | None:
        """Each car's bit-generator state (JSON-able; None before the first reset), so a resumed run
        continues the same roads (:func:`agents.envs.get_rng_states`)."""
        rngs = self.venv._rngs
        return None if rngs is None else [g.bit_generator.state for g in rngs]

    def set_rng_states(self, states: list[dict[str, Any]]) -> None:
        """Restore :meth:`get_rng_states` (one state per car); the next ``reset()`` continues them."""
        if len(states) != self.num_envs:
            raise ValueError(f"{len(states)} generator states for {self.num_envs} cars")
        self.venv._rngs = [_generator(st) for st in states]

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        idx = list(self._get_indices(indices))
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in idx]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        raise NotImplementedError("AeroSB3VecEnv does not render; record video with a single "
                                  "gym.make('AeroQuarterCar-v0', render_mode='rgb_array')")

    def render(self, mode: str | None = None) -> np.ndarray | None:
        raise NotImplementedError("AeroSB3VecEnv does not render; record video with a single "
                                  "gym.make('AeroQuarterCar-v0', render_mode='rgb_array')")


def _generator(state: dict[str, Any]) -> np.random.Generator:
    gen = np.random.Generator(getattr(np.random, state["bit_generator"])())
    gen.bit_generator.state = state
    return gen


def make_sb3_vec_env(env_kwargs: dict[str, Any] | None, n_envs: int, seed: int | None,
                     env_id: str = ENV_ID) -> AeroSB3VecEnv:
    """:class:`AeroSB3VecEnv` of ``n_envs`` cars of the registered ``env_id`` (its vehicle / actuator
    keywords first, then ``env_kwargs``); car i gets road seed ``seed + i`` at the first reset
    (``seed=None``: unseeded).  The factory of ``agents.envs.make_training_vec_env(backend="native")``."""
    from aero_env.actuators import env_kwargs_for_env_id

    venv = AeroSB3VecEnv(int(n_envs), **{**env_kwargs_for_env_id(env_id), **dict(env_kwargs or {})})
    if seed is not None:
        venv.seed(seed)
    return venv
