"""``lqg`` designed on the full car (``AeroFullCar-v0``): one centralised LQG for the four airfoils.

The quarter car's :mod:`baselines.lqg` on the coupled model of :mod:`aero_env.full_car`:

* **Design model.** The environment's own exact discrete model
  (:func:`aero_env.full_car.discrete.build_full_car_discrete_model`, the one the simulator steps)
  restricted to the states the control can affect or needs to know: car (14), road (both tracks
  and the rear wheels' Pade delay chains: 4 + 2 N, N = 8 at 200 km/h), the four airfoil chains
  (16) and the four road-holding weight filters (16): 66 states at 200 km/h.  The comfort
  filters and the passive twin do not feed back and are dropped (checked: no entry of the
  transition matrix leads from them to the design states).  Command: the four normalised angle
  commands (fraction of the stall angle), zero-order held over the control period.
* **Cost** the quarter car's J_RH-shaped one summed over the corners,
  sum_c y_rh,c^2 / E_passive[y_rh,c^2] + rho a_c^2 (the full car's reward is its mean over the
  corners, with ``effort_weight = rho``), rho = :data:`baselines.lqg.EFFORT_WEIGHT`;
  ``baselines.riccati.solve_dare`` (scipy's) on the 66-state model.
* **Filter.** Kalman filter in filter form (x_{k|k}, the current measurement) on the same model,
  process noise the exact Van Loan road-noise covariance of the model (both tracks and the delay
  chains), fed the quarter car's measurement at every corner: the four tyre deflections
  (``{corner}_tire_deflection``) and the applied, saturated commands clip(a, -1, 1); with
  ``body_imu=True`` also the body IMU (``heave_accel``, ``pitch_rate``, ``roll_rate``).
  Measurement noise: the quarter car's regularisation, ``meas_noise_rel`` times each sensor's
  passive RMS.  The front tyre deflections tell the filter the front road, and the delay chain
  carries it to the rear wheels L / V later: the coupled design previews the rear road through
  the model (no preview sensor).
* **Condition.** The gains depend on the condition (speed, airfoil area, roughness through the
  passive normalisers) and on the car's parameters.  ``check_config`` (called by
  :func:`aero_env.evaluation.evaluate_policy` before every run) re-designs for the environment's
  configuration (its car, tracks, airfoil, servo, speed, area and IRI: the model the simulator
  steps); designs are cached per configuration (:func:`design`, ~0.3 s each).  Used outside the
  evaluator, the policy acts with the design of its constructor's condition (default nominal).
  Randomised conditions use the configuration's nominal condition (one design for all cars).

Rate-specific like the quarter car's ``lqg``: designed for ``control_hz`` and refusing another rate.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import numpy as np

from aero_env import FULL_CAR_ENV_ID
from aero_env.arrays import one_blas_thread
from aero_env.params import TaskParams
from aero_env.policy import PerCorner, Policy
from baselines.lqg import EFFORT_WEIGHT, MEAS_NOISE_REL, LQGPolicy
from baselines.riccati import solve_dare

CORNERS = ("fl", "fr", "rl", "rr")
DESIGN_BLOCKS = ("CAR", "ROAD", "AERO", "RH")
BODY_IMU = ("heave_accel", "pitch_rate", "roll_rate")
#: The quarter car's full_state scales of the airfoil chain [alpha, alpha_rate, x1, x2] (indices 5-8).
_CHAIN_SCALE_INDEX = slice(5, 9)


def _nominal_config(speed_kmh: float = 200.0, iri: float = 3.5, airfoil_area: float = 0.1,
                    control_hz: float = TaskParams().control_hz):
    from aero_env.config import make_config

    return make_config(vehicle="full_car", speed_kmh=speed_kmh, iri=iri, airfoil_area=airfoil_area,
                       control_hz=control_hz)


def condition_key(config) -> tuple:
    """What the design depends on in an environment's configuration (hashable)."""
    return (config.full_car, config.two_track, config.airfoil, config.servo, float(config.task.speed_kmh),
            float(config.road.alpha_r), float(config.task.control_dt), int(config.task.substeps),
            float(config.reward.band_hz), float(config.road.iri))


