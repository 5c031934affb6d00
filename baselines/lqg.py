"""LQR and LQG references: H2-optimal linear controllers for the benchmark's own objective.

These are *not* the paper's controllers.  They are the strongest linear references for what
the leaderboard scores: their cost is the reward's J_RH-shaped tyre deflection
(``road_holding_signal`` of :mod:`aero_env.dynamics`, i.e. (s + alpha_r V) times a 20 Hz
4th-order Butterworth applied to z_def, so its mean square estimates J_RH), plus an effort
weight on the normalised command:

    J = E[ y_rh^2 / E_passive[y_rh^2] + rho a^2 ],   a = alpha_command / 15 deg,

which is exactly the environment's reward with ``effort_weight = rho`` (without saturation).

Design model: the simulator's augmented plant (:func:`aero_env.dynamics.continuous_plant`)
restricted to the states the control can affect or needs to know, in the simulator's order:
car (4), road height (1), airfoil chain (4: servo angle and rate, two Jones lag states) and
the road-holding weight filter (4), 13 states; the comfort filter and the passive twin are
dropped (they do not feed back).  It is discretised exactly (zero-order hold of the command
over the control period, road noise by Van Loan) at the control rate, and the gains are the
discrete-time Riccati solutions (``baselines.riccati.solve_dare``: scipy's) of that model, at the
nominal condition (200 km/h, IRI 3.5 m/km, S = 0.1 m^2) unless told otherwise.  Linear lift
slope C_La (the cubic lift map's slope at 0); the saturation is not in the design, rho is
chosen by a time-domain sweep to maximise road holding *under* saturation
(``docs/baselines.md``).

``lqr`` reads the ``full_state`` observation (the 21 simulator states, including the
unmeasurable road height and the weight-filter states): a bound, not a realisable controller.
``lqg`` applies the same gain to a Kalman filter fed only the tyre deflection (sensors entry
0, the H-infinity controllers' measurement) and the applied (saturated) command, in filter
form: the estimate at step k uses the measurement of step k (x_{k|k}), since a one-step
predictor's delay costs a large share of the benefit at 200 Hz.  The filter's process noise is
the exact discretised road noise; its measurement noise is a named regularisation
(``meas_noise_rel`` times the passive tyre-deflection RMS; the environment's sensors are
noiseless by default).

Both are designed for one control rate (``control_hz``, default 200 Hz) and refuse an
environment at another (``check_config``); ``make_policy("lqg", control_hz=f)`` designs for f.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import scipy.linalg

from aero_env import dynamics as dyn
from aero_env.arrays import one_blas_thread
from aero_env.params import AirfoilParams, QuarterCarParams, ServoParams, TaskParams
from baselines.policies import ClassicalPolicy
from baselines.riccati import solve_dare

DESIGN_STATES = np.arange(13)  # car 0-3, road 4, aero 5-8, road-holding filter 9-12
EFFORT_WEIGHT = 0.02  # rho, chosen by the sweep of docs/baselines.md (best J_RH under saturation)
MEAS_NOISE_REL = 1e-2  # measurement-noise std of the filter, relative to the passive z_def RMS


@functools.lru_cache(maxsize=64)
@one_blas_thread
def design_model(control_hz: float = 200.0, speed_kmh: float = 200.0, iri: float = 3.5,
                 airfoil_area: float = 0.1, alpha_r: float = 0.15, band_hz: float = 20.0) -> dict[str, Any]:
    """Exact ZOH model of the 13 design states at ``control_hz``.

    Returns
    -------
    dict
        ``Phi`` (13, 13), ``Gam`` (13,) per unit *normalised* command, ``Qw`` the road-noise
        covariance over one period, ``c_rh`` (13,) the road-holding signal, ``c_zdef`` (13,)
        the tyre deflection, ``rh_norm`` and ``zdef_var``: passive stationary mean squares of
        y_rh and z_def at the condition, ``alpha_max`` [rad].
    """
    from aero_env.core import sigma_for_iri
    from aero_env.params import replace_checked

    car, sv = QuarterCarParams(), ServoParams()
    af = replace_checked(AirfoilParams(), {"area": airfoil_area})
    V = speed_kmh / 3.6
    a_t = alpha_r * V
    cp = dyn.continuous_plant(car, af, sv, V, a_t, a_t, band_hz)
    i = DESIGN_STATES
    A = cp["A"][np.ix_(i, i)]
    bu = cp["b_u"][i] * af.stall_angle
    bn = cp["b_noise"][i]
    T = 1.0 / control_hz
    n = A.shape[0]
    blk = np.zeros((n + 1, n + 1))
    blk[:n, :n] = A * T
    blk[:n, n] = bu * T
    e = scipy.linalg.expm(blk)
    Phi, Gam = e[:n, :n], e[:n, n]
    sigma = sigma_for_iri(float(iri), float(alpha_r))
    Qw = dyn.van_loan_covariance(A, bn, 2.0 * a_t * sigma**2, T)
    C = cp["C_out"][:, i]
    c_rh = C[dyn.OUT["road_holding_signal"]]
    c_z = C[dyn.OUT["tire_deflection"]]
    # passive stationary values (continuous Lyapunov on the design states)
    P = scipy.linalg.solve_continuous_lyapunov(A, -2.0 * a_t * sigma**2 * np.outer(bn, bn))
    return {
        "Phi": Phi, "Gam": Gam, "Qw": Qw, "c_rh": c_rh, "c_zdef": c_z,
        "rh_norm": float(c_rh @ P @ c_rh), "zdef_var": float(c_z @ P @ c_z),
        "alpha_max": af.stall_angle, "A": A, "b_u": bu, "b_noise": bn, "sigma": sigma,
    }


def _state_scale() -> np.ndarray:
    """Diagonal scaling of the design states (their observation scales) for the Riccati solvers."""
    from aero_env.observation import observation_scales

    return np.asarray(observation_scales("full_state")[DESIGN_STATES], dtype=float)


def lqr_gain(model: dict[str, Any], effort_weight: float = EFFORT_WEIGHT) -> np.ndarray:
    """K (13,) of a = -K x minimising sum_k y_rh,k^2 / rh_norm + rho a_k^2 (sampled cost).

    Solved in coordinates scaled by the states' observation scales (they span 1e-11 to 1).
    """
    d = _state_scale()
    Phi = model["Phi"] * (1.0 / d)[:, None] * d[None, :]
    Gam = (model["Gam"] / d)[:, None]
    c = model["c_rh"] * d
    Q = np.outer(c, c) / model["rh_norm"] + 1e-12 * np.eye(c.size)
    R = np.array([[float(effort_weight)]])
    X = solve_dare(Phi, Gam, Q, R)
    K = np.linalg.solve(R + Gam.T @ X @ Gam, Gam.T @ X @ Phi).reshape(-1)
    return K / d


def kalman_gain(model: dict[str, Any], meas_noise_rel: float = MEAS_NOISE_REL) -> tuple[np.ndarray, float]:
    """Filter-form gain M (13,) of x_{k|k} = x_{k|k-1} + M (y_k - c x_{k|k-1}), and R_v.

    Process noise: the exact road-noise covariance over one period; measurement noise
    R_v = (meas_noise_rel * passive z_def RMS)^2.  Solved in scaled coordinates.
    """
    d = _state_scale()
    Phi = model["Phi"] * (1.0 / d)[:, None] * d[None, :]
    c = (model["c_zdef"] * d)[:, None]
    Qw = model["Qw"] / np.outer(d, d)
    Qw = 0.5 * (Qw + Qw.T) + 1e-12 * np.eye(d.size)
    Rv = (meas_noise_rel**2) * model["zdef_var"]
    P = solve_dare(Phi.T, c, Qw, np.array([[Rv]]))
    M = (P @ c) / (c.T @ P @ c + Rv).item()
    return M.reshape(-1) * d, Rv


def _rate_check(policy: ClassicalPolicy, config) -> None:
    hz = float(config.task.control_hz)
    if abs(hz - policy.control_hz) > 1e-9 * policy.control_hz:
        raise ValueError(
            f"policy {policy.name!r} was designed for control_hz={policy.control_hz:g}, but the environment "
            f"runs at control_hz={hz:g}; build it for that rate with make_policy({policy.name!r}, control_hz={hz:g})"
        )
    if config.observation.kind != policy.observation_set:
        raise ValueError(f"policy {policy.name!r} needs observation={policy.observation_set!r}, "
                         f"the environment gives {config.observation.kind!r}")


class LQRPolicy(ClassicalPolicy):
    """``lqr``: a = -K x on the true simulator state (``full_state`` observation).

    Reads full_state entries 0-12 (car, road height, airfoil chain, road-holding filter),
    multiplied back by their observation scales.  Needs the unmeasurable road height: an
    upper reference, not a realisable controller.
    """

    name = "lqr"
    observation_set = "full_state"
    rate_specific = True
    realisable = False  # reads the road height
    uses = ("z", "z_dot", "z_t", "z_t_dot", "road_height", "alpha", "alpha_rate", "wagner_x1",
            "wagner_x2", "rh_filter_1", "rh_filter_2", "rh_filter_3", "rh_filter_4")

    def __init__(self, control_hz: float = TaskParams().control_hz, effort_weight: float = EFFORT_WEIGHT,
                 **condition: float) -> None:
        from aero_env.observation import observation_scales

        self.control_hz = float(control_hz)
        self.effort_weight = float(effort_weight)
        self.model = design_model(self.control_hz, **condition)
        self.K = lqr_gain(self.model, self.effort_weight)
        self.scales = observation_scales("full_state")[DESIGN_STATES]

    def check_config(self, config) -> None:
        _rate_check(self, config)

    def linear_controller(self) -> dict[str, np.ndarray]:
        """Static map u = -alpha_max K x[0:13] (:mod:`baselines.analysis`)."""
        Cm = np.zeros((DESIGN_STATES.size, dyn.N_STATES))
        Cm[np.arange(DESIGN_STATES.size), DESIGN_STATES] = 1.0
        a = self.model["alpha_max"]
        return {"Ak": np.zeros((0, 0)), "Bk": np.zeros((0, DESIGN_STATES.size)), "Ck": np.zeros((1, 0)),
                "Dk": -a * self.K[None, :], "Cm": Cm}

    def _act(self, obs, state, episode_start):
        x = obs[:, DESIGN_STATES] * self.scales
        return -(x @ self.K)[:, None], state


class LQGPolicy(ClassicalPolicy):
    """``lqg``: the LQR gain on a Kalman filter fed the tyre deflection and the applied command.

    Reads sensors entry 0 (``tire_deflection``).  ``state`` is the one-step prediction
    x_{k|k-1} (N, 13), zeroed per car on ``episode_start``; each call corrects it with the
    current measurement, acts on x_{k|k}, and predicts with the applied command
    clip(a, -1, 1) (the environment's saturation).
    """

    name = "lqg"
    observation_set = "sensors"
    rate_specific = True
    uses = ("tire_deflection",)

    def __init__(self, control_hz: float = TaskParams().control_hz, effort_weight: float = EFFORT_WEIGHT,
                 meas_noise_rel: float = MEAS_NOISE_REL, **condition: float) -> None:
        from aero_env.observation import observation_scales

        self.control_hz = float(control_hz)
        self.effort_weight = float(effort_weight)
        self.meas_noise_rel = float(meas_noise_rel)
        self.model = design_model(self.control_hz, **condition)
        self.K = lqr_gain(self.model, self.effort_weight)
        self.M, self.Rv = kalman_gain(self.model, self.meas_noise_rel)
        self.z_scale = float(observation_scales("sensors")[0])
        self.n = self.K.size

    def check_config(self, config) -> None:
        _rate_check(self, config)

    def linear_controller(self) -> dict[str, np.ndarray]:
        """The unsaturated filter + gain as a discrete LTI map z_def -> u [rad]
        (:mod:`baselines.analysis`); its state is the prediction x_{k|k-1}."""
        m = self.model
        Phi, Gam = m["Phi"], m["Gam"][:, None]
        K, M, c = self.K[None, :], self.M[:, None], m["c_zdef"][None, :]
        IMc = np.eye(self.n) - M @ c
        a = m["alpha_max"]
        Cm = np.zeros((1, dyn.N_STATES))
        Cm[0, :DESIGN_STATES.size] = c[0]
        return {"Ak": Phi @ IMc - Gam @ K @ IMc, "Bk": Phi @ M - Gam @ K @ M,
                "Ck": -a * K @ IMc, "Dk": -a * K @ M, "Cm": Cm}

    def _estimate(self, obs, xp, episode_start) -> np.ndarray:
        """The filtered estimate x_{k|k} (N, 13) from the prediction ``xp`` (zeroed per car on
        ``episode_start``) and the measured tyre deflection of ``obs``."""
        xp = self._controller_state(xp, obs.shape[0], self.n, episode_start)
        y = obs[:, 0] * self.z_scale
        innov = y - xp @ self.model["c_zdef"]
        return xp + innov[:, None] * self.M

    def _predict(self, xf, a) -> np.ndarray:
        """The one-step prediction x_{k+1|k} (N, 13) under the applied command clip(a, -1, 1)."""
        m = self.model
        return xf @ m["Phi"].T + np.clip(a, -1.0, 1.0)[:, None] * m["Gam"]

    def _act(self, obs, state, episode_start):
        xf = self._estimate(obs, state, episode_start)
        a = -(xf @ self.K)
        return a[:, None], self._predict(xf, a)


def closed_loop_matrices(policy: ClassicalPolicy) -> dict[str, np.ndarray]:
    """Discrete closed loop of the design model (no saturation), for stability checks.

    For ``lqr``: x+ = (Phi - Gam K) x.  For ``lqg``: the pair (x, x_{k|k-1}).
    """
    m = policy.model
    Phi, Gam = m["Phi"], m["Gam"][:, None]
    K = policy.K[None, :]
    if isinstance(policy, LQGPolicy):
        M = policy.M[:, None]
        c = m["c_zdef"][None, :]
        # a = -K (xp + M (c x - c xp)) = -K M c x - K (I - M c) xp
        Kx = K @ M @ c
        Kp = K @ (np.eye(Phi.shape[0]) - M @ c)
        top = np.hstack([Phi - Gam @ Kx, -Gam @ Kp])
        bot = np.hstack([Phi @ M @ c - Gam @ Kx, Phi @ (np.eye(Phi.shape[0]) - M @ c) - Gam @ Kp])
        return {"A": np.vstack([top, bot])}
    return {"A": Phi - Gam @ K}
