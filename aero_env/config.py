"""Environment configuration: keyword arguments validated into typed, frozen objects.

``make_config(**kwargs)`` is what ``gym.make("AeroQuarterCar-v0", **kwargs)`` calls: every
keyword is checked (unknown names, wrong types, non-positive physical values) and an
error names the field and the value, at construction time.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Mapping

import numpy as np

from aero_env.params import (
    ISO8608_CLASSES,
    ROAD_MODELS,
    check_bounds,
    AirfoilParams,
    DamperParams,
    QuarterCarParams,
    RoadParams,
    ServoParams,
    TaskParams,
    replace_checked,
    _require_choice,
    _require_nonnegative,
)

OBSERVATION_SETS = ("sensors", "full_state")
REWARD_MODES = ("j_rh", "variance")
METRIC_CONVENTIONS = ("H2", "psd_ratio_squared")
RANDOMIZABLE = ("speed_kmh", "iri", "airfoil_area")
ACTUATORS = ("airfoil", "damper")
VEHICLES = ("quarter_car", "full_car")
DEFAULT_EPISODE_STEPS = 2000  # the registered max_episode_steps


@dataclass(frozen=True)
class RewardParams:
    """Per-step reward.

    Attributes
    ----------
    mode : str
        ``"j_rh"`` (default): -y^2 / E_passive[y^2] with y the tyre deflection weighted by
        the inverse road-shaping filter (s + alpha_r V) and a 20 Hz Butterworth band
        limit, so the mean reward of an episode estimates -J_RH.  ``"variance"``:
        -z_def^2 / E_passive[z_def^2] (plain tyre-deflection variance).
    comfort_weight : float
        Weight of the comfort term -y_c^2 / E_passive[y_c^2] (chassis motion weighted
        like J_C's integrand) [-].
    effort_weight : float
        Weight of the effort term -a^2 (a the normalised action in [-1, 1]) [-].
    band_hz : float
        Cut-off of the band-limiting filter [Hz] (the paper integrates 0-20 Hz).
    """

    mode: str = "j_rh"
    comfort_weight: float = 0.0
    effort_weight: float = 0.0
    band_hz: float = 20.0

    def __post_init__(self) -> None:
        _require_choice(self, "mode", REWARD_MODES)
        _require_nonnegative(self, "comfort_weight", "effort_weight")
        if not (self.band_hz > 0 and math.isfinite(self.band_hz)):
            raise ValueError(f"RewardParams.band_hz must be positive, got {self.band_hz!r}")


@dataclass(frozen=True)
class ObservationParams:
    """Observation.

    Attributes
    ----------
    kind : str
        ``"sensors"`` (default, see ``aero_env.observation.SENSOR_NAMES``) or
        ``"full_state"`` (the whole augmented state, for studies).
    noise_std : float
        Standard deviation of additive Gaussian sensor noise, in units of each entry's
        scale (the entries are of order 1) [-].
    preview : tuple of str
        The full car's wheelbase preview (:mod:`aero_env.preview`): the front corners' sensors
        (of ``aero_env.observation.SENSOR_NAMES``) the rear corners also observe one wheelbase
        later; empty (default) for none.
    """

    kind: str = "sensors"
    noise_std: float = 0.0
    preview: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        _require_choice(self, "kind", OBSERVATION_SETS)
        _require_nonnegative(self, "noise_std")
        from aero_env.observation import SENSOR_NAMES

        bad = [s for s in self.preview if s not in SENSOR_NAMES]
        if not isinstance(self.preview, tuple) or bad or len(set(self.preview)) != len(self.preview):
            raise ValueError(f"ObservationParams.preview must be a tuple of distinct sensor names of "
                             f"{list(SENSOR_NAMES)}, got {self.preview!r}")
        if self.preview and self.kind != "sensors":
            raise ValueError(f"preview needs observation='sensors' (the full state holds the delayed road "
                             f"already), got observation={self.kind!r}")


@dataclass(frozen=True)
class Randomization:
    """Per-reset domain randomisation: uniform ranges (low, high) or None (fixed).

    Speeds are drawn on a 1 km/h grid and areas on a 0.001 m^2 grid so that the exact
    discretisations can be cached.
    """

    speed_kmh: tuple[float, float] | None = None
    iri: tuple[float, float] | None = None
    airfoil_area: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name in RANDOMIZABLE:
            rng = getattr(self, name)
            if rng is None:
                continue
            if len(rng) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in rng):
                raise ValueError(f"randomize[{name!r}] must be a (low, high) pair of numbers, got {rng!r}")
            lo, hi = rng
            if lo > hi:
                raise ValueError(f"randomize[{name!r}] has low > high: {rng!r}")
            for v in rng:
                check_bounds(f"randomize[{name!r}]", name, v)

    @property
    def active(self) -> bool:
        return any(getattr(self, n) is not None for n in RANDOMIZABLE)

    @property
    def changes_model(self) -> bool:
        return self.speed_kmh is not None or self.airfoil_area is not None


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines an AeroQuarterCar environment."""

    car: QuarterCarParams = field(default_factory=QuarterCarParams)
    airfoil: AirfoilParams = field(default_factory=AirfoilParams)
    servo: ServoParams = field(default_factory=ServoParams)
    road: RoadParams = field(default_factory=RoadParams)
    task: TaskParams = field(default_factory=TaskParams)
    reward: RewardParams = field(default_factory=RewardParams)
    observation: ObservationParams = field(default_factory=ObservationParams)
    randomize: Randomization = field(default_factory=Randomization)
    metric_convention: str = "H2"
    record_metrics: bool = True
    damper: DamperParams | None = None
    full_car: Any = None  # aero_env.full_car.FullCarParams (AeroFullCar-v0), its corner = ``car``
    two_track: Any = None  # aero_env.full_car.TwoTrackRoadParams (AeroFullCar-v0)

    def __post_init__(self) -> None:
        _require_choice(self, "metric_convention", METRIC_CONVENTIONS)

    @property
    def vehicle(self) -> str:
        """``"quarter_car"`` (AeroQuarterCar-v0, the damper variant) or ``"full_car"`` (AeroFullCar-v0)."""
        return "quarter_car" if self.full_car is None else "full_car"

    @property
    def actuator(self) -> str:
        """``"airfoil"`` (AeroQuarterCar-v0) or ``"damper"`` (the semi-active damper variant)."""
        return "airfoil" if self.damper is None else "damper"


def _params_override(cls_obj: Any, value: Any, name: str) -> Any:
    if value is None:
        return cls_obj
    if isinstance(value, type(cls_obj)):
        return value
    if isinstance(value, Mapping):
        return replace_checked(cls_obj, value)
    raise TypeError(f"{name} must be a {type(cls_obj).__name__} or a dict of its fields, got {type(value).__name__}")


def _choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of ``choices``; else a ValueError naming the keyword and the value."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")
    return value


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {value!r}")
    return float(value)