def design_model(key: tuple) -> dict[str, Any]:
    """The design model of a condition (:func:`condition_key`): the simulator's discrete model on the
    66 design states, per unit normalised command, road noise for sigma = 1 m.

    Returns
    -------
    dict
        ``Phi`` (n, n), ``Gam`` (n, 4), ``Qw`` (n, n) road noise over one period (sigma = 1 m),
        ``C_rh`` (4, n) the corners' road-holding signals, ``rh_norm`` (4,) their passive mean
        squares at the condition's IRI, ``C_y`` (k, n) the measured outputs ``y_names``,
        ``y_var`` (k,) their passive mean squares (sigma = 1 m), ``states`` (indexes into the
        full model), ``state_names``, ``scale`` (n,) the Riccati solvers' state scaling,
        ``sigma`` [m], ``alpha_max`` [rad], ``model`` (the full discrete model).
    """
    from aero_env.full_car.discrete import reduced_lyapunov
    from aero_env.full_car.models import cached_full_car_model, full_car_stationary_factor
    from aero_env.full_car.plant import continuous_full_car_plant
    from aero_env.models import sigma_for_iri
    from aero_env.observation import observation_scales

    body, tracks, airfoil, servo, speed_kmh, alpha_r, control_dt, substeps, band_hz, iri = key
    V = speed_kmh / 3.6
    m = cached_full_car_model(body, tracks, airfoil, servo, V, alpha_r, control_dt, substeps, band_hz)
    idx = np.concatenate([np.arange(m.n_states)[m.slices[b]] for b in DESIGN_BLOCKS])
    rest = np.setdiff1d(np.arange(m.n_states), idx)
    if np.any(m.Ad[np.ix_(idx, rest)] != 0.0):
        raise AssertionError("the dropped states (comfort filters, passive twin) feed the design states")
    amax = float(airfoil.stall_angle)
    Phi = m.Ad[np.ix_(idx, idx)]
    Gam = m.Bu[idx] * amax
    Lw = m.noise_factor[idx]
    Qw = Lw @ Lw.T
    C_rh = np.array([m.C_out[m.out(f"{c}_road_holding_signal"), idx] for c in CORNERS])
    sigma = sigma_for_iri(float(iri), float(alpha_r))
    # passive stationary covariance of the noisy design states (sigma = 1 m): the state scaling and
    # the measured outputs' passive variances
    L0 = full_car_stationary_factor(body, tracks, airfoil, servo, V, alpha_r)[idx]
    P0 = L0 @ L0.T
    scale = np.sqrt(np.maximum(np.diag(P0), 0.0))
    qc = observation_scales("full_state")[_CHAIN_SCALE_INDEX]
    aero = np.arange(m.n_states)[m.slices["AERO"]]
    scale[np.isin(idx, aero)] = np.tile(qc, 4)
    if np.any(scale <= 0.0):
        raise AssertionError("a design state without a scale")
    cp = continuous_full_car_plant(body, tracks, airfoil, servo, V, alpha_r, band_hz)
    y_names = tuple(f"{c}_tire_deflection" for c in CORNERS) + BODY_IMU
    C_y = np.array([m.C_out[m.out(n), idx] for n in y_names])
    y_var = np.array([reduced_lyapunov(cp.A, cp.b_noise, m.C_out[m.out(n)], 2.0 * alpha_r * V)[0, 0]
                      for n in y_names])
    return {"Phi": Phi, "Gam": Gam, "Qw": 0.5 * (Qw + Qw.T), "C_rh": C_rh, "rh_norm": m.rh_norm * sigma**2,
            "C_y": C_y, "y_var": y_var, "y_names": y_names, "states": idx,
            "state_names": tuple(m.state_names[i] for i in idx), "scale": scale, "sigma": sigma,
            "alpha_max": amax, "model": m}


