"""Native vector environment: N cars on one batched core (``vector_entry_point``)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from aero_env.config import EnvConfig, make_config
from aero_env.core import QuarterCarBatch
from aero_env.env import OBS_BOUND, AeroQuarterCarEnv, check_action
from aero_env.observation import observation_names


class AeroQuarterCarVectorEnv(VectorEnv):
    """``num_envs`` AeroQuarterCar cars stepped together, equal to as many single envs.

    Car i of ``reset(seed=s)`` is seeded with ``s + i`` (as Gymnasium's ``SyncVectorEnv``
    seeds its sub-environments) and then reproduces ``gym.make("AeroQuarterCar-v0")``
    reset with seed ``s + i`` to floating-point round-off, auto-resets included.
    Auto-reset follows ``AutoresetMode.NEXT_STEP`` (Gymnasium's default): the step after
    a truncation resets the car and returns its first observation with reward 0.

    Infos are Gymnasium vector infos: ``info["reward_terms"][name]`` (N,), and at episode
    end ``info["metrics"][name]`` (N,) with the mask ``info["_metrics"]``.

    Parameters
    ----------
    num_envs : int
    max_episode_steps : int, optional
        Step limit (``gym.make_vec`` passes the registered 2000); the episode ends at the
        smaller of it and ``duration_s * control_hz``.
    render_mode : None
        The vector env does not render (use single envs for video).
    **kwargs
        As for the single environment (:func:`aero_env.config.make_config`).
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None, render_mode: str | None = None,
                 config: EnvConfig | None = None, **kwargs: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"the vector env does not render; got render_mode={render_mode!r}")
        if config is None:
            config = make_config(**kwargs)
        elif kwargs:
            raise TypeError(f"pass either config or keyword arguments, not both (got {sorted(kwargs)})")
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.config = config
        self.num_envs = int(num_envs)
        self.render_mode = None
        self.core = QuarterCarBatch(config, self.num_envs)
        self.limit = self.core.max_steps if max_episode_steps is None else min(int(max_episode_steps), self.core.max_steps)
        self.observation_names = observation_names(config.observation.kind)
        d = len(self.observation_names)
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (d,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator] | None = None
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=None)
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed list must have num_envs={n} entries, got {len(seeds)}")
        if self._rngs is None:
            self._rngs = [None] * n  # type: ignore[list-item]
        from gymnasium.utils import seeding

        for i, s in enumerate(seeds):
            if s is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(s)
        idx = np.arange(n)
        self.core.reset_cars(idx, self._rngs)
        self._needs_reset[:] = False
        return self.core.observe_reset(), {}

    def step(self, actions):
        a = check_action(actions, self.num_envs)
        core = self.core
        resetting = self._needs_reset.copy()
        if resetting.all():
            idx = np.arange(self.num_envs)
            core.reset_cars(idx, self._rngs)
            self._needs_reset[:] = False
            zeros = np.zeros(self.num_envs)
            terms = {k: zeros.copy() for k in core.reward_term_names()}
            return (core.observe_reset(), zeros, np.zeros(self.num_envs, dtype=bool),
                    np.zeros(self.num_envs, dtype=bool), {"reward_terms": terms})
        out = core.step(a)
        obs = out["obs"]
        reward = out["reward"]
        steps = core.t.copy()
        truncated = steps >= self.limit
        terms = dict(out["terms"])
        infos: dict[str, Any] = {"reward_terms": terms}
        if resetting.any():
            idx = np.flatnonzero(resetting)
            core.reset_cars(idx, [self._rngs[i] for i in idx])
            obs = obs.copy()
            obs[idx] = core.observe_reset()[idx]
            reward = reward.copy()
            reward[idx] = 0.0
            for k in terms:
                terms[k] = terms[k].copy()
                terms[k][idx] = 0.0
            truncated = truncated & ~resetting
        done = np.flatnonzero(truncated)
        if done.size:
            length = int(steps[done[0]])
            recs = core.episode_metrics(done, length) if (steps[done] == length).all() else None
            if recs is None:
                recs = [core.episode_metrics(np.array([i]), int(steps[i]))[0] for i in done]
            keys = [k for k, v in recs[0].items() if isinstance(v, (int, float)) and v is not None]
            metrics: dict[str, np.ndarray] = {}
            for k in keys:
                arr = np.zeros(self.num_envs)
                arr[done] = [r[k] if r[k] is not None else np.nan for r in recs]
                metrics[k] = arr
            mask = np.zeros(self.num_envs, dtype=bool)
            mask[done] = True
            infos["metrics"] = metrics
            infos["_metrics"] = mask
        self._needs_reset = truncated.copy()
        return obs, reward, np.zeros(self.num_envs, dtype=bool), truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        pass
