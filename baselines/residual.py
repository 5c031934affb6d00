"""``lqg``'s side of a learned actor on a classical front end (:mod:`agents.residual`).

Two front ends share ``lqg``'s Kalman filter (:class:`baselines.lqg.LQGPolicy`, fed the applied, clipped command
as ``lqg`` feeds its own; ``x_{k|k}`` its estimate, scaled by the design's state scales):

* :class:`KalmanObserver`, the observer ``"kalman"``: the actor reads ``f = [sensors (8), x_{k|k} / scale (13)]``
  (21 entries) and commands alone, ``a = clip(r, -1, 1)``.  A policy with memory: the filter is a fixed linear
  memory of the sensors designed from the model; the actor learns from scratch what to do with it.
* :class:`LQGResidual`, the residual base ``"lqg"``: the actor reads ``f = [sensors (8), a_lqg, x_{k|k} / scale
  (13)]`` (22 entries) and the command is ``clip(a_lqg + scale r, -1, 1)``, ``a_lqg = -K x_{k|k}``; with ``r = 0``
  the agent is ``lqg``, bit for bit.

The application registers them (``aero_bench``, :func:`agents.residual.register_front_end`): ``baselines`` and
``agents`` do not import each other.
"""

from __future__ import annotations

import numpy as np

from baselines.lqg import LQGPolicy, _state_scale


class KalmanObserver:
    """``lqg``'s Kalman filter as the actor's memory (designed at ``control_hz``); the actor commands alone.

    ``features(obs, xp, episode_start) -> (f, xf, a0)`` from the sensors (N, 8) and the filter's one-step
    prediction ``xp`` (N, 13) or None (zeroed per car on ``episode_start``), ``a0`` the base command (zero here);
    ``command(a0, r)`` the applied command; ``next_state(xf, a)`` the prediction for the next step under the applied
    command.
    """

    def __init__(self, control_hz: float | None = None) -> None:
        self.lqg = LQGPolicy() if control_hz is None else LQGPolicy(control_hz=control_hz)
        self.inv_scale = 1.0 / _state_scale()[: self.lqg.n]
        self.n = self.lqg.n

    def check_config(self, config) -> None:
        """``lqg``'s: the environment's control rate and observation set are the design's."""
        self.lqg.check_config(config)

    def feature_dim(self, n_sensors: int) -> int:
        return n_sensors + self.n

    def features(self, obs: np.ndarray, xp: np.ndarray | None, episode_start) -> tuple[np.ndarray, ...]:
        xf = self.lqg._estimate(np.asarray(obs, dtype=np.float64), xp, episode_start)
        f = np.concatenate([obs, xf * self.inv_scale], axis=1).astype(np.float32)
        return f, xf, np.zeros(xf.shape[0])

    def command(self, a0: np.ndarray, r) -> np.ndarray:
        return np.clip(np.asarray(r, dtype=np.float64).reshape(-1), -1.0, 1.0)

    def next_state(self, xf: np.ndarray, a: np.ndarray) -> np.ndarray:
        return self.lqg._predict(xf, a)


class LQGResidual(KalmanObserver):
    """The features and the command of a residual of scale ``scale`` on ``lqg`` (designed at ``control_hz``):
    :class:`KalmanObserver`'s, with ``lqg``'s command ``a0 = a_lqg`` among the features and under the command."""

    def __init__(self, scale: float = 1.0, control_hz: float | None = None) -> None:
        super().__init__(control_hz)
        self.scale = float(scale)  # (checked by agents.residual.spec_error)

    def feature_dim(self, n_sensors: int) -> int:
        return n_sensors + 1 + self.n

    def features(self, obs: np.ndarray, xp: np.ndarray | None, episode_start) -> tuple[np.ndarray, ...]:
        xf = self.lqg._estimate(np.asarray(obs, dtype=np.float64), xp, episode_start)
        a0 = -(xf @ self.lqg.K)
        f = np.concatenate([obs, a0[:, None], xf * self.inv_scale], axis=1).astype(np.float32)
        return f, xf, a0

    def command(self, a0: np.ndarray, r) -> np.ndarray:
        return np.clip(a0 + self.scale * np.asarray(r, dtype=np.float64).reshape(-1), -1.0, 1.0)