def scaled_lq(dm: dict[str, Any], effort_weight: float = EFFORT_WEIGHT) -> dict[str, np.ndarray]:
    """The J_RH-shaped LQ problem of a design model (:func:`design_model`) in scaled coordinates x / d.

    Stage cost sum_c y_rh,c^2 / rh_norm_c + rho a_c^2 (the four corners, normalised commands).

    Returns
    -------
    dict
        ``d`` (n,) the scales, ``Phi`` (n, n), ``Gam`` (n, 4), ``Q`` (n, n), ``R`` (4, 4) = rho I,
        ``P`` (n, n) the DARE solution (the infinite tail's weight), ``K`` (4, n) the LQR gain
        (a = -K x_scaled): the form :func:`baselines.qp.condense` takes.
    """
    d = dm["scale"]
    Phi = dm["Phi"] / d[:, None] * d[None, :]
    Gam = dm["Gam"] / d[:, None]
    C = dm["C_rh"] * d[None, :]
    Q = C.T @ (C / dm["rh_norm"][:, None]) + 1e-12 * np.eye(d.size)
    R = float(effort_weight) * np.eye(Gam.shape[1])
    X = solve_dare(Phi, Gam, Q, R)
    K = np.linalg.solve(R + Gam.T @ X @ Gam, Gam.T @ X @ Phi)
    return {"d": d, "Phi": Phi, "Gam": Gam, "Q": Q, "R": R, "P": 0.5 * (X + X.T), "K": K}


def lqr_gain(dm: dict[str, Any], effort_weight: float = EFFORT_WEIGHT) -> np.ndarray:
    """K (4, n) of a = -K x minimising sum_k sum_c y_rh,c,k^2 / rh_norm_c + rho a_c,k^2 (SI states;
    solved in scaled coordinates, :func:`scaled_lq`)."""
    s = scaled_lq(dm, effort_weight)
    return s["K"] / s["d"][None, :]