def config_from(config: Any, kwargs: dict[str, Any], make: Any = None) -> Any:
    """The environments' ``config`` / ``**kwargs`` rule: ``config`` if given (then no keyword
    arguments), else ``make(**kwargs)`` (default :func:`make_config`)."""
    if config is None:
        return (make or make_config)(**kwargs)
    if kwargs:
        raise TypeError(f"pass either config or keyword arguments, not both (got {sorted(kwargs)})")
    return config


def make_config(
    *,
    speed_kmh: float = 200.0,
    iri: float = 3.5,
    airfoil_area: float = 0.1,
    control_hz: float = 200.0,
    physics_hz: float = 1000.0,
    duration_s: float | None = None,
    road_model: str = "shaped",
    iso_class: str = "C",
    profile: Any = None,
    alpha_r: float = 0.15,
    observation: str = "sensors",
    sensor_noise: float = 0.0,
    reward: str = "j_rh",
    comfort_weight: float = 0.0,
    effort_weight: float = 0.0,
    randomize: Mapping[str, Any] | None = None,
    metric_convention: str = "H2",
    record_metrics: bool = True,
    car: Any = None,
    airfoil: Any = None,
    servo: Any = None,
    actuator: str = "airfoil",
    damper: Any = None,
    vehicle: str = "quarter_car",
    full_car: Any = None,
    two_track: Any = None,
    preview: Any = False,
    **unknown: Any,
) -> EnvConfig:
    """Validate keyword arguments into an :class:`EnvConfig`.

    Parameters
    ----------
    speed_kmh : float
        Vehicle speed [km/h].
    iri : float
        Target IRI of the eq. (6) road [m/km] (``road_model="shaped"``).
    airfoil_area : float
        Airfoil planform area S [m^2].
    control_hz, physics_hz : float
        Action rate and lift-map evaluation rate [Hz].
    duration_s : float, optional
        Episode length [s].  Default: ``DEFAULT_EPISODE_STEPS`` (2000) control steps, i.e.
        10 s at 200 Hz, so that the registered ``max_episode_steps`` matches at any rate.
    road_model : {"shaped", "iso8608", "profile"}
    iso_class : str
        ISO 8608 class A-H (``road_model="iso8608"``).
    profile : str, os.PathLike or (distance_m, elevation_m)
        Measured profile (``road_model="profile"``): a CSV path or two arrays.
    alpha_r : float
        Spatial pole of eq. (6) [1/m].
    observation : {"sensors", "full_state"}
    sensor_noise : float
        Sensor noise std in units of each observation entry's scale.
    reward : {"j_rh", "variance"}
    comfort_weight, effort_weight : float
        Optional reward terms.
    randomize : dict, optional
        Ranges ``{"speed_kmh": (lo, hi), "iri": (lo, hi), "airfoil_area": (lo, hi)}``.
    metric_convention : {"H2", "psd_ratio_squared"}
        Reading of |F|^2 in eq. (9) for ``info["metrics"]``.
    record_metrics : bool
        Record signals and report the paper's metrics at episode end.
    car, airfoil, servo : dataclass or dict, optional
        Overrides of :class:`QuarterCarParams`, :class:`AirfoilParams`, :class:`ServoParams`.
    actuator : {"airfoil", "damper"}
        What the action drives: the airfoil's angle (``AeroQuarterCar-v0``) or a semi-active
        damper (``AeroQuarterCarDamper-v0``, airfoil at rest; :mod:`aero_env.semi_active`).
    damper : DamperParams or dict, optional
        The damper's coefficient range (``actuator="damper"`` only).
    vehicle : {"quarter_car", "full_car"}
        The paper's quarter car or its full car with an airfoil at every corner
        (``AeroFullCar-v0``, :mod:`aero_env.full_car`; ``car`` is then every corner's parameters).
    full_car : FullCarParams or dict, optional
        The full car's body (``vehicle="full_car"`` only; ``corner`` is ``car``).
    two_track : TwoTrackRoadParams or dict, optional
        The full car's left and right tracks and the rear wheels' delay (``vehicle="full_car"`` only).
    preview : bool or sequence of str
        The full car's wheelbase preview (``vehicle="full_car"``, ``observation="sensors"`` only;
        :mod:`aero_env.preview`): ``True`` appends, for each rear corner, the eight sensors of the
        front corner on its side as they read one wheelbase earlier (16 entries); a list of sensor
        names (``aero_env.observation.SENSOR_NAMES``) passes only those; ``False`` (default) none.
    """
    _refuse_unknown(unknown)
    damper_p = _damper(actuator, damper, road_model, randomize)
    road_model = _choice("road_model", road_model, ROAD_MODELS)
    iso_class = _choice("iso_class", iso_class, ISO8608_CLASSES)
    observation = _choice("observation", observation, OBSERVATION_SETS)
    reward = _choice("reward", reward, REWARD_MODES)
    metric_convention = _choice("metric_convention", metric_convention, METRIC_CONVENTIONS)
    sensor_noise = _number("sensor_noise", sensor_noise)
    if sensor_noise < 0 or not math.isfinite(sensor_noise):
        raise ValueError(f"sensor_noise must be non-negative, got {sensor_noise!r}")
    speed_kmh = _number("speed_kmh", speed_kmh)
    iri = _number("iri", iri)
    airfoil_area = _number("airfoil_area", airfoil_area)
    check_bounds("speed_kmh", "speed_kmh", speed_kmh)
    check_bounds("airfoil_area", "airfoil_area", airfoil_area)
    check_bounds("control_hz", "control_hz", _number("control_hz", control_hz))
    check_bounds("physics_hz", "physics_hz", _number("physics_hz", physics_hz))
    if road_model == "shaped":  # (a flat road, iri = 0, leaves the normalisations undefined)
        check_bounds("iri", "iri", iri)
    if not isinstance(record_metrics, (bool, np.bool_)):
        raise TypeError(f"record_metrics must be True or False, got {record_metrics!r}")
    car_p = _params_override(QuarterCarParams(), car, "car")
    if isinstance(airfoil, Mapping) and "area" in airfoil:
        raise ValueError(f"airfoil={{'area': {airfoil['area']!r}}}: set the area with airfoil_area=, "
                         "not inside airfoil")
    af_p = _params_override(AirfoilParams(), airfoil, "airfoil")
    af_p = replace_checked(af_p, {"area": airfoil_area})
    sv_p = _params_override(ServoParams(), servo, "servo")
    task = TaskParams(
        speed_kmh=speed_kmh, control_hz=_number("control_hz", control_hz),
        physics_hz=_number("physics_hz", physics_hz),
        duration_s=(_default_duration(_number("control_hz", control_hz)) if duration_s is None
                    else _number("duration_s", duration_s)),
    )
    rand = Randomization(**_checked_randomize(randomize))
    if rand.iri is not None and road_model != "shaped":
        raise ValueError(f"randomize['iri'] needs road_model='shaped', got {road_model!r}")
    dist = elev = None
    if road_model == "profile":
        from aero_env import road as road_mod

        if profile is None:
            raise ValueError("road_model='profile' needs profile=<CSV path> or (distance_m, elevation_m)")
        if isinstance(profile, (str, os.PathLike)):
            dist, elev = road_mod.load_profile_csv(profile)
        else:
            try:
                dist, elev = profile
            except (TypeError, ValueError):
                raise TypeError("profile must be a CSV path or a (distance_m, elevation_m) pair") from None
        # the fastest car of a speed randomisation (drawn on a 1 km/h grid) needs the
        # longest stretch: check it here, not at the reset that draws it
        top_kmh = task.speed_kmh
        if rand.speed_kmh is not None:
            top_kmh = max(rand.speed_kmh[1], float(np.round(rand.speed_kmh[1])))
        needed = top_kmh / 3.6 * task.episode_steps / task.control_hz
        dist, elev = road_mod.validate_profile(dist, elev)  # NaN, order, shape
        try:
            road_mod.validate_profile(dist, elev, required_length_m=needed)
        except ValueError as e:
            raise ValueError(
                f"profile: {e} (an episode covers {needed:g} m: {top_kmh:g} km/h for "
                f"duration_s={task.duration_s:g})"
            ) from None
        dist, elev = tuple(map(float, dist)), tuple(map(float, elev))
    elif profile is not None:
        raise ValueError(f"profile is only used with road_model='profile', got road_model={road_model!r}")
    road = RoadParams(
        model=road_model, iri=iri, alpha_r=_number("alpha_r", alpha_r), iso_class=iso_class,
        profile_distance_m=dist, profile_elevation_m=elev,
    )
    if record_metrics:
        _check_metrics_possible(task, metric_convention)
    body, tracks = _full_car(vehicle, full_car, two_track, car_p, actuator, road_model, observation)
    preview_signals = _preview(preview, body is not None, observation)
    return EnvConfig(
        full_car=body, two_track=tracks,
        car=car_p, airfoil=af_p, servo=sv_p, road=road, task=task,
        reward=RewardParams(mode=reward, comfort_weight=_number("comfort_weight", comfort_weight),
                            effort_weight=_number("effort_weight", effort_weight)),
        observation=ObservationParams(kind=observation, noise_std=_number("sensor_noise", sensor_noise),
                                      preview=preview_signals),
        randomize=rand, metric_convention=metric_convention, record_metrics=bool(record_metrics),
        damper=damper_p,
    )


