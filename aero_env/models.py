"""The discrete models of a configuration's conditions, cached, and their kernel constants.

One place builds the model a condition needs (through its actuator, :mod:`aero_env.actuators`:
the collapsed-scheme ``DiscreteModel`` of :func:`aero_env.dynamics.build_discrete_model`, with the
streaming-metric extension when asked, or the damper's sub-step model), its stationary factor
(the reset's initial-state draw) and the scalar constants the step uses.
"""

from __future__ import annotations

import functools

from aero_env import dynamics as dyn
from aero_env.airfoil import hinge_gain, inverse_drag_denominator
from aero_env.arrays import one_blas_thread
from aero_env.config import EnvConfig
from aero_env.params import replace_checked

@functools.lru_cache(maxsize=512)
def cached_model(car, airfoil, servo, speed_mps, alpha_r, control_dt, substeps, profile_road, band_hz):
    return dyn.build_discrete_model(
        car, airfoil, servo, speed_mps, alpha_r, control_dt, substeps, profile_road, band_hz
    )


@functools.lru_cache(maxsize=512)
@one_blas_thread
def cached_streaming_model(car, airfoil, servo, speed_mps, alpha_r, control_dt, substeps, profile_road, band_hz):
    m = cached_model(car, airfoil, servo, speed_mps, alpha_r, control_dt, substeps, profile_road, band_hz)
    return dyn.streaming_model(m)


@functools.lru_cache(maxsize=512)
@one_blas_thread
def stationary_factor(car, airfoil, servo, speed_mps, alpha_r):
    """Factor of the passive car's stationary state covariance for sigma = 1 m (cached)."""
    P, _ = dyn.stationary_covariance(car, airfoil, servo, speed_mps, alpha_r, 1.0)
    return dyn.covariance_factor(P, rel_tol=1e-12)


@functools.lru_cache(maxsize=64)
@one_blas_thread
def sigma_for_iri(iri: float, alpha_r: float) -> float:
    """Road standard deviation sigma [m] of eq. (6) for a target IRI [m/km] (analytic)."""
    from aero_env import road

    return float(road.sigma_for_iri(iri, alpha_r=alpha_r))


def airfoil_at(config: EnvConfig, area: float):
    """The configuration's airfoil with planform area ``area`` [m^2]."""
    return config.airfoil if area == config.airfoil.area else replace_checked(config.airfoil, {"area": area})


def condition_model(config: EnvConfig, actuator, speed_kmh: float, area: float, profile_road: bool,
                    streaming: bool = False):
    """The discrete model of a condition, as ``actuator`` (:mod:`aero_env.actuators`) builds it."""
    cfg = config
    args = (cfg.car, airfoil_at(cfg, area), cfg.servo, speed_kmh / 3.6, cfg.road.alpha_r, cfg.task.control_dt,
            cfg.task.substeps)
    return actuator.model(args, cfg.reward.band_hz, profile_road, streaming)


def kernel_constants(config: EnvConfig, speed_mps: float, area: float, model) -> dict:
    """A model row's scalar constants (``kernels.layout.CONSTANTS``)."""
    cfg = config
    af = airfoil_at(cfg, area)
    amax = cfg.airfoil.stall_angle
    return {
        "kv": model.kv, "amax": amax, "inv_mu": 1.0 / cfg.car.unsprung_mass, "inertia": af.inertia,
        "hk": hinge_gain(af, speed_mps), "cd0": af.cd0, "inv_cd_den": inverse_drag_denominator(af),
        "static": cfg.car.static_tire_compression, "noise_std": cfg.observation.noise_std,
        "wc": cfg.reward.comfort_weight, "we": cfg.reward.effort_weight,
        "sat": amax * (1.0 - 1e-9),
    }
