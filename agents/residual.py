"""A learned actor on a classical front end: a residual on ``lqg``, or ``lqg``'s Kalman filter as its memory.

* The **residual** ``{"base": "lqg", "scale": s}`` (``aero-bench.residual_on``; ``ppo-residual``): the action
  parameterisation ``a = clip(a_lqg + scale r, -1, 1)``; ``a_lqg = -K x_{k|k}`` is :class:`baselines.lqg.LQGPolicy`'s
  command on its own Kalman estimate, which is fed the applied (clipped) command, as ``lqg`` feeds its own.  The
  learned policy reads ``f = [sensors (8), a_lqg, x_{k|k} / state scale (13)]`` (22 entries) and outputs ``r``;
  with ``r = 0`` (a bounded-mean policy at initialisation) the agent *is* ``lqg``, bit for bit.
* The **observer** ``"kalman"`` (``aero-bench.observer``; ``ppo``): the same filter, no base command.  The policy
  reads ``f = [sensors (8), x_{k|k} / state scale (13)]`` (21 entries) and commands alone, ``a = clip(r, -1, 1)``:
  a policy with memory, learnt from scratch.

Everything a car needs is ``lqg``'s (the tyre deflection and the command it applied) plus the sensors.

One definition of each front end (:class:`baselines.residual.LQGResidual`, :class:`baselines.residual.KalmanObserver`,
registered by the application: ``baselines`` and ``agents`` do not import each other) serves the places that use
it: the training wrapper (:class:`FrontEndVecEnv`), the evaluated and shipped agent (:class:`FrontEndAgent` around
the weights-only actor of the features; the manifest's ``residual`` or ``observer`` entry) and the studies
``benchmarks/ppo_residual_lqg.py`` and ``benchmarks/generalist_condition.py --observer``.  agents/README.md, "PPO
as a residual on lqg, with the privileged critic" and "PPO with a Kalman filter's memory".
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from aero_env.policy import Policy

#: The classical policies a residual can be learned on (``aero-bench.residual_on``; the manifest's ``residual.base``).
RESIDUAL_BASES = ("lqg",)


#: The classical observers an actor can read (``aero-bench.observer``; the manifest's ``observer``).
OBSERVERS = ("kalman",)

#: The entries of a run's meta / a manifest that put a front end before the actor (at most one of them).
FRONT_KEYS = ("residual", "observer")

#: The front ends an application may register, by kind (the name of their entry in a run's meta / a manifest).
_KNOWN = {"residual": RESIDUAL_BASES, "observer": OBSERVERS}

#: Registered front ends by (kind, name): a residual base's factory ``scale -> front end`` (as
#: :class:`baselines.residual.LQGResidual`), an observer's ``() -> front end`` (as
#: :class:`baselines.residual.KalmanObserver`); the application (``aero_bench``) registers them.
_REGISTRY: dict[tuple[str, str], Any] = {}


def register_front_end(kind: str, name: str, factory) -> None:
    """Make ``factory`` the front end ``name`` of ``kind`` (``"residual"``: one of :data:`RESIDUAL_BASES`,
    called with the scale; ``"observer"``: one of :data:`OBSERVERS`, called with no argument)."""
    if name not in _KNOWN.get(kind, ()):
        raise ValueError(f"unknown front end {kind} {name!r}; known: {_KNOWN}")
    _REGISTRY[kind, name] = factory


def _factory(kind: str, name: str):
    """The registered factory of the front end ``name`` of ``kind`` (ValueError naming it if none is)."""
    if (kind, name) not in _REGISTRY:
        raise ValueError(f"the {kind} {name!r} is not registered: the application provides it (import aero_bench, "
                         f"as the aero-bench command does, or agents.residual.register_front_end)")
    return _REGISTRY[kind, name]


class FrontEndAgent(Policy):
    """An actor on a front end's features (:class:`baselines.residual.LQGResidual`, :class:`~baselines.residual.
    KalmanObserver`) behind the controller interface: the sensors in, the command out, the Kalman filter's
    prediction carried in ``predict``'s ``state``.

    Attributes ``name``, ``algo``, ``manifest``, ``files_sha256``, ``path`` and ``env_id`` are the actor's.
    """

    observation_set = "sensors"

    def __init__(self, actor, front) -> None:
        self.actor, self.front = actor, front
        self.name = actor.name
        self.env_id = getattr(actor, "env_id", "AeroQuarterCar-v0")

    def __getattr__(self, attr: str) -> Any:  # algo, manifest, files_sha256, path ... (the actor's)
        if attr in ("actor", "front"):
            raise AttributeError(attr)
        return getattr(self.actor, attr)

    def check_config(self, config) -> None:
        self.front.check_config(config)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        obs = obs.reshape(1, -1) if single else obs
        f, xf, a0 = self.front.features(obs, state, episode_start)
        r, _ = self.actor.predict(f, deterministic=True)
        a = self.front.command(a0, r)
        actions = a[:, None].astype(np.float32)
        return (actions[0] if single else actions), self.front.next_state(xf, a)


def spec_error(spec: Any) -> str | None:
    """Why ``spec`` is not a ``residual`` entry ``{"base": one of RESIDUAL_BASES, "scale": a finite number > 0}``
    (None: it is one).  The one check of a run's, a manifest's and a base's residual."""
    ok = (isinstance(spec, dict) and set(spec) == {"base", "scale"} and spec["base"] in RESIDUAL_BASES
          and isinstance(spec["scale"], (int, float)) and not isinstance(spec["scale"], bool)
          and math.isfinite(spec["scale"]) and spec["scale"] > 0)
    return None if ok else (f"residual must be {{'base': one of {list(RESIDUAL_BASES)}, 'scale': a finite number "
                            f"> 0}}, got {spec!r}")


def front_entries(entries: Mapping[str, Any]) -> dict[str, Any]:
    """The front-end entries (:data:`FRONT_KEYS`) of a run's meta, a manifest or a config, None values left out."""
    return {k: entries[k] for k in FRONT_KEYS if entries.get(k) is not None}


def front_error(entries: Mapping[str, Any]) -> str | None:
    """Why ``entries``' front end (``residual``: :func:`spec_error`; ``observer``: one of :data:`OBSERVERS`; not
    both) is not one (None: it is one, or there is none)."""
    front = front_entries(entries)
    if len(front) > 1:
        return f"residual and observer exclude each other, got both: {front!r}"
    if "residual" in front:
        return spec_error(front["residual"])
    if "observer" in front and front["observer"] not in OBSERVERS:
        return f"observer must be one of {list(OBSERVERS)}, got {front['observer']!r}"
    return None


def front_of(entries: Mapping[str, Any]):
    """The front end of a run's meta / a manifest (:func:`front_entries`; None: the actor acts alone)."""
    err = front_error(entries)
    if err is not None:
        raise ValueError(err)
    front = front_entries(entries)
    if "observer" in front:
        return _factory("observer", front["observer"])()
    return residual_of(front.get("residual"))


def residual_of(spec: dict[str, Any] | None):
    """The residual base of a manifest's / a run's ``residual`` entry ``{"base": "lqg", "scale": s}`` (None: none)."""
    if spec is None:
        return None
    err = spec_error(spec)
    if err is not None:
        raise ValueError(err)
    return _factory("residual", spec["base"])(float(spec["scale"]))


class FrontEndVecEnv:
    """The training wrapper: the policy observes the front end's features and acts with ``r``; the env gets
    the command.  Built as a ``VecEnvWrapper`` subclass on first use."""

    def __new__(cls, venv, front):
        return _front_end_class()(venv, front)


@functools.cache
def _front_end_class():
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class _FrontEnd(VecEnvWrapper):
        __doc__ = FrontEndVecEnv.__doc__

        def __init__(self, venv, front) -> None:
            self.front = front
            d = front.feature_dim(int(venv.observation_space.shape[0]))
            super().__init__(venv, observation_space=spaces.Box(-np.inf, np.inf, (d,), np.float32))
            self.xf = self.a0 = self.xp = None

        def reset(self):
            obs = self.venv.reset()
            f, self.xf, self.a0 = self.front.features(obs, None, np.ones(self.num_envs, bool))
            return f

        def step_async(self, actions) -> None:
            a = self.front.command(self.a0, actions)
            self.xp = self.front.next_state(self.xf, a)
            self.venv.step_async(a[:, None].astype(np.float32))

        def step_wait(self):
            obs, reward, dones, infos = self.venv.step_wait()
            for i in np.flatnonzero(dones):
                t = infos[i].get("terminal_observation")
                if t is not None:
                    infos[i]["terminal_observation"] = self.front.features(
                        np.asarray(t, np.float32)[None], self.xp[i:i + 1], np.zeros(1, bool))[0][0]
            f, self.xf, self.a0 = self.front.features(obs, self.xp, dones)
            return f, reward, dones, infos

    return _FrontEnd
