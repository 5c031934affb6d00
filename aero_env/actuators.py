"""What the action drives: the actuator interface, the airfoil and the semi-active damper.

An actuator tells the batch core how to build a condition's model, which integration scheme
it needs (``"collapsed"``: the nonlinear input depends only on an autonomous chain, one
transition per control step, numba kernel and numpy; ``"sequential"``: the input depends on the
car's state, sub-step by sub-step, numpy), what the car holds before its first action, which
extra task signals it reports and what per-step info it adds.  A new actuator is a subclass
here plus its model (as :mod:`aero_env.semi_active` is the damper's); the core, the envs, the
metrics and the evaluator do not change.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from aero_env import semi_active
from aero_env.config import EnvConfig


class Actuator(ABC):
    """The interface the batch core uses (one instance per configuration).

    Attributes
    ----------
    name : str
        ``EnvConfig.actuator``.
    env_id : str
        The registered environment id.
    scheme : {"collapsed", "sequential"}
        The integration scheme its model needs.
    backends : tuple of str
        The step backends that implement the scheme (the first is the default).
    extra_signals : tuple of str
        Task signals it adds to the records / streaming sums (their metrics: ``extra_metrics``).
    extra_metrics : dict
        Metric name -> extra signal whose episode mean it is.
    """

    name: str
    env_id: str
    scheme: str
    backends: tuple[str, ...]
    extra_signals: tuple[str, ...] = ()
    extra_metrics: dict = {}
    #: Corners of the vehicle (one action, airfoil chain and set of task signals each).
    corners: tuple[str, ...] = ("",)
    #: Episode-metric modes the model supports (``core.METRIC_MODES``).
    metric_modes: tuple[str, ...] = ("welch", "streaming")

    def __init__(self, config: EnvConfig) -> None:
        self.config = config

    @abstractmethod
    def model(self, args: tuple, band_hz: float, profile_road: bool, streaming: bool):
        """The discrete model of one condition; ``args`` = (car, airfoil, servo, speed [m/s],
        alpha_r, control_dt, substeps)."""

    def linear_part(self, model):
        """The model's linear discrete part (a ``DiscreteModel``: sizes and noise rank)."""
        return model

    def rest_action(self) -> float:
        """The normalised action the car holds before its first step."""
        return 0.0

    def step_info(self, action: float) -> dict[str, Any]:
        """Per-step ``info`` entries of the single env for the (clipped) ``action``."""
        return {}

    def batch_speeds(self, lowest_kmh: float) -> None:
        """Told the slowest speed [km/h] a batch may drive before any model is built (default: ignored)."""
        return None

    def stationary_factor(self, speed_kmh: float, area: float):
        """L (n, r) with L L^T the passive car's stationary state covariance for sigma = 1 m (the reset)."""
        from aero_env.models import airfoil_at, stationary_factor

        cfg = self.config
        return stationary_factor(cfg.car, airfoil_at(cfg, area), cfg.servo, speed_kmh / 3.6, cfg.road.alpha_r)

    def observation_names(self) -> tuple[str, ...]:
        from aero_env.observation import observation_names

        return observation_names(self.config.observation.kind)

    def observation_scales(self):
        from aero_env.observation import observation_scales

        return observation_scales(self.config.observation.kind)


class AirfoilActuator(Actuator):
    """The airfoil's angle of attack (``AeroQuarterCar-v0``): the collapsed scheme."""

    name = "airfoil"
    env_id = "AeroQuarterCar-v0"
    scheme = "collapsed"
    backends = ("numba", "numpy")

    def model(self, args, band_hz, profile_road, streaming):
        from aero_env.models import cached_model, cached_streaming_model

        if streaming:
            return cached_streaming_model(*args, profile_road, band_hz)
        return cached_model(*args, profile_road, band_hz)


