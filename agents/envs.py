"""The one factory of training vector environments (and the RNG bookkeeping of resumes).

``make_training_vec_env(env_kwargs, n_envs, seed, backend, reward_baseline, env_id)`` is the only
place that builds the environments an agent trains on; the trainer wraps the result in
``VecNormalize``.  ``env_id`` is ``AeroQuarterCar-v0`` (default) or ``AeroFullCar-v0`` (35
observations, 4 actions: the config's top-level section names it).

Backends
--------
``"dummy"`` (default)
    stable-baselines3's ``DummyVecEnv`` over ``n_envs`` ``gym.make(env_id, **env_kwargs)``
    (each in a ``Monitor``), exactly what rl_zoo3 builds.
``"native"``
    The batched native vector env through the SB3 ``VecEnv`` adapter
    (:func:`aero_env.sb3.make_sb3_vec_env`): one core for all cars, what makes many-car (and
    full-car) training fast; with ``reward_baseline="passive_twin"`` a passive vector env runs in
    lockstep (:class:`PassiveTwinVecEnv`), and a ``VecMonitor`` records the episode returns.
    ``critic_observation="state"`` appends what only the simulator knows for a privileged critic
    (:class:`PrivilegedCriticVecEnv`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from agents.config import CRITIC_OBSERVATIONS

BACKENDS = ("dummy", "native")


def episode_steps(env_kwargs: dict[str, Any]) -> int:
    """Control steps of one episode of ``env_kwargs`` (``duration_s * control_hz``)."""
    from aero_env.config import make_config

    return make_config(**env_kwargs).task.episode_steps


class PassiveBaselineReward(gym.Wrapper):
    """Reward minus the reward of a passive car (alpha = 0) on the same road.

    A second, passive environment with the same configuration runs in lockstep; before each
    reset it takes a copy of the wrapped env's generator state, so it draws the same road
    (the road draws do not depend on the actions).  The subtracted reward does not depend on
    the policy, so the optimal policy is unchanged; the episode mean of the new reward
    estimates J_RH(passive) - J_RH(policy), i.e. the road-holding improvement as a fraction,
    and the road-driven variance common to both cars cancels.  ``info["passive_reward"]``
    holds the subtracted term.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        from aero_env.env import AeroQuarterCarEnv

        self.twin = AeroQuarterCarEnv(config=env.unwrapped.config)
        self._zero = np.zeros(1, dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is None:
            state = self.env.unwrapped.np_random.bit_generator.state
        obs, info = self.env.reset(seed=seed, options=options)
        if seed is None:
            gen = np.random.Generator(getattr(np.random, state["bit_generator"])())
            gen.bit_generator.state = state
            self.twin.np_random = gen
            self.twin.reset()
        else:
            self.twin.reset(seed=seed)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        _, passive, _, _, _ = self.twin.step(self._zero)
        info["passive_reward"] = passive
        return obs, reward - passive, terminated, truncated, info


#: The environments ``aero-bench train`` trains on (a config's section names one).
TRAIN_ENV_IDS = ("AeroQuarterCar-v0", "AeroFullCar-v0")


def make_training_vec_env(env_kwargs: dict[str, Any] | None, n_envs: int, seed: int | None,
                          backend: str = "dummy", reward_baseline: str = "none", env_id: str | None = None,
                          corner_weights: Sequence[float] | None = None, action_range: float | None = None,
                          critic_observation: str = "sensors", front: dict[str, Any] | None = None):
    """An SB3 ``VecEnv`` of ``n_envs`` environments ``env_id`` (default ``AeroQuarterCar-v0``).

    Env i is reset with road seed ``seed + i`` at its first reset (SB3's convention); later
    episodes continue that env's generator.  ``seed=None`` leaves the seeding to the caller.
    ``reward_baseline="passive_twin"`` subtracts the reward of a passive car on the same road:
    each env in :class:`PassiveBaselineReward` (dummy backend), or :class:`PassiveTwinVecEnv`
    around the native adapter.  ``corner_weights`` (full car, native backend): weights of the
    corners' road-holding terms (:class:`PassiveTwinVecEnv`).  ``action_range``: the policy's
    actions in ``[-action_range, action_range]``, clipped to the env's bounds
    (:class:`ActionRangeVecEnv`).  ``critic_observation="state"`` (native backend): the observation
    is followed by the simulator's states (:class:`PrivilegedCriticVecEnv`), for a privileged critic.
    ``front={"residual": {"base": "lqg", "scale": s}}``: the policy observes and acts as a residual on
    ``lqg``; ``front={"observer": "kalman"}``: it also reads ``lqg``'s Kalman estimate
    (:class:`agents.residual.FrontEndVecEnv`; inside the privileged critic's entries).
    """
    import aero_env  # noqa: F401  (registers the env id)

    env_id = aero_env.ENV_ID if env_id is None else env_id
    env_kwargs = dict(env_kwargs or {})
    if env_id not in TRAIN_ENV_IDS:
        raise ValueError(f"env_id must be one of {list(TRAIN_ENV_IDS)}, got {env_id!r}")
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    if reward_baseline not in ("none", "passive_twin"):
        raise ValueError(f"reward_baseline must be 'none' or 'passive_twin', got {reward_baseline!r}")
    if action_range is not None and not (np.isfinite(action_range) and action_range > 0):
        raise ValueError(f"action_range must be a finite number > 0, got {action_range!r}")
    if critic_observation not in CRITIC_OBSERVATIONS:
        raise ValueError(f"critic_observation must be one of {list(CRITIC_OBSERVATIONS)}, got {critic_observation!r}")
    if critic_observation == "state" and backend != "native":
        raise ValueError(f"critic_observation='state' needs backend='native' (the simulator's states), got {backend!r}")
    if backend == "native":
        venv = _native_vec_env(env_kwargs, n_envs, seed, env_id, reward_baseline, corner_weights)
    elif corner_weights is not None:
        raise ValueError("corner_weights need backend='native'")
    else:
        venv = _dummy_vec_env(env_kwargs, n_envs, seed, env_id, reward_baseline)
    if front:
        from agents.residual import FrontEndVecEnv, front_of

        venv = FrontEndVecEnv(venv, front_of(front))
    if critic_observation == "state":
        venv = PrivilegedCriticVecEnv(venv)
    return venv if action_range is None else ActionRangeVecEnv(venv, action_range)


def _dummy_vec_env(env_kwargs: dict[str, Any], n_envs: int, seed: int | None, env_id: str, reward_baseline: str):
    """SB3's ``DummyVecEnv`` of ``n_envs`` monitored single envs (what rl_zoo3 builds)."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    steps = episode_steps(env_kwargs)

    def make_one() -> gym.Env:
        env = gym.make(env_id, max_episode_steps=steps, **env_kwargs)
        if reward_baseline == "passive_twin":
            env = PassiveBaselineReward(env)
        return Monitor(env)

    venv = DummyVecEnv([make_one] * n_envs)
    if seed is not None:
        venv.seed(seed)
    return venv


class ActionRangeVecEnv:
    """The policy acts in ``[-r, r]`` (``r = action_range``); the env receives ``clip(a, low, high)``.

    The wrapped env's action space is ``[low, high]`` (``[-1, 1]``: the airfoil's +-15 deg stop);
    this wrapper's is ``[-r, r]`` per dimension, so SB3's squashed actors (SAC, TD3) rescale their
    ``tanh`` output to it.  With ``r > 1`` the stop is reached at ``tanh(u) = 1 / r``, a finite
    pre-squash value, instead of ``u -> inf``, where SAC's log-probability (its entropy bonus) falls
    without bound: saturating the airfoil no longer costs entropy.  The clip is the env's own
    (it clips actions outside the stop, ``aero_env/env.py``), so an evaluation env fed the
    model's unclipped actions acts alike: the exported weights-only agent stores ``[-r, r]`` as
    ``action_low`` / ``action_high`` and reproduces the trained actions.  A ``VecEnvWrapper``
    subclass built on first use (stable-baselines3 is imported then).
    """

    def __new__(cls, venv, action_range: float):
        return _action_range_class()(venv, action_range)


@functools.cache
def _action_range_class():
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class _Range(VecEnvWrapper):
        __doc__ = ActionRangeVecEnv.__doc__

        def __init__(self, venv, action_range: float) -> None:
            inner = venv.action_space
            if not isinstance(inner, spaces.Box):
                raise ValueError(f"action_range needs a Box action space, got {inner}")
            r = float(action_range)
            if not (np.isfinite(r) and r > 0):
                raise ValueError(f"action_range must be a finite number > 0, got {action_range!r}")
            self.range = r
            self.env_low, self.env_high = inner.low.astype(np.float32), inner.high.astype(np.float32)
            space = spaces.Box(-r, r, shape=inner.shape, dtype=np.float32)
            super().__init__(venv, action_space=space)

        def to_env(self, actions: np.ndarray) -> np.ndarray:
            """The env's action of the policy's ``actions``: clipped to the env's bounds (the stop)."""
            return np.clip(np.asarray(actions, dtype=np.float32), self.env_low, self.env_high)

        def step_async(self, actions: np.ndarray) -> None:
            self.venv.step_async(self.to_env(actions))

        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            return self.venv.step_wait()

    return _Range