def _full_car(vehicle: Any, full_car: Any, two_track: Any, car: QuarterCarParams, actuator: str,
              road_model: str, observation: str) -> tuple[Any, Any]:
    """The full car's body and tracks of ``vehicle="full_car"`` ((None, None) for the quarter car)."""
    vehicle = _choice("vehicle", vehicle, VEHICLES)
    if vehicle == "quarter_car":
        for name, value in (("full_car", full_car), ("two_track", two_track)):
            if value is not None:
                raise ValueError(f"{name}={value!r} needs vehicle='full_car' (AeroFullCar-v0)")
        return None, None
    from aero_env.full_car.params import FullCarParams, TwoTrackRoadParams

    for name, value, allowed in (("actuator", actuator, "airfoil"), ("road_model", road_model, "shaped")):
        if value != allowed:
            raise ValueError(f"vehicle='full_car' supports {name}={allowed!r} only, got {value!r}")
    if isinstance(full_car, Mapping) and "corner" in full_car:
        raise ValueError("full_car={'corner': ...}: set the corners' parameters with car=, not inside full_car")
    body = _params_override(FullCarParams(), full_car, "full_car")
    body = replace_checked(body, {"corner": car}) if body.corner != car else body
    return body, _params_override(TwoTrackRoadParams(), two_track, "two_track")


