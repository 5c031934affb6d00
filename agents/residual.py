"""A learned residual on ``lqg``: the action parameterisation ``a = clip(a_lqg + scale r, -1, 1)``.

``a_lqg = -K x_{k|k}`` is :class:`baselines.lqg.LQGPolicy`'s command on its own Kalman estimate, which is fed
the applied (clipped) command, as ``lqg`` feeds its own.  The learned policy reads the features

    f = [sensors (8), a_lqg, x_{k|k} / state scale (13)]            (22 entries)

and outputs ``r``; with ``r = 0`` (a bounded-mean policy at initialisation) the agent *is* ``lqg``, bit for bit.
Everything a car needs is ``lqg``'s (the tyre deflection and the command it applied) plus the sensors.

One definition of the features and of the command (:class:`baselines.residual.LQGResidual`, registered by the
application as the base ``"lqg"``: ``baselines`` and ``agents`` do not import each other) serves the three places
that use them:
the training wrapper (:class:`ResidualVecEnv`, ``aero-bench.residual_on: lqg``), the evaluated and shipped agent
(:class:`ResidualAgent` around the weights-only actor of the features; the manifest's ``residual`` entry) and the
study ``benchmarks/ppo_residual_lqg.py``.  agents/README.md, "PPO as a residual on lqg, with the privileged critic".
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from aero_env.policy import Policy

#: The classical policies a residual can be learned on (``aero-bench.residual_on``; the manifest's ``residual.base``).
RESIDUAL_BASES = ("lqg",)


#: Residual bases by name: a factory ``scale -> base`` (the base's ``features``, ``command``, ``next_state`` and
#: ``feature_dim``, as :class:`baselines.residual.LQGResidual`), registered by the application (``aero_bench``).
_BASES: dict[str, Any] = {}


def register_base(name: str, factory) -> None:
    """Make ``factory(scale)`` the residual base ``name`` (one of :data:`RESIDUAL_BASES`)."""
    if name not in RESIDUAL_BASES:
        raise ValueError(f"unknown residual base {name!r}; known: {list(RESIDUAL_BASES)}")
    _BASES[name] = factory


class ResidualAgent(Policy):
    """An actor on a residual base's features (:class:`baselines.residual.LQGResidual`) behind the controller
    interface: the sensors in, the command out, the Kalman filter's prediction carried in ``predict``'s ``state``.

    Attributes ``name``, ``algo``, ``manifest``, ``files_sha256``, ``path`` and ``env_id`` are the actor's.
    """

    observation_set = "sensors"

    def __init__(self, actor, residual) -> None:
        self.actor, self.residual = actor, residual
        self.name = actor.name
        self.env_id = getattr(actor, "env_id", "AeroQuarterCar-v0")

    def __getattr__(self, attr: str) -> Any:  # algo, manifest, files_sha256, path ... (the actor's)
        if attr in ("actor", "residual"):
            raise AttributeError(attr)
        return getattr(self.actor, attr)

    def check_config(self, config) -> None:
        self.residual.check_config(config)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        obs = obs.reshape(1, -1) if single else obs
        f, xf, a0 = self.residual.features(obs, state, episode_start)
        r, _ = self.actor.predict(f, deterministic=True)
        a = self.residual.command(a0, r)
        actions = a[:, None].astype(np.float32)
        return (actions[0] if single else actions), self.residual.next_state(xf, a)


def spec_error(spec: Any) -> str | None:
    """Why ``spec`` is not a ``residual`` entry ``{"base": one of RESIDUAL_BASES, "scale": a finite number > 0}``
    (None: it is one).  The one check of a run's, a manifest's and a base's residual."""
    ok = (isinstance(spec, dict) and set(spec) == {"base", "scale"} and spec["base"] in RESIDUAL_BASES
          and isinstance(spec["scale"], (int, float)) and not isinstance(spec["scale"], bool)
          and math.isfinite(spec["scale"]) and spec["scale"] > 0)
    return None if ok else (f"residual must be {{'base': one of {list(RESIDUAL_BASES)}, 'scale': a finite number "
                            f"> 0}}, got {spec!r}")


def residual_of(spec: dict[str, Any] | None):
    """The residual base of a manifest's / a run's ``residual`` entry ``{"base": "lqg", "scale": s}`` (None: none)."""
    if spec is None:
        return None
    err = spec_error(spec)
    if err is not None:
        raise ValueError(err)
    if spec["base"] not in _BASES:
        raise ValueError(f"the residual base {spec['base']!r} is not registered: the application provides it "
                         f"(import aero_bench, as the aero-bench command does, or agents.residual.register_base)")
    return _BASES[spec["base"]](float(spec["scale"]))


class ResidualVecEnv:
    """The training wrapper: the policy observes the base's features and acts with ``r``; the env gets
    the command.  Built as a ``VecEnvWrapper`` subclass on first use."""

    def __new__(cls, venv, residual):
        return _residual_class()(venv, residual)


@functools.cache
def _residual_class():
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class _Residual(VecEnvWrapper):
        __doc__ = ResidualVecEnv.__doc__

        def __init__(self, venv, residual) -> None:
            self.residual = residual
            d = residual.feature_dim(int(venv.observation_space.shape[0]))
            super().__init__(venv, observation_space=spaces.Box(-np.inf, np.inf, (d,), np.float32))
            self.xf = self.a0 = self.xp = None

        def reset(self):
            obs = self.venv.reset()
            f, self.xf, self.a0 = self.residual.features(obs, None, np.ones(self.num_envs, bool))
            return f

        def step_async(self, actions) -> None:
            a = self.residual.command(self.a0, actions)
            self.xp = self.residual.next_state(self.xf, a)
            self.venv.step_async(a[:, None].astype(np.float32))

        def step_wait(self):
            obs, reward, dones, infos = self.venv.step_wait()
            for i in np.flatnonzero(dones):
                t = infos[i].get("terminal_observation")
                if t is not None:
                    infos[i]["terminal_observation"] = self.residual.features(
                        np.asarray(t, np.float32)[None], self.xp[i:i + 1], np.zeros(1, bool))[0][0]
            f, self.xf, self.a0 = self.residual.features(obs, self.xp, dones)
            return f, reward, dones, infos

    return _Residual