def _native_vec_env(env_kwargs: dict[str, Any], n_envs: int, seed: int | None, env_id: str,
                    reward_baseline: str, corner_weights: Sequence[float] | None = None):
    from stable_baselines3.common.vec_env import VecMonitor

    from aero_env.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(env_kwargs, n_envs, seed, env_id=env_id)
    if reward_baseline == "passive_twin" or corner_weights is not None:
        venv = PassiveTwinVecEnv(venv, twin=reward_baseline == "passive_twin", corner_weights=corner_weights)
    return VecMonitor(venv)


def corner_rewards(core) -> np.ndarray:
    """Each corner's road-holding reward term of the last step (N, C): the quarter car's j_rh term
    ``-y_c^2 / E_passive[y_c^2]`` of corner c (its ``road_holding_signal`` and normaliser); their
    mean is the full car's road-holding term."""
    from aero_env.dynamics import OUT, OUTPUT_NAMES

    y, d, C = core.outputs(), len(OUTPUT_NAMES), core.C
    rows = core.F[core._ab + core.aux.rhn:core._ab + core.aux.rhn + C]
    return np.stack([-(y[:, c * d + OUT["road_holding_signal"]] ** 2) / rows[c] for c in range(C)], axis=1)


class PassiveTwinVecEnv:
    """Reward shaping on the native adapter (all cars at once): the passive-twin baseline of
    :class:`PassiveBaselineReward`, and/or corner weights of the full car's road-holding term.

    ``twin=True``: the reward minus that of a passive car (action 0 at every corner) on the same
    road.  A second native vector env of the same configuration is reset with the same seeds and
    stepped in lockstep (same episode length, same-step auto-reset), so each passive car's generator
    draws exactly the roads of its car (the road draws do not depend on the actions).

    ``corner_weights=(w_FL, w_FR, w_RL, w_RR)``: the road-holding term is ``sum_c w_c r_c / sum_c w_c``
    instead of the corners' mean (``r_c`` from :func:`corner_rewards`; the other reward terms are
    unchanged; the twin's reward is weighted alike).  The objective changes (a weighted J_RH), so
    this is a training device: larger front weights give the front corners' actions, whose gains
    are smaller than those of the rear corners (which can use the front sensors as preview), a
    larger share of the advantage.

    ``infos[i]["passive_reward"]`` is not filled (one dict per car per step is what makes
    ``DummyVecEnv`` slow).  :meth:`get_rng_states` / :meth:`set_rng_states` act on both envs.
    Built as a ``VecEnvWrapper`` subclass on first use (stable-baselines3 is imported then).
    """

    def __new__(cls, venv, twin: bool = True, corner_weights: Sequence[float] | None = None):
        return _passive_twin_class()(venv, twin, corner_weights)