def _preview(preview: Any, full_car: bool, observation: str) -> tuple[str, ...]:
    """The sensors of ``preview=`` (:func:`make_config`): () for False / None, all for True."""
    from aero_env.observation import SENSOR_NAMES

    if preview is None or (isinstance(preview, (bool, np.bool_)) and not preview):
        return ()
    if isinstance(preview, (bool, np.bool_)):
        signals = SENSOR_NAMES
    elif isinstance(preview, (list, tuple)) and preview and all(isinstance(s, str) for s in preview):
        bad = [s for s in preview if s not in SENSOR_NAMES]
        if bad or len(set(preview)) != len(preview):
            raise ValueError(f"preview must list distinct sensor names of {list(SENSOR_NAMES)}, got {list(preview)!r}"
                             + (f" (unknown: {bad})" if bad else " (repeated names)"))
        signals = tuple(preview)
    else:
        hint = f" (a list: [{preview!r}])" if isinstance(preview, str) and preview in SENSOR_NAMES else ""
        raise ValueError(f"preview must be True, False or a non-empty list of sensor names of {list(SENSOR_NAMES)}, "
                         f"got {preview!r}{hint}")
    if not full_car:
        raise ValueError(f"preview={preview!r} needs vehicle='full_car' (AeroFullCar-v0): the quarter car has no "
                         "front corner to pass its readings back")
    if observation != "sensors":
        raise ValueError(f"preview={preview!r} needs observation='sensors', got observation={observation!r} (the full "
                         "state holds the road and its delay chains already)")
    return signals


