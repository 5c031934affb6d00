"""What the batch core asks of the full car: its cached discrete model, the reset's stationary
factor, and the observation's names and scales.

The ``"sensors"`` observation is the quarter car's sensor set (``observation.SENSOR_NAMES``, the quarter car's
scales) at every corner, FL, FR, RL, RR, then the body's IMU (``plant.BODY_SENSORS``: vertical
acceleration at the centre of gravity, pitch and roll rates) scaled by the passive full car's
stationary RMS at the nominal condition (200 km/h, IRI 3.5 m/km, S = 0.1 m^2).  ``"full_state"``
is the model's states (``FullCarDiscreteModel.state_names``, without the streaming extension) and each
corner's previous action, each state over its passive stationary RMS at nominal (the airfoil chains over
the quarter car's chain scales), for studies.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from aero_env.arrays import one_blas_thread
from aero_env.full_car.discrete import build_full_car_discrete_model, per_input_factor, reduced_lyapunov
from aero_env.full_car.params import CORNERS, FullCarParams, TwoTrackRoadParams
from aero_env.full_car.plant import BODY_SENSORS, OUTPUT_NAMES, continuous_full_car_plant
from aero_env.observation import SENSOR_NAMES
from aero_env.observation import observation_scales as quarter_car_scales
from aero_env.params import AirfoilParams, ServoParams


@functools.lru_cache(maxsize=128)
def cached_full_car_model(car, road, airfoil, servo, speed_mps, alpha_r, control_dt, substeps, band_hz):
    """:func:`aero_env.full_car.discrete.build_full_car_discrete_model`, cached per condition."""
    return build_full_car_discrete_model(car, road, airfoil, servo, speed_mps, alpha_r, control_dt, substeps,
                                         band_hz)


@functools.lru_cache(maxsize=128)
@one_blas_thread
def cached_full_car_streaming_model(car, road, airfoil, servo, speed_mps, alpha_r, control_dt, substeps, band_hz):
    """:func:`cached_full_car_model` with the twin's weight filters (the streaming metrics)."""
    from aero_env.full_car.discrete import full_car_streaming_model

    return full_car_streaming_model(cached_full_car_model(car, road, airfoil, servo, speed_mps, alpha_r,
                                                          control_dt, substeps, band_hz))


@functools.lru_cache(maxsize=128)
@one_blas_thread
def full_car_stationary_factor(car, road, airfoil, servo, speed_mps, alpha_r) -> np.ndarray:
    """L (n, r), L L^T the passive full car's stationary state covariance for sigma = 1 m (Lyapunov on
    the states the road noise reaches; the airfoil chains at rest)."""
    cp = continuous_full_car_plant(car, road, airfoil, servo, speed_mps, alpha_r)
    n = cp.A.shape[0]
    # one factor per road white noise (discrete.per_input_factor: unique, unlike a factor of the sum)
    return per_input_factor([reduced_lyapunov(cp.A, cp.b_noise[:, [k]], np.eye(n), 2.0 * alpha_r * speed_mps)
                             for k in range(cp.b_noise.shape[1])], rel_tol=1e-12)


def observation_names() -> tuple[str, ...]:
    """Each corner's sensors (``fl_tire_deflection`` ...), then the body's."""
    return tuple(f"{c}_{name}" for c in CORNERS for name in SENSOR_NAMES) + BODY_SENSORS


@functools.cache
@one_blas_thread
def observation_scales() -> np.ndarray:
    """The quarter car's sensor scales at every corner, the body sensors' passive RMS at nominal."""
    from aero_env.models import sigma_for_iri

    speed, alpha_r = 200.0 / 3.6, 0.15
    cp = continuous_full_car_plant(FullCarParams(), TwoTrackRoadParams(), AirfoilParams(), ServoParams(), speed,
                                   alpha_r)
    rows = np.array([cp.C_out[OUTPUT_NAMES.index(name)] for name in BODY_SENSORS])
    var = np.diag(reduced_lyapunov(cp.A, cp.b_noise, rows, 2.0 * alpha_r * speed))
    body = np.sqrt(var) * sigma_for_iri(3.5, alpha_r)
    return np.concatenate([np.tile(quarter_car_scales("sensors"), len(CORNERS)), body])


def _nominal_plant(car: FullCarParams, road: TwoTrackRoadParams):
    """The plant at the nominal condition with ``road``'s delay chains (the state layout of any speed): a
    batch's fixed Pade order is chosen for its own speeds and may miss the delay tolerance at the nominal
    delay, which the names and the observation scales do not need (the largest tolerance is allowed)."""
    road = dataclasses.replace(road, delay_tolerance=0.1)
    return continuous_full_car_plant(car, road, AirfoilParams(), ServoParams(), 200.0 / 3.6, 0.15)


def full_state_names(car: FullCarParams, road: TwoTrackRoadParams) -> tuple[str, ...]:
    """The ``"full_state"`` observation's names: the states, then each corner's previous action."""
    return tuple(_nominal_plant(car, road).states) + tuple(f"{c}_previous_action" for c in CORNERS)


@functools.lru_cache(maxsize=16)
@one_blas_thread
def full_state_scales(car: FullCarParams, road: TwoTrackRoadParams) -> np.ndarray:
    """Each state's passive stationary RMS at nominal (chains: the quarter car's chain scales), 1 per action."""
    from aero_env.models import sigma_for_iri

    cp = _nominal_plant(car, road)
    n = cp.A.shape[0]
    P = reduced_lyapunov(cp.A, cp.b_noise, np.eye(n), 2.0 * 0.15 * 200.0 / 3.6)
    sd = np.sqrt(np.maximum(np.diag(P), 0.0)) * sigma_for_iri(3.5, 0.15)
    chain = quarter_car_scales("full_state")[5:9]  # alpha, alpha_rate, the two lag states
    for i in range(len(CORNERS)):
        sd[cp.aero(i)] = chain
    sd[sd <= 0.0] = 1.0  # (states the road does not reach)
    return np.concatenate([sd, np.ones(len(CORNERS))])