def kalman_gain(dm: dict[str, Any], rows: np.ndarray, meas_noise_rel: float = MEAS_NOISE_REL
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Filter-form gain M (n, k) of x_{k|k} = x_{k|k-1} + M (y_k - C x_{k|k-1}), the measurement noise
    covariance Rv (k, k) and the prediction error covariance P (n, n), all for sigma = 1 m (the gain
    does not depend on sigma: process and measurement noise both scale with sigma^2).

    ``rows`` selects the measured outputs among ``dm["y_names"]``; Rv = diag(meas_noise_rel^2 x their
    passive mean squares).  Solved in scaled coordinates.
    """
    d = dm["scale"]
    Phi = dm["Phi"] / d[:, None] * d[None, :]
    C = dm["C_y"][rows] * d[None, :]
    Qw = dm["Qw"] / np.outer(d, d) + 1e-12 * np.eye(d.size)
    Rv = np.diag(meas_noise_rel**2 * dm["y_var"][rows])
    P = solve_dare(Phi.T, C.T, Qw, Rv)
    M = np.linalg.solve(C @ P @ C.T + Rv, C @ P).T
    return M * d[:, None], Rv, P * np.outer(d, d)


@functools.lru_cache(maxsize=64)
@one_blas_thread
def design(key: tuple, effort_weight: float = EFFORT_WEIGHT, meas_noise_rel: float = MEAS_NOISE_REL,
           body_imu: bool = False) -> dict[str, Any]:
    """The gains of a condition (:func:`condition_key`), cached: ``K`` (4, n), ``M`` (n, k), ``Rv``,
    ``P`` (prediction error covariance, sigma = 1 m), ``rows`` (measured outputs) and the design model."""
    dm = design_model(key)
    rows = np.arange(7 if body_imu else 4)
    K = lqr_gain(dm, effort_weight)
    M, Rv, P = kalman_gain(dm, rows, meas_noise_rel)
    return {"K": K, "M": M, "Rv": Rv, "P": P, "rows": rows, "C": dm["C_y"][rows], "dm": dm}


class FullCarLQGPolicy(Policy):
    """``lqg-fullcar`` (and ``lqg`` on ``AeroFullCar-v0``): the full car's centralised LQG (module doc).

    Reads observation entries 0, 8, 16, 24 (``{fl,fr,rl,rr}_tire_deflection``), with ``body_imu``
    also 32-34 (``heave_accel``, ``pitch_rate``, ``roll_rate``), multiplied back by the full car's
    observation scales.  ``state`` is the prediction x_{k|k-1} (N, n), zeroed per car on
    ``episode_start``; each call corrects it with the current measurements, acts on x_{k|k} and
    predicts with the applied commands clip(a, -1, 1) (the environment's saturation).
    """

    name = "lqg-fullcar"
    env_id = FULL_CAR_ENV_ID
    observation_set = "sensors"
    rate_specific = True
    uses = tuple(f"{c}_tire_deflection" for c in CORNERS)

    def __init__(self, control_hz: float = TaskParams().control_hz, effort_weight: float = EFFORT_WEIGHT,
                 meas_noise_rel: float = MEAS_NOISE_REL, body_imu: bool = False, adapt: bool = True,
                 speed_kmh: float = 200.0, iri: float = 3.5, airfoil_area: float = 0.1) -> None:
        from aero_env.full_car.models import observation_names, observation_scales

        self.control_hz = float(control_hz)
        self.effort_weight = float(effort_weight)
        self.meas_noise_rel = float(meas_noise_rel)
        self.body_imu = bool(body_imu)
        self.adapt = bool(adapt)
        names = observation_names()
        self.obs_index = np.array([names.index(n) for n in
                                   (tuple(f"{c}_tire_deflection" for c in CORNERS) + (BODY_IMU if body_imu else ()))])
        self.obs_scale = np.asarray(observation_scales(), dtype=float)[self.obs_index]
        if self.body_imu:
            self.uses = self.uses + BODY_IMU
        self._use(_nominal_config(speed_kmh, iri, airfoil_area, self.control_hz))

    def _use(self, config) -> None:
        g = design(condition_key(config), self.effort_weight, self.meas_noise_rel, self.body_imu)
        self.gains = g
        self.K, self.M, self.C = g["K"], g["M"], g["C"]
        self.Phi, self.Gam = g["dm"]["Phi"], g["dm"]["Gam"]
        self.n = self.Phi.shape[0]

    def check_config(self, config) -> None:
        hz = float(config.task.control_hz)
        if abs(hz - self.control_hz) > 1e-9 * self.control_hz:
            raise ValueError(
                f"policy {self.name!r} was designed for control_hz={self.control_hz:g}, but the environment "
                f"runs at control_hz={hz:g}; build it for that rate with make_policy({self.name!r}, control_hz={hz:g})")
        if config.vehicle != "full_car":
            raise ValueError(f"policy {self.name!r} acts on {FULL_CAR_ENV_ID} (vehicle='full_car'), "
                             f"the environment is a {config.vehicle}")
        if config.observation.kind != self.observation_set:
            raise ValueError(f"policy {self.name!r} needs observation={self.observation_set!r}, "
                             f"the environment gives {config.observation.kind!r}")
        if self.adapt:
            self._use(config)  # the design of the environment's own model (cached per configuration)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """See :meth:`aero_env.policy.Policy.predict`: (35,) or (N, 35) observations, float32 actions (4,) or (N, 4)."""
        from baselines.policies import ClassicalPolicy

        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None, :] if single else obs
        xp = ClassicalPolicy._controller_state(state, batch.shape[0], self.n, episode_start)
        xf = self._estimate(batch, xp)
        a = -(xf @ self.K.T)
        out = a.astype(np.float32)
        return (out[0] if single else out), self._predict(xf, a)

    def _estimate(self, batch: np.ndarray, xp: np.ndarray) -> np.ndarray:
        """The filter's correction x_{k|k} (N, n) [SI design states] of the predictions ``xp`` (N, n) with
        the measurements of the observations ``batch`` (N, 35)."""
        y = batch[:, self.obs_index] * self.obs_scale
        return xp + (y - xp @ self.C.T) @ self.M.T

    def _predict(self, xf: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The filter's prediction x_{k+1|k} (N, n) from x_{k|k} and the applied commands clip(a, -1, 1) (N, 4)."""
        return xf @ self.Phi.T + np.clip(a, -1.0, 1.0) @ self.Gam.T


def closed_loop_matrix(policy: FullCarLQGPolicy) -> np.ndarray:
    """Discrete closed loop (no saturation) of the design model and the filter, state (x, x_{k|k-1})."""
    Phi, Gam, K, M, C = policy.Phi, policy.Gam, policy.K, policy.M, policy.C
    IMC = np.eye(policy.n) - M @ C
    # a = -K (xp + M (C x - C xp)) = -K M C x - K (I - M C) xp
    Kx, Kp = K @ M @ C, K @ IMC
    top = np.hstack([Phi - Gam @ Kx, -Gam @ Kp])
    bot = np.hstack([Phi @ M @ C - Gam @ Kx, Phi @ IMC - Gam @ Kp])
    return np.vstack([top, bot])


def full_state_map(cfg, dm: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """(index, scale) of the design states of ``dm`` in the ``full_state`` observation of ``cfg``: the
    design state vector (SI) is ``observation[..., index] * scale``.

    Raises
    ------
    AssertionError
        If the observation's state order is not the design model's.
    """
    from aero_env.full_car.models import full_state_names, full_state_scales

    # the environment's layout at this speed: its delay chains have the design model's Pade order
    road = dataclasses.replace(cfg.two_track, pade_order=dm["model"].pade_order)
    names = full_state_names(cfg.full_car, road)
    if tuple(names[i] for i in dm["states"]) != dm["state_names"]:
        raise AssertionError("the full_state observation's order is not the design model's")
    idx = dm["states"]
    return idx, np.asarray(full_state_scales(cfg.full_car, road))[idx]


class FullStateLQRPolicy(Policy):
    """``lqr-fullcar``: ``lqg``'s state feedback a = -K x on the simulator's true design states
    (``observation="full_state"``: the road, both tracks and the rear wheels' delay chains known exactly,
    i.e. the rear road of the next wheelbase).  Not realisable (the road is not measured): the
    full-information bound of every preview (``docs/baselines.md``, "Wheelbase preview").  Designed at
    ``control_hz`` for the environment's own condition (its speed sets the delay chains' order), like
    ``lqg-fullcar``."""

    name = "lqr-fullcar"
    realisable = False  # reads the road and its delay chains
    env_id = FULL_CAR_ENV_ID
    observation_set = "full_state"
    rate_specific = True

    def __init__(self, control_hz: float = TaskParams().control_hz, effort_weight: float = EFFORT_WEIGHT) -> None:
        self.control_hz = float(control_hz)
        self.effort_weight = float(effort_weight)
        self._use(_nominal_config(control_hz=self.control_hz))

    def _use(self, cfg) -> None:
        g = design(condition_key(cfg), self.effort_weight)
        self.idx, self.scale = full_state_map(cfg, g["dm"])
        self.K = g["K"]

    def check_config(self, config) -> None:
        if config.vehicle != "full_car" or config.observation.kind != "full_state":
            raise ValueError(f"policy {self.name!r} acts on {FULL_CAR_ENV_ID} with observation='full_state'")
        hz = float(config.task.control_hz)
        if abs(hz - self.control_hz) > 1e-9 * self.control_hz:
            raise ValueError(f"policy {self.name!r} was designed for control_hz={self.control_hz:g}, the "
                             f"environment runs at control_hz={hz:g}")
        self._use(config)  # the design of the environment's own model (cached per configuration)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        x = np.asarray(observation, dtype=np.float64)[..., self.idx] * self.scale
        return (-(x @ self.K.T)).astype(np.float32), state


class LQGPerCornerPolicy(PerCorner):
    """``lqg-per-corner``: the quarter car's ``lqg`` (:class:`baselines.lqg.LQGPolicy`) at every corner of
    ``AeroFullCar-v0`` on its own tyre deflection (:class:`aero_env.policy.PerCorner`), the decentralised
    reference of :class:`FullCarLQGPolicy`."""

    name = "lqg-per-corner"
    rate_specific = True
    uses = tuple(f"{c}_tire_deflection" for c in CORNERS)

    def __init__(self, control_hz: float = TaskParams().control_hz, **kwargs: Any) -> None:
        super().__init__(LQGPolicy(control_hz=control_hz, **kwargs))
        self.name = "lqg-per-corner"
