"""``lqg-preview``: the full car's LQG (:mod:`baselines.lqg_full_car`) that also reads the wheelbase
preview (``AeroFullCar-v0`` with ``preview=True``, :mod:`aero_env.preview`).

* **Design model.** ``lqg``'s 66-state design model (the simulator's own exact discrete model,
  :func:`baselines.lqg_full_car.design_model`: car, both tracks with the rear wheels' Pade delay
  chains, airfoil chains, road-holding filters) augmented with the preview's delay line: 2 D
  states z_j = (FL, FR tyre deflection) of j steps ago, z_1+ = C_f x, z_j+ = z_(j-1)
  (D = :func:`aero_env.preview.preview_steps`, 9 at 200 km/h and 200 Hz).  The preview entries
  ``rl_preview_tire_deflection`` and ``rr_preview_tire_deflection`` are measurements of z_D: the
  front wheels' road input (through their tyre deflections) observed through the exact delay
  line, while the model carries the same road to the rear wheels through its Pade chain.
* **Cost** and **state feedback**: ``lqg``'s (the delay line is neither controllable nor in the
  cost, so the augmented Riccati gain is ``lqg``'s with zeros on z).
* **Filter.** Kalman filter in filter form on the augmented model, measurements the four tyre
  deflections and the two preview entries, each with ``lqg``'s measurement noise rule
  (``meas_noise_rel`` x its passive RMS, the preview's the front corner's).  For the first D steps
  of an episode the preview entries are 0 (nothing measured yet): the filter then uses the
  steady gain of the four tyre deflections on the same augmented model (a step counter in the
  policy's state).
* **What it needs on a real car**: ``lqg``'s (tyre-deflection estimates at the four corners, the
  full-car model with the wheelbase and the speed) plus the front tyre deflections passed back to
  the rear controller one wheelbase later over the car's bus.

Information: the preview is a function of measurements the filter has already used (the front tyre
deflections of D steps ago), so on the exact model it cannot lower the filter's error; the tests
and ``docs/baselines.md`` ("Wheelbase preview") give the measured covariances and road holding.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from aero_env.arrays import one_blas_thread
from aero_env.params import TaskParams
from baselines.lqg import EFFORT_WEIGHT, MEAS_NOISE_REL
from baselines.lqg_full_car import CORNERS, FullCarLQGPolicy, condition_key, design, design_model
from baselines.riccati import solve_dare

#: The preview entries the filter reads (the front tyre deflections passed back), rear-left then rear-right.
PREVIEW_ENTRIES = ("rl_preview_tire_deflection", "rr_preview_tire_deflection")
_FRONT = ("fl_tire_deflection", "fr_tire_deflection")


def preview_delay(key: tuple) -> int:
    """D [control steps] of a condition (:func:`baselines.lqg_full_car.condition_key`), as the env's."""
    from aero_env.preview import preview_steps

    body, speed_kmh, control_dt = key[0], key[4], key[6]
    return int(preview_steps(body.wheelbase, speed_kmh, 1.0 / control_dt))


