"""The one factory of training vector environments (and the RNG bookkeeping of resumes).

``make_training_vec_env(env_kwargs, n_envs, seed, backend)`` is the only place that builds the
environments an agent trains on; the trainer wraps the result in ``VecNormalize``.

Backends
--------
``"dummy"`` (default)
    stable-baselines3's ``DummyVecEnv`` over ``n_envs`` ``gym.make("AeroQuarterCar-v0", **env_kwargs)``
    (each in a ``Monitor``), exactly what rl_zoo3 builds.
``"native"``
    The batched native vector env through an SB3 ``VecEnv`` adapter (``aero_env.sb3``); accepted
    once that adapter exists.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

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


def make_training_vec_env(env_kwargs: dict[str, Any] | None, n_envs: int, seed: int | None,
                          backend: str = "dummy", reward_baseline: str = "none"):
    """An SB3 ``VecEnv`` of ``n_envs`` AeroQuarterCar environments.

    Env i is reset with road seed ``seed + i`` at its first reset (SB3's convention); later
    episodes continue that env's generator.  ``seed=None`` leaves the seeding to the caller.
    ``reward_baseline="passive_twin"`` wraps each env in :class:`PassiveBaselineReward`
    (dummy backend only).
    """
    import aero_env  # noqa: F401  (registers the env id)

    env_kwargs = dict(env_kwargs or {})
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    if reward_baseline not in ("none", "passive_twin"):
        raise ValueError(f"reward_baseline must be 'none' or 'passive_twin', got {reward_baseline!r}")
    if backend == "native":
        if reward_baseline != "none":
            raise ValueError("reward_baseline='passive_twin' needs backend='dummy'")
        return _native_vec_env(env_kwargs, n_envs, seed)
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    steps = episode_steps(env_kwargs)

    def make_one() -> gym.Env:
        env = gym.make(aero_env.ENV_ID, max_episode_steps=steps, **env_kwargs)
        if reward_baseline == "passive_twin":
            env = PassiveBaselineReward(env)
        return Monitor(env)

    venv = DummyVecEnv([make_one] * n_envs)
    if seed is not None:
        venv.seed(seed)
    return venv


def _native_vec_env(env_kwargs: dict[str, Any], n_envs: int, seed: int | None):
    try:
        from aero_env import sb3 as sb3_adapter  # type: ignore[attr-defined]
    except ImportError:
        raise ValueError("backend='native' needs the SB3 adapter aero_env/sb3.py, which does not exist yet; "
                         "use backend='dummy'") from None
    factory = getattr(sb3_adapter, "make_sb3_vec_env", None)
    if factory is None:
        raise ValueError("backend='native': aero_env.sb3 has no make_sb3_vec_env(env_kwargs, n_envs, seed); "
                         "wire its adapter class here (agents/envs.py)")
    return factory(env_kwargs, n_envs, seed)


# ---------------------------------------------------------------------- resume support
def _base_envs(venv) -> list[gym.Env] | None:
    """The gymnasium envs under SB3 VecEnv wrappers (None when the backend has none)."""
    v = venv
    while not hasattr(v, "envs") and hasattr(v, "venv"):
        v = v.venv
    return list(v.envs) if hasattr(v, "envs") else None


def get_rng_states(venv) -> list[dict[str, Any]] | None:
    """Bit-generator states of each training env (JSON-able), to continue the roads on resume."""
    getter = getattr(_innermost(venv), "get_rng_states", None)
    if getter is not None:  # a native adapter may provide its own
        return getter()
    envs = _base_envs(venv)
    if envs is None:
        return None
    return [e.unwrapped.np_random.bit_generator.state for e in envs]


def set_rng_states(venv, states: list[dict[str, Any]] | None) -> bool:
    """Restore :func:`get_rng_states`; cancel pending reset seeds.  False if impossible."""
    inner = _innermost(venv)
    if hasattr(inner, "_seeds"):
        inner._seeds = [None] * inner.num_envs  # the next reset must not re-seed
    if not states:
        return False
    setter = getattr(inner, "set_rng_states", None)
    if setter is not None:
        setter(states)
        return True
    envs = _base_envs(venv)
    if envs is None or len(envs) != len(states):
        return False
    for e, st in zip(envs, states, strict=True):
        gen = np.random.Generator(getattr(np.random, st["bit_generator"])())
        gen.bit_generator.state = st
        e.unwrapped.np_random = gen
    return True


def _innermost(venv):
    v = venv
    while hasattr(v, "venv") and v.venv is not None:
        v = v.venv
    return v
