"""The full car as a named continuous-time block: rigid body on four quarter-car corners.

Axes ISO 8855 (x forward, y left, z up), deviations from static equilibrium.  The body
has heave z [m] (up), pitch theta [rad] (positive nose *down*, right-handed about y)
and roll phi [rad] (positive left side *up*, right-handed about x).  The body point
above corner i, at (x_i, y_i) from the CG (x = +a front, -b rear; y = +t/2 left,
-t/2 right), moves by

    u_i = z - x_i theta + y_i phi        (front: z - a theta +- t_f/2 phi; rear: z + b theta +- t_r/2 phi)

The corner's suspension deflection is d_i = u_i - z_t,i (the quarter car's
``suspension_deflection`` z - z_t), its tyre deflection z_t,i - z_r,i.  The suspension
pushes the body up by -k d_i - c d_i' at corner i and the wheel by the opposite force;
an anti-roll bar of roll stiffness K [N m/rad] on an axle of track t adds the forces
-+ (K / t^2)(d_left - d_right) at its left and right corners (so a body roll phi with the
wheels held adds K phi to the axle's roll moment).  The tyre pushes the wheel by
-k_t (z_t,i - z_r,i), and the lift F_i of the corner's airfoil acts on the wheel, positive
up, as in :func:`aero_env.linear_model.quarter_car`.
"""

from __future__ import annotations

import numpy as np

from aero_env.full_car.params import CORNERS, FullCarParams
from aero_env.linear_model import QUARTER_CAR_OUTPUTS, NamedStateSpace

BODY_COORDS = ("z", "theta", "phi")
#: Generalised coordinates q: the body's three, then the four wheels' heights.
COORDS = BODY_COORDS + tuple(f"{c}_z_t" for c in CORNERS)
STATES = COORDS + tuple(f"{name}_dot" for name in COORDS)
INPUTS = tuple(f"{c}_road_height" for c in CORNERS) + tuple(f"{c}_lift_force" for c in CORNERS)
BODY_OUTPUTS = ("heave", "pitch", "roll", "heave_accel", "pitch_accel", "roll_accel", "pitch_rate", "roll_rate")
OUTPUTS = tuple(f"{c}_{name}" for c in CORNERS for name in QUARTER_CAR_OUTPUTS) + BODY_OUTPUTS


def corner_geometry(car: FullCarParams) -> np.ndarray:
    """T (4, 3): u = T [z, theta, phi], the body's vertical motion above each corner [m per m, rad]."""
    x, y = np.asarray(car.corner_x), np.asarray(car.corner_y)
    return np.column_stack([np.ones(4), -x, y])


def corner_stiffness(car: FullCarParams) -> np.ndarray:
    """K_c (4, 4) [N/m]: corner forces -K_c d from the springs and the anti-roll bars."""
    K = car.corner.spring_stiffness * np.eye(4)
    pair = np.array([[1.0, -1.0], [-1.0, 1.0]])
    K[:2, :2] += car.front_roll_stiffness / car.track_front**2 * pair
    K[2:, 2:] += car.rear_roll_stiffness / car.track_rear**2 * pair
    return K


def mass_stiffness_damping(car: FullCarParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M, K, C (7, 7) of M q'' + C q' + K q = B_r z_r + B_l F in the coordinates ``COORDS``.

    K = S^T K_c S + diag(0, 0, 0, k_t I) and C = c S^T S with S = [T, -I] the map from q to
    the suspension deflections d.
    """
    qc = car.corner
    S = np.hstack([corner_geometry(car), -np.eye(4)])
    K = S.T @ corner_stiffness(car) @ S
    K[3:, 3:] += qc.tire_stiffness * np.eye(4)
    C = qc.damping * (S.T @ S)
    M = np.diag([car.sprung_mass, car.pitch_inertia, car.roll_inertia] + [qc.unsprung_mass] * 4)
    return M, K, C


def _output_rows(car: FullCarParams, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """C, D of ``OUTPUTS`` (corner groups in the quarter car's order, then the body's)."""
    T = corner_geometry(car)
    pos = np.hstack([np.eye(7), np.zeros((7, 7))])
    vel = np.hstack([np.zeros((7, 7)), np.eye(7)])
    acc, acc_d = A[7:], B[7:]
    rows, drows = [], []
    for i in range(4):
        w = 3 + i  # the wheel's coordinate
        body_pos, body_vel, body_acc = T[i] @ pos[:3], T[i] @ vel[:3], T[i] @ acc[:3]
        road = np.zeros(8)
        road[i] = -1.0
        signals = {
            "tire_deflection": (pos[w], road), "chassis_accel": (body_acc, T[i] @ acc_d[:3]),
            "suspension_deflection": (body_pos - pos[w], np.zeros(8)),
            "suspension_velocity": (body_vel - vel[w], np.zeros(8)), "wheel_accel": (acc[w], acc_d[w]),
            "chassis_velocity": (body_vel, np.zeros(8)), "wheel_velocity": (vel[w], np.zeros(8)),
            "chassis_position": (body_pos, np.zeros(8)), "wheel_position": (pos[w], np.zeros(8)),
        }
        for name in QUARTER_CAR_OUTPUTS:
            rows.append(signals[name][0])
            drows.append(signals[name][1])
    for j in range(3):
        rows.append(pos[j])
        drows.append(np.zeros(8))
    for j in range(3):
        rows.append(acc[j])
        drows.append(acc_d[j])
    for j in (1, 2):  # pitch and roll rates (the gyros of an IMU)
        rows.append(vel[j])
        drows.append(np.zeros(8))
    return np.array(rows), np.array(drows)


def full_car(car: FullCarParams) -> NamedStateSpace:
    """The full car: states ``STATES`` (q then q'), inputs ``INPUTS``, outputs ``OUTPUTS``.

    Inputs: ``{corner}_road_height`` z_r,i [m] and ``{corner}_lift_force`` F_i [N] (on the
    wheel, positive up).  Outputs: the quarter car's outputs of each corner prefixed
    ``fl_``, ``fr_``, ``rl_``, ``rr_`` (``chassis_*`` are the body point above the corner),
    then ``heave`` [m], ``pitch``, ``roll`` [rad] and their accelerations [m/s^2, rad/s^2].
    """
    M, K, C = mass_stiffness_damping(car)
    Minv = np.diag(1.0 / np.diag(M))
    B_force = np.zeros((7, 8))
    B_force[3:, :4] = car.corner.tire_stiffness * np.eye(4)
    B_force[3:, 4:] = np.eye(4)
    A = np.block([[np.zeros((7, 7)), np.eye(7)], [-Minv @ K, -Minv @ C]])
    B = np.vstack([np.zeros((7, 8)), Minv @ B_force])
    Cout, D = _output_rows(car, A, B)
    return NamedStateSpace(A, B, Cout, D, STATES, INPUTS, OUTPUTS)


__all__ = ["BODY_COORDS", "COORDS", "STATES", "INPUTS", "OUTPUTS", "BODY_OUTPUTS", "corner_geometry",
           "corner_stiffness", "mass_stiffness_damping", "full_car"]
