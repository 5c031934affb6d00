"""The full car's model (aero_env.full_car): decoupling, closed forms, the delay, Lyapunov, bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from aero_env.dynamics import OUT, build_discrete_model, continuous_plant
from aero_env.full_car.blocks import full_car, mass_stiffness_damping
from aero_env.full_car.discrete import build_full_car_discrete_model, passive_output_covariance, reduced_lyapunov
from aero_env.full_car.params import CORNERS, FullCarParams, TwoTrackRoadParams
from aero_env.full_car.plant import continuous_full_car_plant
from aero_env.full_car.road import two_track_road
from aero_env.linear_model import quarter_car
from aero_env.params import AirfoilParams, QuarterCarParams, ServoParams

V = 200.0 / 3.6  # m/s
ALPHA_R = 0.15  # 1/m
FREQ = np.logspace(-1, 2, 200)  # Hz, 0.1-100 Hz
#: Corner patterns of the body's modes (heave, pitch, roll) and of the warp the rigid body cannot take.
PATTERNS = {"heave": (1, 1, 1, 1), "pitch": (1, 1, -1, -1), "roll": (1, -1, 1, -1)}
WARP = np.array([1.0, -1.0, -1.0, 1.0])
#: Each corner's transfer functions of the quarter car: (full-car output, full-car input, quarter-car output, input).
CORNER_TFS = (("tire_deflection", "road_height"), ("tire_deflection", "lift_force"),
              ("chassis_accel", "road_height"))


def _pattern_response(fc, out, inp, pattern):
    return sum(w * fc.frequency_response(out, f"{c}_{inp}", FREQ) for c, w in zip(CORNERS, pattern, strict=True))


def _warp_response(car: QuarterCarParams, out: str, inp: str) -> np.ndarray:
    """A corner's response in the warp pattern: the wheel on a body that does not move (closed form)."""
    s = 2j * math.pi * FREQ
    wheel = 1.0 / (car.unsprung_mass * s**2 + car.damping * s + car.spring_stiffness + car.tire_stiffness)
    if out == "chassis_accel":
        return np.zeros_like(s)
    return wheel * car.tire_stiffness - 1.0 if inp == "road_height" else wheel


def _rel(a, b):
    return float(np.max(np.abs(a - b) / np.abs(b)))


# --------------------------------------------------------------------------------------------------------
# decoupling
def test_decoupled_body_modes_move_every_corner_like_the_quarter_car():
    """I_y = M_s a b, I_x = M_s (t/2)^2, f = 0.5, no bars: heave, pitch and roll corner patterns of the road
    or of the lift move each corner exactly like Table I's quarter car (3 patterns x 4 corners x 3 TFs)."""
    car = FullCarParams().decoupled()
    fc, qc = full_car(car), quarter_car(car.corner_quarter_car(0))
    assert car.corner_quarter_car(0) == QuarterCarParams()
    worst = 0.0
    for out, inp in CORNER_TFS:
        ref = qc.frequency_response(out, inp, FREQ)
        for pattern in PATTERNS.values():
            for i, c in enumerate(CORNERS):
                worst = max(worst, _rel(_pattern_response(fc, f"{c}_{out}", inp, pattern), pattern[i] * ref))
    assert worst < 1e-9, worst


def test_decoupled_single_corner_is_three_quarters_quarter_car_and_a_quarter_warp():
    """A rigid body has 3 degrees of freedom for 4 corners: a single corner's input is 1/4 of each of the
    heave, pitch, roll and warp patterns, so its own response is (3 H_qc + H_warp) / 4 and every other
    corner's is +-(H_warp - H_qc) / 4, with H_warp the wheel on a motionless body (closed form; 0 for the
    body's acceleration)."""
    car = FullCarParams().decoupled()
    fc, qc = full_car(car), quarter_car(car.corner_quarter_car(0))
    worst = 0.0
    for out, inp in CORNER_TFS:
        h_qc, h_w = qc.frequency_response(out, inp, FREQ), _warp_response(car.corner, out, inp)
        for j, cj in enumerate(CORNERS):  # the excited corner
            for i, ci in enumerate(CORNERS):
                # e_j = 1/4 sum_P P_j P over the orthogonal patterns (heave, pitch, roll, warp)
                body = sum(p[i] * p[j] for p in PATTERNS.values())
                expected = 0.25 * (body * h_qc + WARP[i] * WARP[j] * h_w)
                got = fc.frequency_response(f"{ci}_{out}", f"{cj}_{inp}", FREQ)
                worst = max(worst, float(np.max(np.abs(got - expected))) / float(np.max(np.abs(h_qc))))
    assert worst < 1e-9, worst


# --------------------------------------------------------------------------------------------------------
# closed forms of the coupled default car
def _two_dof(sprung: float, car: QuarterCarParams) -> tuple[float, float]:
    """Undamped frequencies [Hz] of a quarter car of sprung mass ``sprung`` (tyre compliant)."""
    k, kt, m = car.spring_stiffness, car.tire_stiffness, car.unsprung_mass
    p = k / sprung + (k + kt) / m
    disc = math.sqrt(p * p - 4.0 * k * kt / (sprung * m))
    return math.sqrt(0.5 * (p - disc)) / (2 * math.pi), math.sqrt(0.5 * (p + disc)) / (2 * math.pi)


def test_default_car_natural_frequencies_against_closed_forms():
    """Default (coupled: I_y / (M_s a b) = 1.10, I_x / (M_s (t/2)^2) = 0.67) car, undamped, tyres compliant:
    with f = 0.5 each body mode and its wheel pattern is a 2-DOF quarter car of sprung mass M_s / 4 (heave),
    I_y / (4 a^2) (pitch), I_x / t^2 (roll); the warp pattern is the wheel alone, sqrt((k + k_t) / m)."""
    car = FullCarParams()
    assert car.pitch_dynamic_index == pytest.approx(2300.0 / (1240.0 * 1.3 * 1.3))
    M, K, _ = mass_stiffness_damping(car)
    got = np.sort(np.sqrt(scipy.linalg.eigh(K, M, eigvals_only=True)) / (2 * math.pi))
    qc = car.corner
    heave, pitch = _two_dof(car.sprung_mass / 4, qc), _two_dof(car.pitch_inertia / (4 * car.a**2), qc)
    roll = _two_dof(car.roll_inertia / car.track_front**2, qc)
    warp = math.sqrt((qc.spring_stiffness + qc.tire_stiffness) / qc.unsprung_mass) / (2 * math.pi)
    expected = np.sort([*heave, *pitch, *roll, warp])
    assert np.max(np.abs(got / expected - 1)) < 1e-12
    # the body modes (low three) are distinct: the default car is coupled (not three equal quarter cars)
    assert got[0] < got[1] < got[2] and got[2] / got[0] > 1.2


def test_anti_roll_bars_add_their_roll_stiffness():
    """Body roll with the wheels held: moment = (k t^2 + K_f) + (k t^2 + K_r) per rad (springs and bars)."""
    car = FullCarParams(front_roll_stiffness=2.0e4, rear_roll_stiffness=1.0e4)
    _, K, _ = mass_stiffness_damping(car)
    t, k = car.track_front, car.corner.spring_stiffness
    assert K[2, 2] == pytest.approx(2 * (k * t * t / 2) + 3.0e4, rel=1e-14)
    assert K[0, 2] == pytest.approx(0.0, abs=1e-9) and K[1, 2] == pytest.approx(0.0, abs=1e-9)