def augmented_model(key: tuple) -> dict[str, Any]:
    """``lqg``'s design model with the preview's delay line (module doc).

    Returns
    -------
    dict
        ``Phi`` (n + 2 D, n + 2 D), ``Gam``, ``Qw`` (sigma = 1 m), ``C_y`` (6, n + 2 D) the four tyre
        deflections then the two preview entries, ``y_var`` (6,) their passive mean squares,
        ``scale`` (n + 2 D,), ``D``, ``n`` (the plant's design states), ``dm`` (``lqg``'s design model).
    """
    dm = design_model(key)
    D = preview_delay(key)
    n = dm["Phi"].shape[0]
    na = n + 2 * D
    front = np.array([dm["y_names"].index(f) for f in _FRONT])
    Cf = dm["C_y"][front]
    Phi = np.zeros((na, na))
    Phi[:n, :n] = dm["Phi"]
    Phi[n:n + 2, :n] = Cf  # z_1+ = C_f x
    for j in range(1, D):  # z_(j+1)+ = z_j
        Phi[n + 2 * j:n + 2 * j + 2, n + 2 * (j - 1):n + 2 * j] = np.eye(2)
    Gam = np.zeros((na, dm["Gam"].shape[1]))
    Gam[:n] = dm["Gam"]
    Qw = np.zeros((na, na))
    Qw[:n, :n] = dm["Qw"]
    C_y = np.zeros((6, na))
    C_y[:4, :n] = dm["C_y"][:4]
    C_y[4:, n + 2 * (D - 1):] = np.eye(2)  # the preview: z_D, the front tyre deflections D steps ago
    y_var = np.concatenate([dm["y_var"][:4], dm["y_var"][front]])
    scale = np.concatenate([dm["scale"], np.tile(np.sqrt(dm["y_var"][front]), D)])
    return {"Phi": Phi, "Gam": Gam, "Qw": Qw, "C_y": C_y, "y_var": y_var, "scale": scale, "D": D, "n": n,
            "dm": dm}


