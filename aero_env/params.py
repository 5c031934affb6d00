"""Typed, frozen parameter sets of the quarter car, the airfoil, the road and the task.

Every field is a primary SI value (units in the field comment); derived values are
properties, never stored copies.  The defaults are Table I of Corno et al. plus the
documented choices of ``docs/model.md`` for everything the paper leaves open.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

GRAVITY_MPS2 = 9.80665
KMH = 1.0 / 3.6


#: Plausibility bounds [low, high] of the driving condition, the rates and the servo: a road car.
#: Beyond them the exact discretisation's matrix functions fail (eigenvalues, overflow) or the
#: normalisations are undefined (a flat road has no passive motion to compare with).
BOUNDS = {
    "speed_kmh": (1.0, 600.0),  # km/h
    "iri": (1e-4, 50.0),  # m/km (> 0: smooth motorway ~1, unpaved ~20; linear-regime studies use ~0.003)
    "airfoil_area": (1e-3, 5.0),  # m^2
    "control_hz": (1.0, 20000.0),  # Hz
    "physics_hz": (1.0, 200000.0),  # Hz
    "servo_bandwidth_hz": (0.01, 1000.0),  # Hz
}


def check_bounds(where: str, key: str, value: float) -> None:
    """ValueError naming ``where`` and the value unless ``value`` lies in ``BOUNDS[key]``."""
    lo, hi = BOUNDS[key]
    if not (isinstance(value, (int, float)) and not isinstance(value, bool) and lo <= value <= hi):
        raise ValueError(f"{where} must lie in [{lo:g}, {hi:g}] (the plausible range of a road car), got {value!r}")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _require_positive(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (_is_number(value) and value > 0):
            raise ValueError(
                f"{type(obj).__name__}.{name} must be a positive finite number, got {value!r}"
            )


def _require_nonnegative(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (_is_number(value) and value >= 0):
            raise ValueError(
                f"{type(obj).__name__}.{name} must be a non-negative finite number, got {value!r}"
            )


def _require_choice(obj: Any, name: str, choices: tuple[str, ...]) -> None:
    value = getattr(obj, name)
    if value not in choices:
        raise ValueError(
            f"{type(obj).__name__}.{name} must be one of {choices}, got {value!r}"
        )


@dataclass(frozen=True)
class QuarterCarParams:
    """Quarter car of eq. (1), Table I.

    Attributes
    ----------
    sprung_mass : float
        M, sprung (chassis) mass [kg].
    unsprung_mass : float
        m, unsprung (wheel) mass [kg].
    damping : float
        c, suspension damper coefficient [N s/m].
    spring_stiffness : float
        k, suspension spring stiffness [N/m].
    tire_stiffness : float
        k_t, tyre vertical stiffness [N/m].
    """

    sprung_mass: float = 310.0  # kg
    unsprung_mass: float = 40.0  # kg
    damping: float = 2500.0  # N s/m
    spring_stiffness: float = 3.0e4  # N/m
    tire_stiffness: float = 2.0e5  # N/m

    def __post_init__(self) -> None:
        _require_positive(
            self, "sprung_mass", "unsprung_mass", "damping", "spring_stiffness", "tire_stiffness"
        )

    @property
    def static_tire_load(self) -> float:
        """Static tyre load (M + m) g [N]."""
        return (self.sprung_mass + self.unsprung_mass) * GRAVITY_MPS2

    @property
    def static_tire_compression(self) -> float:
        """Static tyre compression (M + m) g / k_t [m]."""
        return self.static_tire_load / self.tire_stiffness

    @property
    def static_spring_compression(self) -> float:
        """Static suspension compression M g / k [m]."""
        return self.sprung_mass * GRAVITY_MPS2 / self.spring_stiffness


#: The built-in lift curves (``AirfoilParams.lift_curve`` may also be a table).
LIFT_CURVES = ("cubic", "linear")


@dataclass(frozen=True)
class AirfoilParams:
    """Airfoil on the wheel axle (Sec. II-B) and its aerodynamics.

    Attributes
    ----------
    air_density : float
        rho [kg/m^3]; Table I gives 1.275 (the printed G1, G2 use 1.2, docs/model_notes.md §1.2).
    area : float
        S, planform area [m^2].
    chord : float
        c, chord [m]; not given by the paper.  The span S / c changes with S, the chord
        stays (the chord is bounded by the space around the wheel).
    cl_max : float
        Maximum lift coefficient, reached at ``stall_angle`` (0.66 gives the paper's
        130 N at 200 km/h, S = 0.1 m^2, rho = 1.275).
    stall_angle : float
        Angle of maximum lift [rad] (15 deg); commands are saturated there.
    lift_curve : str or LiftTable
        ``"cubic"``: C_L(a) = C_La a (1 - a^2 / (3 a_s^2)) for |a| <= a_s, C_L,max beyond
        (zero slope at stall, NACA0014-like rounding); ``"linear"``: C_La a for all a; or a
        user polar: a :class:`~aero_env.lift_table.LiftTable`, a 2-column array of
        (angle [deg], C_L) or the path of a CSV file of it (PCHIP, odd extension of a
        positive-angle table, stall beyond its last angle; ``aero_env.lift_table``).
    unsteady_model : str
        ``"jones"`` (standard Jones approximation of the Wagner function, DC gain 1),
        ``"paper_eq5"`` (eq. 5 as printed: no direct term, DC gain A1 + A2 = 0.5) or
        ``"quasi_steady"`` (no lag).
    jones_a1, jones_a2, jones_b1, jones_b2 : float
        Jones coefficients A1, A2, b1, b2 [-] (0.165, 0.335, 0.0455, 0.3).
    cd0 : float
        Zero-lift drag coefficient [-].
    oswald_efficiency : float
        Span efficiency e of the induced drag C_L^2 / (pi e AR) [-].
    pivot_chord_fraction : float
        Hinge (pivot) position from the leading edge as a fraction of chord [-].
    aero_center_chord_fraction : float
        Aerodynamic centre as a fraction of chord [-] (quarter chord, symmetric foil).
    mass : float
        Airfoil mass [kg], for the rotary inertia about the pivot.
    """

    air_density: float = 1.275  # kg/m^3
    area: float = 0.1  # m^2
    chord: float = 0.16  # m
    cl_max: float = 0.66  # -
    stall_angle: float = math.radians(15.0)  # rad
    lift_curve: Any = "cubic"  # "cubic" | "linear" | LiftTable
    unsteady_model: str = "jones"
    jones_a1: float = 0.165
    jones_a2: float = 0.335
    jones_b1: float = 0.0455
    jones_b2: float = 0.3
    cd0: float = 0.009  # -
    oswald_efficiency: float = 0.8  # -
    pivot_chord_fraction: float = 0.30  # -
    aero_center_chord_fraction: float = 0.25  # -
    mass: float = 1.2  # kg

    def __post_init__(self) -> None:
        _require_positive(
            self, "air_density", "area", "chord", "cl_max", "stall_angle", "jones_b1",
            "jones_b2", "oswald_efficiency", "mass",
        )
        check_bounds("AirfoilParams.area", "airfoil_area", self.area)
        _require_nonnegative(self, "jones_a1", "jones_a2", "cd0")
        if not (isinstance(self.lift_curve, str) and self.lift_curve in LIFT_CURVES):
            from aero_env.lift_table import LiftTable

            object.__setattr__(self, "lift_curve", LiftTable.from_any(self.lift_curve))
        _require_choice(self, "unsteady_model", ("jones", "paper_eq5", "quasi_steady"))
        if not 0.0 <= self.pivot_chord_fraction <= 1.0:
            raise ValueError(
                f"AirfoilParams.pivot_chord_fraction must lie in [0, 1], got {self.pivot_chord_fraction!r}"
            )

    @property
    def span(self) -> float:
        """Span S / c [m]."""
        return self.area / self.chord

    @property
    def aspect_ratio(self) -> float:
        """Aspect ratio span^2 / S [-]."""
        return self.span**2 / self.area

    @property
    def lift_slope(self) -> float:
        """C_La, slope of the static lift curve at alpha = 0 [1/rad] (the table's, for a table)."""
        if not isinstance(self.lift_curve, str):
            return self.lift_curve.slope_at_zero
        return 1.5 * self.cl_max / self.stall_angle

    @property
    def inertia(self) -> float:
        """Rotary inertia about the pivot, thin uniform plate [kg m^2]."""
        return self.mass * self.chord**2 * (1.0 / 12.0 + (self.pivot_chord_fraction - 0.5) ** 2)


@dataclass(frozen=True)
class ServoParams:
    """Angle actuator A(s) = wn^2 / (s^2 + 2 zeta wn s + wn^2) with wn = 2 pi f_c.

    Attributes
    ----------
    bandwidth_hz : float
        f_c [Hz] (10 Hz, Sec. III).
    damping : float
        zeta [-]; not given by the paper.  1/sqrt(2) makes f_c both the natural and the
        -3 dB frequency.
    """

    bandwidth_hz: float = 10.0  # Hz
    damping: float = 1.0 / math.sqrt(2.0)  # -

    def __post_init__(self) -> None:
        _require_positive(self, "bandwidth_hz", "damping")
        check_bounds("ServoParams.bandwidth_hz", "servo_bandwidth_hz", self.bandwidth_hz)

    @property
    def natural_frequency(self) -> float:
        """wn [rad/s]."""
        return 2.0 * math.pi * self.bandwidth_hz


ROAD_MODELS = ("shaped", "iso8608", "profile")
ISO8608_CLASSES = ("A", "B", "C", "D", "E", "F", "G", "H")


@dataclass(frozen=True)
class RoadParams:
    """Road model.

    Attributes
    ----------
    model : str
        ``"shaped"``: eq. (6), first-order spatial process, sigma from ``iri``;
        ``"iso8608"``: ISO 8608 class ``iso_class`` by spectral synthesis;
        ``"profile"``: a measured profile (``profile_distance_m``, ``profile_elevation_m``).
    iri : float
        Target International Roughness Index [m/km] (``shaped`` model).
    alpha_r : float
        Spatial pole of eq. (6) [1/m] (0.15, standard asphalt); also the corner of the
        reward's inverse road-shaping weight for every road model.
    iso_class : str
        ISO 8608 class A-H (``iso8608`` model).
    profile_distance_m, profile_elevation_m : tuple of float
        Measured profile, distance [m] (strictly increasing) and elevation [m].
    """

    model: str = "shaped"
    iri: float = 3.5  # m/km
    alpha_r: float = 0.15  # 1/m
    iso_class: str = "C"
    profile_distance_m: tuple[float, ...] | None = None
    profile_elevation_m: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        _require_choice(self, "model", ROAD_MODELS)
        _require_nonnegative(self, "iri")
        _require_positive(self, "alpha_r")
        _require_choice(self, "iso_class", ISO8608_CLASSES)
        if self.model == "profile":
            if self.profile_distance_m is None or self.profile_elevation_m is None:
                raise ValueError(
                    "RoadParams.profile_distance_m and profile_elevation_m are required for road model 'profile'"
                )


@dataclass(frozen=True)
class TaskParams:
    """Driving condition, rates and episode length.

    Attributes
    ----------
    speed_kmh : float
        Vehicle speed [km/h] (200 nominal; the paper's grid spans 150-250).
    control_hz : float
        Control (action) rate [Hz]; 200 by default (sample-and-hold delay, docs/model_notes.md §6.2).
    physics_hz : float
        Rate at which the nonlinear lift map is evaluated [Hz]; an integer multiple of
        ``control_hz``.  The linear dynamics are exact whatever its value.
    duration_s : float
        Episode length [s]; episodes end by truncation only.
    """

    speed_kmh: float = 200.0  # km/h
    control_hz: float = 200.0  # Hz
    physics_hz: float = 1000.0  # Hz
    duration_s: float = 10.0  # s

    def __post_init__(self) -> None:
        _require_positive(self, "speed_kmh", "control_hz", "physics_hz", "duration_s")
        for name in ("speed_kmh", "control_hz", "physics_hz"):
            check_bounds(f"TaskParams.{name}", name, getattr(self, name))
        ratio = self.physics_hz / self.control_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"TaskParams.physics_hz ({self.physics_hz!r}) must be an integer multiple of "
                f"control_hz ({self.control_hz!r})"
            )

    @property
    def speed_mps(self) -> float:
        """V [m/s]."""
        return self.speed_kmh * KMH

    @property
    def substeps(self) -> int:
        """Physics substeps per control step [-]."""
        return int(round(self.physics_hz / self.control_hz))

    @property
    def control_dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_hz

    @property
    def episode_steps(self) -> int:
        """Control steps per episode [-]."""
        return int(round(self.duration_s * self.control_hz))