class AppendedObservationVecEnv:
    """The observation followed by ``features()`` (N, k) float32, per-car entries read after each step.

    A terminal observation (an episode's end, for the bootstrap of a truncation) gets the features read
    before the step: the adapter has reset the car by the time the step returns.  Built as a
    ``VecEnvWrapper`` subclass on first use.
    """

    def __new__(cls, venv, features, k: int):
        return _appended_class()(venv, features, k)


@functools.cache
def _appended_class():
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class _Appended(VecEnvWrapper):
        __doc__ = AppendedObservationVecEnv.__doc__

        def __init__(self, venv, features, k: int) -> None:
            self.sensor_dim = int(venv.observation_space.shape[0])
            super().__init__(venv, observation_space=spaces.Box(-np.inf, np.inf, (self.sensor_dim + k,), np.float32))
            self.features, self._before = features, None

        def _features(self) -> np.ndarray:
            return np.asarray(self.features(), dtype=np.float32)

        def reset(self):
            return np.concatenate([self.venv.reset(), self._features()], axis=1)

        def step_async(self, actions) -> None:
            self._before = self._features()
            self.venv.step_async(actions)

        def step_wait(self):
            obs, reward, dones, infos = self.venv.step_wait()
            for i in np.flatnonzero(dones):
                t = infos[i].get("terminal_observation")
                if t is not None:
                    infos[i]["terminal_observation"] = np.concatenate([t, self._before[i]])
            return np.concatenate([obs, self._features()], axis=1), reward, dones, infos

    return _Appended