def kalman_gain(am: dict[str, Any], rows: np.ndarray, meas_noise_rel: float = MEAS_NOISE_REL
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Filter-form gain M, measurement noise Rv and prediction error covariance P (sigma = 1 m) of the
    augmented model on the measurements ``rows`` of ``am["C_y"]`` (as :func:`baselines.lqg_full_car.kalman_gain`)."""
    d = am["scale"]
    Phi = am["Phi"] / d[:, None] * d[None, :]
    C = am["C_y"][rows] * d[None, :]
    Qw = am["Qw"] / np.outer(d, d) + 1e-12 * np.eye(d.size)
    Rv = np.diag(meas_noise_rel**2 * am["y_var"][rows])
    P = solve_dare(Phi.T, C.T, Qw, Rv)
    M = np.linalg.solve(C @ P @ C.T + Rv, C @ P).T
    return M * d[:, None], Rv, P * np.outer(d, d)


@functools.lru_cache(maxsize=64)
@one_blas_thread
def preview_design(key: tuple, effort_weight: float = EFFORT_WEIGHT, meas_noise_rel: float = MEAS_NOISE_REL
                   ) -> dict[str, Any]:
    """The gains of a condition, cached: ``K`` (4, n + 2 D) (``lqg``'s, zeros on the delay line), the
    filter with the preview ``M`` (n + 2 D, 6) / ``P`` and without it ``M0`` (n + 2 D, 4) / ``P0``
    (the first D steps), ``C`` (6, n + 2 D), ``D``, the augmented model ``am``."""
    am = augmented_model(key)
    n, na = am["n"], am["Phi"].shape[0]
    K = np.zeros((4, na))
    K[:, :n] = design(key, effort_weight, meas_noise_rel)["K"]
    M, Rv, P = kalman_gain(am, np.arange(6), meas_noise_rel)
    M0, _, P0 = kalman_gain(am, np.arange(4), meas_noise_rel)
    return {"K": K, "M": M, "Rv": Rv, "P": P, "M0": M0, "P0": P0, "C": am["C_y"], "D": am["D"], "am": am}


class FullCarPreviewLQGPolicy(FullCarLQGPolicy):
    """``lqg-preview``: the full car's LQG with the wheelbase preview (module doc).

    Reads ``{fl,fr,rl,rr}_tire_deflection`` (entries 0, 8, 16, 24) and ``rl_preview_tire_deflection``,
    ``rr_preview_tire_deflection`` (entries 35, 43 of ``preview=True``), multiplied back by their
    scales.  ``state`` (N, n + 2 D + 1): the prediction x_{k|k-1} and the steps since the episode's
    start.  Needs ``preview`` with ``tire_deflection`` (:meth:`env_kwargs` asks for ``preview=True``).
    """

    name = "lqg-preview"
    uses = tuple(f"{c}_tire_deflection" for c in CORNERS) + PREVIEW_ENTRIES

    def __init__(self, control_hz: float = TaskParams().control_hz, effort_weight: float = EFFORT_WEIGHT,
                 meas_noise_rel: float = MEAS_NOISE_REL, adapt: bool = True, speed_kmh: float = 200.0,
                 iri: float = 3.5, airfoil_area: float = 0.1) -> None:
        super().__init__(control_hz=control_hz, effort_weight=effort_weight, meas_noise_rel=meas_noise_rel,
                         adapt=adapt, speed_kmh=speed_kmh, iri=iri, airfoil_area=airfoil_area)
        from aero_env.full_car.models import observation_names, observation_scales
        from aero_env.preview import preview_names

        names = observation_names() + preview_names(("tire_deflection",))
        scales = np.concatenate([observation_scales(), observation_scales()[[names.index(f) for f in _FRONT]]])
        self.obs_names = tuple(f"{c}_tire_deflection" for c in CORNERS) + PREVIEW_ENTRIES
        self.obs_scale = scales[[names.index(f) for f in self.obs_names]]
        self.obs_index = None  # (set by check_config from the environment's observation names)

    def env_kwargs(self) -> dict[str, Any]:
        return {"preview": True}

    def _use(self, config) -> None:
        g = preview_design(condition_key(config), self.effort_weight, self.meas_noise_rel)
        self.gains = g
        self.K, self.M, self.M0, self.C, self.D = g["K"], g["M"], g["M0"], g["C"], g["D"]
        self.Phi, self.Gam = g["am"]["Phi"], g["am"]["Gam"]
        self.n = self.Phi.shape[0]

    def check_config(self, config) -> None:
        super().check_config(config)
        if "tire_deflection" not in config.observation.preview:
            raise ValueError(f"policy {self.name!r} reads the wheelbase preview's tyre deflections: it needs "
                             f"preview=True (or a list with 'tire_deflection'), the environment has "
                             f"preview={list(config.observation.preview)!r}")
        from aero_env.full_car.models import observation_names
        from aero_env.preview import preview_names

        names = observation_names() + preview_names(config.observation.preview)
        self.obs_index = np.array([names.index(f) for f in self.obs_names])

    def _index(self, width: int) -> np.ndarray:
        if self.obs_index is not None:
            return self.obs_index
        from aero_env.full_car.models import observation_names
        from aero_env.observation import SENSOR_NAMES
        from aero_env.preview import preview_names

        names = observation_names() + preview_names(SENSOR_NAMES)  # preview=True, used outside the evaluator
        if width != len(names):
            raise ValueError(f"policy {self.name!r} needs AeroFullCar-v0 with preview=True ({len(names)} entries), "
                             f"got observations of {width}")
        return np.array([names.index(f) for f in self.obs_names])

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """See :meth:`aero_env.policy.Policy.predict`: float32 actions (4,) or (N, 4)."""
        from baselines.policies import ClassicalPolicy

        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None, :] if single else obs
        s = ClassicalPolicy._controller_state(state, batch.shape[0], self.n + 1, episode_start)
        xp, k = s[:, :self.n], s[:, self.n]
        y = batch[:, self._index(batch.shape[1])] * self.obs_scale
        innov = y - xp @ self.C.T
        warm = k >= self.D  # the preview holds a measurement (D steps since the episode's start)
        xf = xp + np.where(warm[:, None], innov @ self.M.T, innov[:, :4] @ self.M0.T)
        a = -(xf @ self.K.T)
        applied = np.clip(a, -1.0, 1.0)
        s_next = np.empty_like(s)
        s_next[:, :self.n] = xf @ self.Phi.T + applied @ self.Gam.T
        s_next[:, self.n] = k + 1.0
        out = a.astype(np.float32)
        return (out[0] if single else out), s_next