class DamperActuator(Actuator):
    """The semi-active damper (``AeroQuarterCarDamper-v0``, :mod:`aero_env.semi_active`): the
    sequential scheme, airfoil at rest."""

    name = "damper"
    env_id = semi_active.DAMPER_ENV_ID
    scheme = "sequential"
    backends = ("numpy",)
    extra_signals = semi_active.EXTRA_SIGNALS
    extra_metrics = semi_active.EXTRA_METRICS

    def model(self, args, band_hz, profile_road, streaming):
        return semi_active.damper_model(*args, band_hz, streaming, self.config.damper)

    def linear_part(self, model):
        return model.sub

    def rest_action(self) -> float:
        return semi_active.rest_action(self.config.damper, self.config.car.damping)

    def step_info(self, action: float) -> dict[str, Any]:
        return {"damper_coefficient": float(self.config.damper.coefficient(np.float64(action)))}


class FullCarAirfoil(AirfoilActuator):
    """An airfoil at every corner of the full car (``AeroFullCar-v0``, :mod:`aero_env.full_car`): the
    collapsed scheme with four commands, on the block-sparse numba kernel generated from the model's
    sparsity (:mod:`aero_env.kernels.sparse_step`) or the numpy backend."""

    env_id = "AeroFullCar-v0"
    corners = ("fl", "fr", "rl", "rr")

    def __init__(self, config: EnvConfig) -> None:
        super().__init__(config)
        self.two_track = config.two_track

    def batch_speeds(self, lowest_kmh: float) -> None:
        """Fix the rear-wheel delay's Pade order for a batch whose slowest car drives at ``lowest_kmh``
        (the longest delay needs the highest order; one order keeps one state layout)."""
        import dataclasses

        from aero_env.full_car.road import pade_order

        road, car = self.config.two_track, self.config.full_car
        if road.pade_order is not None:
            return
        order, _ = pade_order(car.wheelbase / (lowest_kmh / 3.6), road.delay_band_hz, road.delay_tolerance,
                              road.max_pade_order)
        self.two_track = dataclasses.replace(road, pade_order=order)

    def model(self, args, band_hz, profile_road, streaming):
        from aero_env.full_car.models import cached_full_car_model, cached_full_car_streaming_model

        _, airfoil, servo, speed_mps, alpha_r, control_dt, substeps = args
        build = cached_full_car_streaming_model if streaming else cached_full_car_model
        return build(self.config.full_car, self.two_track, airfoil, servo, speed_mps, alpha_r, control_dt,
                     substeps, band_hz)

    def stationary_factor(self, speed_kmh: float, area: float):
        from aero_env.full_car.models import full_car_stationary_factor
        from aero_env.models import airfoil_at

        cfg = self.config
        return full_car_stationary_factor(cfg.full_car, self.two_track, airfoil_at(cfg, area), cfg.servo,
                                          speed_kmh / 3.6, cfg.road.alpha_r)

    def observation_names(self) -> tuple[str, ...]:
        from aero_env.full_car import models

        if self.config.observation.kind == "full_state":
            return models.full_state_names(self.config.full_car, self.two_track)
        return models.observation_names()

    def observation_scales(self):
        from aero_env.full_car import models

        if self.config.observation.kind == "full_state":
            return models.full_state_scales(self.config.full_car, self.two_track)
        return models.observation_scales()


#: Actuators by ``EnvConfig.actuator`` name.
ACTUATORS: dict[str, type[Actuator]] = {cls.name: cls for cls in (AirfoilActuator, DamperActuator)}


def actuator_of(config: EnvConfig) -> Actuator:
    """The actuator of ``config`` (on its vehicle)."""
    if config.vehicle == "full_car":
        return FullCarAirfoil(config)
    return ACTUATORS[config.actuator](config)


def env_kwargs_for_env_id(env_id: str) -> dict[str, str]:
    """The ``make_config`` keywords of a registered env id (ValueError for an unknown id)."""
    if env_id == FullCarAirfoil.env_id:
        return {"vehicle": "full_car"}
    return {"actuator": actuator_name_for_env_id(env_id)}


def actuator_name_for_env_id(env_id: str) -> str:
    """The ``actuator`` keyword of a registered env id (ValueError for an unknown id)."""
    for cls in (*ACTUATORS.values(), FullCarAirfoil):
        if cls.env_id == env_id:
            return cls.name
    known = sorted(cls.env_id for cls in (*ACTUATORS.values(), FullCarAirfoil))
    raise ValueError(f"env_id must be one of {known}, got {env_id!r}")