def native_core(venv):
    """The simulator core under a native-backend chain (ValueError for another backend)."""
    cores = [v.core for v in _chain(venv) if "core" in vars(v)]
    if len(cores) != 1:
        raise ValueError("needs the native backend (one simulator core)")
    return cores[0]


def PrivilegedCriticVecEnv(venv):  # noqa: N802  (a wrapper's constructor)
    """The observation (the sensors), then the car's simulator states and, with the passive-twin
    baseline, its passive twin's: ``[obs, core.x, twin.core.x]`` (:class:`AppendedObservationVecEnv`),
    for a privileged critic.

    The reward is made of states the sensors do not show (the road height, the airfoil's chain, the
    road-holding weight filter, and the twin's, whose reward is subtracted); a critic that reads them
    estimates the advantages the actor learns from far better (agents/README.md, "A privileged
    critic").  The actor reads the first ``sensor_dim`` entries only (:class:`agents.policies.
    ActorCriticExtractor`), so the trained policy needs nothing a car cannot measure.  A terminal
    observation carries the states one step before the episode's end.  Native backend only.
    """
    twins = [v.twin for v in _chain(venv) if vars(v).get("twin") is not None]
    cores = [native_core(venv)] + [t.core for t in twins]
    wrapped = AppendedObservationVecEnv(venv, lambda: np.concatenate([c.x for c in cores], axis=1),
                                        sum(c.x.shape[1] for c in cores))
    wrapped.cores = cores
    return wrapped


def _weight_offsets(corner_weights: Sequence[float], inner) -> np.ndarray:
    """``w~_c - 1`` (w~ the weights scaled to mean 1): the reward is ``r + sum_c (w~_c - 1) r_c / C``."""
    w = np.asarray(corner_weights, dtype=float)
    C = inner.core.C
    if w.shape != (C,) or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError(f"corner_weights must be {C} non-negative numbers (not all 0), got {list(corner_weights)}")
    if inner.config.reward.mode != "j_rh":
        raise ValueError(f"corner_weights weigh the j_rh reward's corners; the env's reward is "
                         f"{inner.config.reward.mode!r}")
    return w * C / w.sum() - 1.0


