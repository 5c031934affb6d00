"""Native vector environment: N cars on one batched core (``vector_entry_point``)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from aero_env import kernels as kn
from aero_env.config import EnvConfig, config_from
from aero_env.core import QuarterCarBatch
from aero_env.env import OBS_BOUND, check_action
from aero_env.kernels.draws import car_streams



def car_generators(rngs: list[np.random.Generator] | None, seed: int | list[int | None] | None,
                   n: int) -> list[np.random.Generator]:
    """Per-car generators after ``reset(seed=...)``, seeded as Gymnasium's ``SyncVectorEnv`` seeds.

    An int seeds car i with ``seed + i``; a list gives one seed (or None) per car; a car
    whose seed is None keeps its generator (a fresh unseeded one the first time).
    """
    from gymnasium.utils import seeding

    if seed is None:
        seeds: list[int | None] = [None] * n
    elif isinstance(seed, (int, np.integer)):
        seeds = [int(seed) + i for i in range(n)]
    else:
        seeds = list(seed)
        if len(seeds) != n:
            raise ValueError(f"seed list must have num_envs={n} entries, got {len(seeds)}")
    out = list(rngs) if rngs is not None else [None] * n
    for i, s in enumerate(seeds):
        if s is not None or out[i] is None:
            out[i], _ = seeding.np_random(s)
    return out  # type: ignore[return-value]

def default_vector_metrics(config: EnvConfig) -> str:
    """The vector env's default episode metrics: ``"streaming"`` (no records, no FFTs; what
    many-car training needs), ``"welch"`` where only Welch defines them (``psd_ratio_squared``)."""
    return "welch" if config.metric_convention == "psd_ratio_squared" else "streaming"


class AeroQuarterCarVectorEnv(VectorEnv):
    """``num_envs`` AeroQuarterCar cars stepped together, equal to as many single envs.

    Car i of ``reset(seed=s)`` is seeded with ``s + i`` (as Gymnasium's ``SyncVectorEnv``
    seeds its sub-environments) and then reproduces ``gym.make("AeroQuarterCar-v0")``
    reset with seed ``s + i`` bit for bit (one compiled step for all cars), auto-resets
    included.

    Auto-reset: ``AutoresetMode.NEXT_STEP`` (Gymnasium's default): the step after a
    truncation resets the car and returns its first observation with reward 0.  With
    ``autoreset_mode=AutoresetMode.SAME_STEP`` the car is reset in the step that ends its
    episode: the returned observation is the new episode's first, the last one is in
    ``info["final_obs"]`` (an object array, ``None`` for the other cars) with the mask
    ``info["_final_obs"]`` (what stable-baselines3 needs, :mod:`aero_env.sb3`).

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
    autoreset_mode : AutoresetMode or str
        ``NEXT_STEP`` (default) or ``SAME_STEP``.
    metrics : {"streaming", "welch"}, optional
        Episode metrics.  Default ``"streaming"`` (unlike the single env's ``"welch"``): no
        records; J_RH and J_C from running mean squares of the weighted signals of each car and
        its twin (``docs/model.md``; within about 1 % of the Welch indexes, the other metrics
        the same to round-off).  ``"welch"`` records 8 float64 signals per car and step (128 KB
        per car for a 10 s episode) and computes the paper's Welch indexes at the episode end
        (about 0.7 ms per car: at N = 4096 that is four times the episode's simulation); the
        evaluator (:func:`aero_env.evaluation.evaluate_policy`) and the leaderboard use it.
        With ``metric_convention="psd_ratio_squared"`` (Welch only) the default is ``"welch"``.
        Observations, rewards and the dynamics do not depend on it.
    backend : {"auto", "numba", "numpy"}, optional
        Step implementation (:mod:`aero_env.kernels`).
    conditions : list of dict, optional
        A fixed condition per car, ``{"speed_kmh": ..., "iri": ..., "airfoil_area": ...}``:
        car i is then the single env built with that condition (several conditions of an
        evaluation grid in one batch; ``info["metrics"]`` reports each car's condition).
    threads : int or "auto", optional
        Threads of the numba kernel (default ``"auto"``, or ``AERO_ENV_THREADS``; 0 = all):
        results are the same bit for bit (:func:`aero_env.kernels.select_threads`).
    **kwargs
        As for the single environment (:func:`aero_env.config.make_config`).
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None, render_mode: str | None = None,
                 config: EnvConfig | None = None, autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 metrics: str | None = None, backend: str | None = None, threads: int | str | None = None,
                 conditions: list[dict[str, float]] | None = None, **kwargs: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"the vector env does not render; got render_mode={render_mode!r}")
        config = config_from(config, kwargs)
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {autoreset_mode!r}")
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.config = config
        self.num_envs = int(num_envs)
        self.render_mode = None
        if metrics is None:
            metrics = default_vector_metrics(config)
        self.metrics = metrics
        self.core = QuarterCarBatch(config, self.num_envs, backend=backend, metrics=metrics, threads=threads,
                                    store_outputs=False, conditions=conditions)
        max_steps = self.core.max_steps
        if max_episode_steps is not None and (isinstance(max_episode_steps, bool)
                                              or not isinstance(max_episode_steps, (int, np.integer))
                                              or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps must be a positive integer, got {max_episode_steps!r}")
        self.limit = max_steps if max_episode_steps is None else min(int(max_episode_steps), max_steps)
        self.observation_names = self.core.observation_names
        d = len(self.observation_names)
        self._obs_dim = self.core.sensor_dim  # (the step's entries; the wheelbase preview appends its own)
        self._corners = self.core.C
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (d,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (self._corners,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator] | None = None
        self._streams = None  # the compiled reset draws' view of the generators (not pickled)
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._any_reset = False
        self._bind_views()

    def __getstate__(self):
        d = self.__dict__.copy()
        d["_streams"] = None  # rebuilt from the generators at the next reset
        return d

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._bind_views()

    def _bind_views(self) -> None:
        # contiguous 1-D views of the kernel's action, reward and step-counter rows (the step's
        # prologue and epilogue read and write them; views do not survive pickling)
        self._action_view = self.core.F[self.core.action_rows if self._corners > 1 else self.core.action_row]
        self._reward_view = self.core.F[self.core.reward_row]
        self._t_view = self.core.t

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=None)
        n = self.num_envs
        self._rngs = car_generators(self._rngs, seed, n)
        self._streams = car_streams(self._rngs, self.core.backend, self._streams)
        idx = np.arange(n)
        self.core.reset_cars(idx, self._rngs, self._streams)
        self._needs_reset[:] = False
        self._any_reset = False
        return self.core.observe_reset(), {}

    # ------------------------------------------------------------------ step
    def _load_actions(self, actions) -> None:
        """Check the actions and put them into the kernel's action row (one pass for float
        arrays of the right size; anything else goes through ``check_action``'s messages)."""
        core = self.core
        a = np.asarray(actions)
        m = self.num_envs * self._corners
        if a.dtype in (np.float32, np.float64) and a.size == m:
            if self._corners > 1 and kn.load_corner_actions(a.reshape(-1), self._action_view, core.backend):
                return
            if self._corners == 1 and kn.load_actions(a.reshape(-1), self._action_view, core.backend):
                return
        core.set_actions(check_action(actions, m))  # the size or the NaN / inf message

    def step(self, actions):
        if self._rngs is None:
            raise ResetNeeded("AeroQuarterCarVectorEnv: call reset() before step()")
        core = self.core
        n = self.num_envs
        if self._any_reset and self._needs_reset.all():  # NEXT_STEP: every car starts a new episode
            core.reset_cars(np.arange(n), self._rngs, self._streams)
            self._needs_reset[:] = False
            self._any_reset = False
            check_action(actions, n * self._corners)  # (ignored, but still checked)
            zeros = np.zeros(n)
            terms = {k: zeros.copy() for k in core.reward_term_names()}
            return (core.observe_reset(), zeros, np.zeros(n, dtype=bool), np.zeros(n, dtype=bool),
                    {"reward_terms": terms})
        self._load_actions(actions)
        obs = np.empty((n, self._obs_dim), dtype=np.float32)
        core.kfn(*core.kargs, obs)
        obs = core.with_preview(obs)
        reward = np.empty(n)
        truncated = np.empty(n, dtype=bool)
        n_end = kn.finish_step(self._reward_view, self._t_view, self.limit, reward, truncated, core.backend)
        terms = core.terms()
        infos: dict[str, Any] = {"reward_terms": terms}
        steps = core.t
        if self._any_reset:  # NEXT_STEP: some cars start a new episode in this step
            idx = np.flatnonzero(self._needs_reset)
            core.reset_cars(idx, [self._rngs[i] for i in idx], self._streams)
            obs[idx] = core.observe_reset(idx)
            reward[idx] = 0.0
            for v in terms.values():
                v[idx] = 0.0
            truncated[idx] = False
            n_end = int(np.count_nonzero(truncated))
            self._needs_reset[idx] = False
            self._any_reset = False
        if n_end:
            done = np.flatnonzero(truncated)
            infos.update(self._episode_end(done, steps))
            if self.autoreset_mode == AutoresetMode.SAME_STEP:
                final = np.full(n, None, dtype=object)
                last = obs[done].copy()
                for j, i in enumerate(done):
                    final[i] = last[j]
                infos["final_obs"] = final
                infos["_final_obs"] = truncated.copy()
                core.reset_cars(done, [self._rngs[i] for i in done], self._streams)
                obs[done] = core.observe_reset(done)
            else:
                self._needs_reset[done] = True
                self._any_reset = True
        return obs, reward, np.zeros(n, dtype=bool), truncated, infos

    def _episode_end(self, done: np.ndarray, steps: np.ndarray) -> dict[str, Any]:
        core = self.core
        lengths = steps[done]
        metrics: dict[str, np.ndarray] = {}
        for length in np.unique(lengths):
            sel = done[lengths == length]
            for k, v in core.episode_metric_arrays(sel, int(length)).items():
                if k == "iri" and core.profile_road:
                    continue  # None in a single env's metrics: not a numeric entry
                if k not in metrics:
                    metrics[k] = np.zeros(self.num_envs)
                metrics[k][sel] = v
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[done] = True
        return {"metrics": metrics, "_metrics": mask}

    def close_extras(self, **kwargs: Any) -> None:
        pass
