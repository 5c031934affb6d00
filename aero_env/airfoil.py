"""Static aerodynamics of the airfoil: lift map, drag polar, hinge moment and actuator power (eq. 4).

The unsteady lag (eq. 5, Jones) and the servo are linear and live in
:mod:`aero_env.linear_model`; here are the memoryless maps applied to the *effective*
(Wagner-lagged) angle of attack.

Each map is defined once, as an elementwise function of packed parameters
(``*_of``, :mod:`aero_env.elementwise`): the numpy backend calls it on arrays and the numba
kernel compiles the same code.  The functions of :class:`~aero_env.params.AirfoilParams`
(``lift_coefficient(alpha, airfoil)`` ...) are the documented entry points; they pack the
parameters (:func:`lift_params`) and call the same definitions.

The lift curve is one of

``"cubic"`` (default, kind :data:`LIFT_CUBIC`)
    C_La a (1 - a^2 / (3 a_s^2)) for |a| <= a_s and +-C_L,max beyond, with
    C_La = 1.5 C_L,max / a_s (zero slope at the stall angle a_s; NACA0014-like rounding).
``"linear"`` (:data:`LIFT_LINEAR`)
    C_La a (the cubic's slope at zero, unbounded).
a table (:class:`~aero_env.lift_table.LiftTable`, :data:`LIFT_TABLE`)
    a user polar, PCHIP-interpolated on a uniform grid, stall (held end value) beyond it.

Packed lift parameters ``p`` (1-D float64): ``p[0]`` C_La [1/rad], ``p[1]`` a_s [rad],
``p[2]`` 1 / (3 a_s^2), then for tables ``p[3]`` lowest and ``p[4]`` highest table angle
[rad], ``p[5]`` 1 / cell width [1/rad], ``p[6]`` cells n, ``p[7:8 + n]`` C_L at the knots,
``p[8 + n:9 + 2 n]`` slope x cell width at the knots.
"""

from __future__ import annotations

import math

import numpy as np

from aero_env.elementwise import cell_index, clip, cossin, elementwise, to_index
from aero_env.params import AirfoilParams

LIFT_LINEAR, LIFT_CUBIC, LIFT_TABLE = 0, 1, 2
_P_TABLE = 7  # first knot value in the packed parameters


def dynamic_pressure_area(airfoil: AirfoilParams, speed_mps: float) -> float:
    """k_v = 1/2 rho V^2 S of eq. (1) [N per unit lift coefficient].

    Parameters
    ----------
    airfoil : AirfoilParams
        Air density [kg/m^3] and area [m^2].
    speed_mps : float
        Air-flow speed V [m/s] (the vehicle speed, still air).
    """
    return 0.5 * airfoil.air_density * speed_mps**2 * airfoil.area


def lift_params(airfoil: AirfoilParams) -> tuple[int, np.ndarray]:
    """``(kind, p)``: the lift curve of ``airfoil`` packed for the ``*_of`` functions."""
    a_s = airfoil.stall_angle
    head = [airfoil.lift_slope, a_s, 1.0 / (3.0 * a_s * a_s)]
    curve = airfoil.lift_curve
    if isinstance(curve, str):
        kind = LIFT_CUBIC if curve == "cubic" else LIFT_LINEAR
        return kind, np.array(head + [0.0] * 4)
    lo, hi, n, values, slopes = curve.grid()
    p = np.concatenate([head, [lo, hi, n / (hi - lo), float(n)], values, slopes])
    return LIFT_TABLE, p


@elementwise
def table_lift_of(a, p):
    """C_L of a table (cubic Hermite on the uniform grid; held end values beyond it)."""
    u = (clip(a, p[3], p[4]) - p[3]) * p[5]
    i = cell_index(u, p[6])
    t = u - i
    n1 = to_index(p[6]) + 1  # knots
    y0 = p[_P_TABLE + i]
    y1 = p[_P_TABLE + 1 + i]
    m0 = p[_P_TABLE + n1 + i]
    m1 = p[_P_TABLE + n1 + 1 + i]
    s = 1.0 - t
    return (y0 * (1.0 + 2.0 * t) + m0 * t) * (s * s) + (y1 * (3.0 - 2.0 * t) - m1 * s) * (t * t)


@elementwise
def lift_coefficient_of(a, kind, p):
    """Static lift coefficient C_L [-] of the effective angle ``a`` [rad] (packed curve)."""
    if kind == LIFT_LINEAR:
        return p[0] * a
    if kind == LIFT_CUBIC:
        c = clip(a, -p[1], p[1])
        return p[0] * c * (1.0 - c * c * p[2])
    return table_lift_of(a, p)


@elementwise
def lift_residual_force_of(a, kv, kind, p):
    """Nonlinear part of the lift force k_v (C_L(a) - C_La a) [N]: the part the simulator holds
    over each physics sub-step (the linear part is integrated exactly)."""
    return kv * (lift_coefficient_of(a, kind, p) - p[0] * a)