@functools.cache
def _passive_twin_class():
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from gymnasium.vector import AutoresetMode

    from aero_env.vector_env import AeroQuarterCarVectorEnv

    class _Twin(VecEnvWrapper):
        __doc__ = PassiveTwinVecEnv.__doc__

        def __init__(self, venv, twin: bool = True, corner_weights: Sequence[float] | None = None) -> None:
            super().__init__(venv)
            inner = venv.venv  # the adapter's AeroQuarterCarVectorEnv
            self.twin = None
            if twin:
                self.twin = AeroQuarterCarVectorEnv(venv.num_envs, max_episode_steps=inner.limit, config=inner.config,
                                                    autoreset_mode=AutoresetMode.SAME_STEP, metrics=inner.metrics)
            self._zero = np.zeros((venv.num_envs, int(np.prod(venv.action_space.shape))), dtype=np.float32)
            self.weights = None if corner_weights is None else _weight_offsets(corner_weights, inner)

        def _weighted(self, reward: np.ndarray, core) -> np.ndarray:
            if self.weights is None:
                return reward
            return reward + corner_rewards(core) @ self.weights / core.C

        def reset(self):
            seeds = list(getattr(self.venv, "_seeds", [None] * self.num_envs))
            obs = self.venv.reset()
            if self.twin is not None:
                self.twin.reset(seed=seeds)
            return obs

        def step_wait(self):
            obs, reward, dones, infos = self.venv.step_wait()
            reward = self._weighted(reward, self.venv.venv.core)
            if self.twin is not None:
                _, passive, _, _, _ = self.twin.step(self._zero)
                passive = self._weighted(passive.astype(np.float32), self.twin.core)
                # both float32 first (as the adapter returns the car's): a passive policy earns exactly 0
                reward = reward - passive
            return obs, np.asarray(reward, dtype=np.float32), dones, infos

        def get_rng_states(self):
            return self.venv.get_rng_states()

        def set_rng_states(self, states) -> None:
            self.venv.set_rng_states(states)
            if self.twin is not None:
                self.twin._rngs = [_generator(st) for st in states]

        def close(self) -> None:
            if self.twin is not None:
                self.twin.close()
            self.venv.close()

    return _Twin




def _generator(state: dict[str, Any]) -> np.random.Generator:
    gen = np.random.Generator(getattr(np.random, state["bit_generator"])())
    gen.bit_generator.state = state
    return gen


# ---------------------------------------------------------------------- resume support
def _base_envs(venv) -> list[gym.Env] | None:
    """The gymnasium envs under SB3 VecEnv wrappers (None when the backend has none)."""
    v = venv
    while not hasattr(v, "envs") and hasattr(v, "venv"):
        v = v.venv
    return list(v.envs) if hasattr(v, "envs") else None


def _chain(venv) -> list[Any]:
    """``venv`` and the vec envs it wraps (``.venv``), outermost first."""
    out, v = [venv], venv
    while hasattr(v, "venv") and v.venv is not None:
        v = v.venv
        out.append(v)
    return out


def _provider(venv, method: str):
    """The outermost object of the chain with ``method`` (a native adapter, the passive twin), or None."""
    return next((getattr(v, method) for v in _chain(venv) if callable(getattr(v, method, None))), None)


def get_rng_states(venv) -> list[dict[str, Any]] | None:
    """Bit-generator states of each training env (JSON-able), to continue the roads on resume."""
    getter = _provider(venv, "get_rng_states")
    if getter is not None:  # a native adapter provides its own
        return getter()
    envs = _base_envs(venv)
    if envs is None:
        return None
    return [e.unwrapped.np_random.bit_generator.state for e in envs]


def set_rng_states(venv, states: list[dict[str, Any]] | None) -> bool:
    """Restore :func:`get_rng_states`; cancel pending reset seeds.  False if impossible."""
    for v in _chain(venv):
        if isinstance(getattr(v, "_seeds", None), list):
            v._seeds = [None] * v.num_envs  # the next reset must not re-seed
    if not states:
        return False
    setter = _provider(venv, "set_rng_states")
    if setter is not None:
        setter(states)
        return True
    envs = _base_envs(venv)
    if envs is None or len(envs) != len(states):
        return False
    for e, st in zip(envs, states, strict=True):
        e.unwrapped.np_random = _generator(st)
    return True


def _innermost(venv):
    v = venv
    while hasattr(v, "venv") and v.venv is not None:
        v = v.venv
    return v