@dataclass(frozen=True)
class DamperParams:
    """Semi-active damper of ``AeroQuarterCarDamper-v0`` (the actuator of Fig. 4's references).

    The normalised action a in [-1, 1] sets the damper coefficient
    ``c = c_min + (a + 1) / 2 (c_max - c_min)`` [N s/m], zero-order held over the control period.

    Attributes
    ----------
    c_min, c_max : float
        Range of the damper coefficient [N s/m] (500-6000 around Table I's 2500).
    """

    c_min: float = 500.0  # N s/m
    c_max: float = 6000.0  # N s/m

    def __post_init__(self) -> None:
        if not (0.0 <= self.c_min < self.c_max and math.isfinite(self.c_max)):
            raise ValueError(f"DamperParams needs 0 <= c_min < c_max, got c_min={self.c_min!r}, c_max={self.c_max!r}")

    def coefficient(self, action):
        """c [N s/m] of a normalised action (clipped to [-1, 1])."""
        a = np.clip(action, -1.0, 1.0)
        return self.c_min + 0.5 * (a + 1.0) * (self.c_max - self.c_min)

    def action(self, c):
        """Normalised action of a damper coefficient c [N s/m]."""
        return 2.0 * (np.asarray(c, dtype=float) - self.c_min) / (self.c_max - self.c_min) - 1.0


def replace_checked(obj: Any, changes: Mapping[str, Any]) -> Any:
    """``dataclasses.replace`` that names an unknown field instead of a TypeError."""
    names = {f.name for f in dataclasses.fields(obj)}
    unknown = sorted(set(changes) - names)
    if unknown:
        raise TypeError(
            f"{type(obj).__name__} has no field(s) {unknown}; known fields: {sorted(names)}"
        )
    return dataclasses.replace(obj, **dict(changes))


__all__ = [
    "GRAVITY_MPS2",
    "QuarterCarParams",
    "AirfoilParams",
    "DamperParams",
    "ServoParams",
    "RoadParams",
    "TaskParams",
    "ROAD_MODELS",
    "ISO8608_CLASSES",
    "replace_checked",
    "field",
]