@elementwise
def drag_coefficient_of(cl, cd0, inv_cd_den):
    """Drag polar C_D = C_D0 + C_L^2 / (pi e AR) [-] (``inv_cd_den`` = 1 / (pi e AR))."""
    return cd0 + cl * cl * inv_cd_den


@elementwise
def normal_force_coefficient_of(a, kind, p, cd0, inv_cd_den):
    """C_N = C_L cos a + C_D sin a [-]."""
    cl = lift_coefficient_of(a, kind, p)
    cd = drag_coefficient_of(cl, cd0, inv_cd_den)
    cs, sn = cossin(a)
    return cl * cs + cd * sn


@elementwise
def actuator_power_of(a_eff, a_rate, a_accel, kind, p, inertia, hinge_gain, cd0, inv_cd_den):
    """Mechanical power of the angle actuator (I alpha_ddot - M_aero) alpha_dot [W].

    ``hinge_gain`` = 1/2 rho V^2 S c (x_ac - x_p): the hinge moment is ``hinge_gain C_N``.
    """
    cn = normal_force_coefficient_of(a_eff, kind, p, cd0, inv_cd_den)
    return (inertia * a_accel - hinge_gain * cn) * a_rate


def hinge_gain(airfoil: AirfoilParams, speed_mps: float) -> float:
    """1/2 rho V^2 S c (x_ac - x_p) [N m]: the hinge moment per unit C_N."""
    arm = airfoil.aero_center_chord_fraction - airfoil.pivot_chord_fraction
    return dynamic_pressure_area(airfoil, speed_mps) * airfoil.chord * arm


def inverse_drag_denominator(airfoil: AirfoilParams) -> float:
    """1 / (pi e AR) [-]."""
    return 1.0 / (math.pi * airfoil.oswald_efficiency * airfoil.aspect_ratio)


def lift_coefficient(alpha_eff: np.ndarray, airfoil: AirfoilParams) -> np.ndarray:
    """Static lift coefficient C_L(alpha) [-] of the effective angle ``alpha_eff`` [rad]."""
    return lift_coefficient_of(np.asarray(alpha_eff, dtype=float), *lift_params(airfoil))


def lift_residual(alpha_eff: np.ndarray, airfoil: AirfoilParams) -> np.ndarray:
    """Nonlinear part C_L(a) - C_La a [-] (zero for the ``"linear"`` curve)."""
    return lift_residual_force_of(np.asarray(alpha_eff, dtype=float), 1.0, *lift_params(airfoil))


def drag_coefficient(alpha_eff: np.ndarray, airfoil: AirfoilParams) -> np.ndarray:
    """Drag polar C_D = C_D0 + C_L^2 / (pi e AR) [-]."""
    return drag_coefficient_of(lift_coefficient(alpha_eff, airfoil), airfoil.cd0, inverse_drag_denominator(airfoil))


def hinge_moment(alpha_eff: np.ndarray, airfoil: AirfoilParams, speed_mps: float) -> np.ndarray:
    """Aerodynamic moment about the pivot, nose-up positive [N m].

    M = 1/2 rho V^2 S c (x_ac - x_p) C_N with C_N = C_L cos a + C_D sin a; a symmetric
    foil has no moment about its aerodynamic centre (C_m,ac = 0).  With the pivot behind
    the aerodynamic centre the moment is restoring (nose-down for positive lift).
    """
    a = np.asarray(alpha_eff, dtype=float)
    kind, p = lift_params(airfoil)
    cn = normal_force_coefficient_of(a, kind, p, airfoil.cd0, inverse_drag_denominator(airfoil))
    return hinge_gain(airfoil, speed_mps) * cn


def actuator_power(
    alpha_eff: np.ndarray,
    alpha_rate: np.ndarray,
    alpha_accel: np.ndarray,
    airfoil: AirfoilParams,
    speed_mps: float,
) -> np.ndarray:
    """Mechanical power the angle actuator delivers [W].

    P = (I alpha_ddot - M_aero) alpha_dot: the actuator torque balances the rotary inertia
    about the pivot and the aerodynamic hinge moment.  The hinge moment is evaluated at the
    effective (lagged) angle ``alpha_eff``, the rates at the geometric angle.  Positive when the
    actuator does work; negative when the flow drives it (no regeneration credit is assumed by
    the RMS).
    """
    kind, p = lift_params(airfoil)
    return actuator_power_of(
        np.asarray(alpha_eff, dtype=float), np.asarray(alpha_rate, dtype=float), np.asarray(alpha_accel, dtype=float),
        kind, p, airfoil.inertia, hinge_gain(airfoil, speed_mps), airfoil.cd0, inverse_drag_denominator(airfoil),
    )
