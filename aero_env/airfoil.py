"""Static aerodynamics of the airfoil: lift map, drag polar and hinge moment (eq. 4).

The unsteady lag (eq. 5, Jones) and the servo are linear and live in
:mod:`aero_env.linear_model`; here are the memoryless maps applied to the
*effective* (Wagner-lagged) angle of attack.
"""

from __future__ import annotations

import math

import numpy as np

from aero_env.params import AirfoilParams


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


def lift_coefficient(alpha_eff: np.ndarray, airfoil: AirfoilParams) -> np.ndarray:
    """Static lift coefficient C_L(alpha) [-] of the effective angle ``alpha_eff`` [rad].

    ``"cubic"``: C_La a (1 - a^2 / (3 a_s^2)) for |a| <= a_s and +-C_L,max beyond,
    with C_La = 1.5 C_L,max / a_s (zero slope at the stall angle a_s).
    ``"linear"``: C_La a (the cubic's slope at zero, unbounded).
    """
    a = np.asarray(alpha_eff, dtype=float)
    slope = airfoil.lift_slope
    if airfoil.lift_curve == "linear":
        return slope * a
    a_s = airfoil.stall_angle
    clipped = np.clip(a, -a_s, a_s)
    return slope * clipped * (1.0 - clipped * clipped / (3.0 * a_s * a_s))


def lift_residual(alpha_eff: np.ndarray, airfoil: AirfoilParams) -> np.ndarray:
    """Nonlinear part C_L(a) - C_La a [-] (zero for the ``"linear"`` curve).

    The simulator integrates C_La a exactly with the linear dynamics and holds only this
    residual over each physics step.
    """
    a = np.asarray(alpha_eff, dtype=float)
    return lift_coefficient(a, airfoil) - airfoil.lift_slope * a


def drag_coefficient(alpha_eff: np.ndarray, airfoil: AirfoilParams) -> np.ndarray:
    """Drag polar C_D = C_D0 + C_L^2 / (pi e AR) [-]."""
    cl = lift_coefficient(alpha_eff, airfoil)
    return airfoil.cd0 + cl * cl / (math.pi * airfoil.oswald_efficiency * airfoil.aspect_ratio)


def hinge_moment(alpha_eff: np.ndarray, airfoil: AirfoilParams, speed_mps: float) -> np.ndarray:
    """Aerodynamic moment about the pivot, nose-up positive [N m].

    M = 1/2 rho V^2 S c (x_ac - x_p) C_N with C_N = C_L cos a + C_D sin a; a symmetric
    foil has no moment about its aerodynamic centre (C_m,ac = 0).  With the pivot behind
    the aerodynamic centre the moment is restoring (nose-down for positive lift).
    """
    a = np.asarray(alpha_eff, dtype=float)
    cn = lift_coefficient(a, airfoil) * np.cos(a) + drag_coefficient(a, airfoil) * np.sin(a)
    arm = airfoil.aero_center_chord_fraction - airfoil.pivot_chord_fraction
    return dynamic_pressure_area(airfoil, speed_mps) * airfoil.chord * arm * cn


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
    effective (lagged) angle ``alpha_eff``, the rates at the geometric angle.  Positive when the actuator does
    work; negative when the flow drives it (no regeneration credit is assumed by the RMS).
    """
    torque = airfoil.inertia * np.asarray(alpha_accel) - hinge_moment(alpha_eff, airfoil, speed_mps)
    return torque * np.asarray(alpha_rate)