def _refuse_unknown(unknown: dict[str, Any]) -> None:
    """A TypeError naming each unknown keyword (with the closest known one)."""
    if not unknown:
        return
    import difflib
    import inspect

    known = [p for p in inspect.signature(make_config).parameters if p != "unknown"]
    parts = []
    for k, v in unknown.items():
        close = difflib.get_close_matches(k, known, n=1)
        parts.append(f"{k}={v!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
    raise TypeError(f"unknown keyword argument(s) {', '.join(parts)}; known keywords: {known}")


def _damper(actuator: Any, damper: Any, road_model: Any, randomize: Any) -> DamperParams | None:
    """The damper parameters of ``actuator="damper"`` (None for the airfoil car)."""
    actuator = _choice("actuator", actuator, ACTUATORS)
    if actuator == "airfoil":
        if damper is not None:
            raise ValueError(f"damper={damper!r} needs actuator='damper' (AeroQuarterCarDamper-v0)")
        return None
    if road_model != "shaped":
        raise ValueError(f"actuator='damper' supports road_model='shaped' only, got {road_model!r}")
    if damper is None:
        return DamperParams()
    if isinstance(damper, DamperParams):
        return damper
    if isinstance(damper, Mapping):
        unknown = sorted(set(damper) - {"c_min", "c_max"})
        if unknown:
            raise TypeError(f"damper has unknown field(s) {unknown}; known: ['c_max', 'c_min']")
        return DamperParams(**{k: _number(f"damper[{k!r}]", v) for k, v in damper.items()})
    raise TypeError(f"damper must be a DamperParams or a dict, got {type(damper).__name__}")


def _check_metrics_possible(task: TaskParams, convention: str) -> None:
    """Raise now, not at the end of the first episode, if its metrics cannot be computed.

    The paper's indexes need a Welch estimate up to 20 Hz: enough samples and a control
    rate above 40 Hz.  Rather than restating ``aero_env.metrics``' rules, run it once on
    a synthetic record of the episode's length.
    """
    from aero_env import metrics
    from aero_env.kernels.layout import RECORDED

    # a record longer than a few Welch segments passes whenever one of that length does: check at
    # most that much (construction must not cost time in proportion to the episode)
    steps = min(task.episode_steps, int(4 * metrics.DEFAULT_SEGMENT_S * task.control_hz) + 16)
    rng = np.random.default_rng(0)
    signals = {name: rng.standard_normal((1, max(steps, 1))) for name in RECORDED}
    try:
        metrics.episode_metrics(signals, task.control_hz, 1.0, 1.0, convention=convention)
    except ValueError as e:
        raise ValueError(
            f"duration_s={task.duration_s:g} at control_hz={task.control_hz:g} ({task.episode_steps} steps) "
            f"cannot give the episode-end metrics: {e}; use a longer duration_s, a faster "
            f"control_hz, or record_metrics=False"
        ) from None


def _default_duration(control_hz: float) -> float:
    # a non-positive rate is rejected by TaskParams with its own message
    return DEFAULT_EPISODE_STEPS / control_hz if control_hz > 0 else 1.0


def _checked_randomize(randomize: Mapping[str, Any] | None) -> dict[str, Any]:
    if randomize is None:
        return {}
    if not isinstance(randomize, Mapping):
        raise TypeError(f"randomize must be a dict of ranges, got {type(randomize).__name__}")
    unknown = sorted(set(randomize) - set(RANDOMIZABLE))
    if unknown:
        raise ValueError(f"randomize has unknown key(s) {unknown}; known: {list(RANDOMIZABLE)}")
    out: dict[str, Any] = {}
    for k, v in randomize.items():
        if v is None:
            out[k] = None
            continue
        try:
            pair = tuple(_number(f"randomize[{k!r}]", x) for x in v)
        except TypeError:
            raise ValueError(f"randomize[{k!r}] must be a (low, high) pair of numbers, got {v!r}") from None
        out[k] = pair
    return out
