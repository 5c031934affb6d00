"""Observations: what a real car could measure, scaled to order 1.

``"sensors"`` (default) holds, in this order (``SENSOR_NAMES``):

==== ======================== ===================================================
 idx name                     sensor
==== ======================== ===================================================
 0   tire_deflection          z_t - z_r [m]: the paper's feedback variable (Sec. III;
                              a tyre-force / wheel-load sensor or its Kalman estimate)
 1   suspension_deflection    z - z_t [m]: suspension potentiometer
 2   suspension_velocity      z_dot - z_t_dot [m/s]: its derivative
 3   chassis_accel            z_ddot [m/s^2]: chassis accelerometer
 4   wheel_accel              z_t_ddot [m/s^2]: hub accelerometer
 5   alpha                    applied airfoil angle [rad]: actuator encoder
 6   alpha_rate               its rate [rad/s]
 7   previous_action          last normalised action [-]
==== ======================== ===================================================

Each entry is divided by a fixed scale (``observation_scales``): the passive car's
stationary RMS at the nominal condition (200 km/h, IRI 3.5 m/km, S = 0.1 m^2, Lyapunov)
for the car signals, the stall angle for alpha and stall angle x 2 pi x 10 Hz for its
rate.  The scales do not change with the condition, so the policy sees physical
magnitudes.  ``"full_state"`` is the augmented simulator state (``aero_env.dynamics``),
scaled the same way, for studies; it includes the unmeasurable road height.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from aero_env import dynamics as dyn
from aero_env.arrays import one_blas_thread
from aero_env.dynamics import OUT
from aero_env.elementwise import elementwise

SENSOR_NAMES = (
    "tire_deflection", "suspension_deflection", "suspension_velocity", "chassis_accel",
    "wheel_accel", "alpha", "alpha_rate", "previous_action",
)
FULL_STATE_NAMES = (
    "z", "z_dot", "z_t", "z_t_dot", "road_height", "alpha", "alpha_rate", "wagner_x1", "wagner_x2",
    "rh_filter_1", "rh_filter_2", "rh_filter_3", "rh_filter_4",
    "comfort_filter_1", "comfort_filter_2", "comfort_filter_3", "comfort_filter_4",
    "passive_z", "passive_z_dot", "passive_z_t", "passive_z_t_dot", "previous_action",
)


#: The outputs (``dynamics.OUTPUT_NAMES``) the "sensors" entries read; ``wheel_accel``
#: (:func:`wheel_accel_of`) and ``previous_action`` are formed from them and the action.
SENSOR_OUTPUTS = {
    "tire_deflection": "tire_deflection", "suspension_deflection": "suspension_deflection",
    "suspension_velocity": "suspension_velocity", "chassis_accel": "chassis_accel",
    "wheel_accel": "wheel_accel_linear", "alpha": "alpha", "alpha_rate": "alpha_rate",
}


@elementwise
def wheel_accel_of(wheel_accel_linear, lift_residual_force, inv_unsprung_mass):
    """Hub accelerometer [m/s^2]: the linear model's wheel acceleration plus the nonlinear
    lift residual's (``airfoil.lift_residual_force_of``) over the unsprung mass."""
    return wheel_accel_linear + lift_residual_force * inv_unsprung_mass


@elementwise
def scaled_value(value, inv_scale):
    """One observation entry: the physical value over its fixed scale (sensor noise adds on)."""
    return value * inv_scale


def observation_names(kind: str) -> tuple[str, ...]:
    """Names of the observation entries of the set ``kind``."""
    if kind == "sensors":
        return SENSOR_NAMES
    if kind == "full_state":
        return FULL_STATE_NAMES
    raise ValueError(f"unknown observation set {kind!r}; known: ['sensors', 'full_state']")


def observation_dim(kind: str) -> int:
    return len(observation_names(kind))


@functools.cache
@one_blas_thread
def observation_scales(kind: str) -> np.ndarray:
    """Scale of each entry (the observation is the physical value divided by it)."""
    from aero_env.core import sigma_for_iri
    from aero_env.params import AirfoilParams, QuarterCarParams, ServoParams, TaskParams

    car, af, sv, task = QuarterCarParams(), AirfoilParams(), ServoParams(), TaskParams()
    sigma = sigma_for_iri(3.5, 0.15)
    P, C = dyn.stationary_covariance(car, af, sv, task.speed_mps, 0.15, sigma)
    out_sd = np.sqrt(np.diag(C @ P @ C.T))
    a_max = af.stall_angle
    rate = a_max * 2.0 * math.pi * sv.bandwidth_hz
    if kind == "sensors":
        names = ("tire_deflection", "suspension_deflection", "suspension_velocity", "chassis_accel")
        s = [out_sd[OUT[n]] for n in names]
        s.append(out_sd[OUT["wheel_accel_linear"]])
        s += [a_max, rate, 1.0]
        return np.array(s)
    state_sd = np.sqrt(np.diag(P))
    g = 2.0 * task.speed_mps / af.chord
    aero = [a_max, rate, a_max / (g * af.jones_b1), a_max / (g * af.jones_b2)]
    s = np.concatenate([state_sd[:5], aero, state_sd[9:], [1.0]])
    observation_names(kind)
    return s


def build_observation(
    kind: str,
    y: np.ndarray,
    x: np.ndarray,
    wheel_accel: np.ndarray,
    prev_action: np.ndarray,
    scales: np.ndarray,
    noise: np.ndarray | None = None,
) -> np.ndarray:
    """Observation batch (N, d) float32 from outputs ``y``, states ``x`` and the last action.

    ``wheel_accel`` is :func:`wheel_accel_of` of the outputs; ``noise`` (N, d) the sensor
    noise already times its standard deviation (or None).
    """
    if kind == "sensors":
        cols = [wheel_accel if name == "wheel_accel" else prev_action if name == "previous_action"
                else y[:, OUT[SENSOR_OUTPUTS[name]]] for name in SENSOR_NAMES]
        raw = np.stack(cols, axis=1)
    else:
        raw = np.concatenate([x[:, :len(FULL_STATE_NAMES) - 1], prev_action[:, None]], axis=1)
    obs = scaled_value(raw, 1.0 / np.asarray(scales, dtype=float))
    if noise is not None:
        obs = obs + noise
    return obs.astype(np.float32)


def body_observation(values: np.ndarray, scales: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
    """The body's sensor entries (N, k) float32 (a full car's IMU: ``full_car.plant.BODY_SENSORS``)
    from their physical ``values`` (N, k), scaled like :func:`build_observation`'s."""
    obs = scaled_value(np.asarray(values, dtype=float), 1.0 / np.asarray(scales, dtype=float))
    if noise is not None:
        obs = obs + noise
    return obs.astype(np.float32)

