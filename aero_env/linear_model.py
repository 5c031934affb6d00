"""Linear models with named signals, derived from the same parameters the simulator integrates.

One model source: the quarter car of eq. (1), the servo A(s), the unsteady-lift lag of
eq. (5) and the road of eq. (6) are written here once, as continuous state-space blocks
with named states, inputs and outputs.  The simulator (:mod:`aero_env.dynamics`)
discretises exactly the plant assembled here; the baselines design on it; the paper's
transfer functions (eqs. 2-3) are derived from it.

Sign convention: tyre deflection ``z_def = z_t - z_r`` (Sec. II-D).  With it the printed
G1 has the right sign and the printed H1OL the opposite one (``docs/model_notes.md`` §1.3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

from aero_env.airfoil import dynamic_pressure_area
from aero_env.params import AirfoilParams, QuarterCarParams, ServoParams


@dataclass(frozen=True)
class NamedStateSpace:
    """Continuous LTI system dx/dt = A x + B u, y = C x + D u with signal names.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        State-space matrices (SI units of the named signals).
    states, inputs, outputs : tuple of str
        Names of the state, input and output entries.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    def input_index(self, name: str) -> int:
        return _index(self.inputs, name, "input")

    def output_index(self, name: str) -> int:
        return _index(self.outputs, name, "output")

    def state_index(self, name: str) -> int:
        return _index(self.states, name, "state")

    def subsystem(self, inputs: list[str] | tuple[str, ...], outputs: list[str] | tuple[str, ...]) -> NamedStateSpace:
        """The same states with a subset of inputs and outputs (by name)."""
        iu = [self.input_index(n) for n in inputs]
        iy = [self.output_index(n) for n in outputs]
        return NamedStateSpace(
            self.A, self.B[:, iu], self.C[iy, :], self.D[np.ix_(iy, iu)],
            self.states, tuple(inputs), tuple(outputs),
        )

    def to_control(self):
        """The system as a named ``control.StateSpace`` (python-control)."""
        import control

        return control.ss(
            self.A, self.B, self.C, self.D,
            states=list(self.states), inputs=list(self.inputs), outputs=list(self.outputs),
        )

    def frequency_response(self, output: str, input: str, freq_hz: np.ndarray) -> np.ndarray:
        """Complex frequency response from ``input`` to ``output`` at ``freq_hz`` [Hz]."""
        i, o = self.input_index(input), self.output_index(output)
        s = 2j * math.pi * np.asarray(freq_hz, dtype=float)
        n = self.A.shape[0]
        eye = np.eye(n)
        out = np.empty(s.shape, dtype=complex)
        for k, sk in enumerate(s.ravel()):
            out.flat[k] = self.C[o] @ np.linalg.solve(sk * eye - self.A, self.B[:, i]) + self.D[o, i]
        return out


def _index(names: tuple[str, ...], name: str, kind: str) -> int:
    try:
        return names.index(name)
    except ValueError:
        raise KeyError(f"unknown {kind} {name!r}; known: {list(names)}") from None


QUARTER_CAR_STATES = ("z", "z_dot", "z_t", "z_t_dot")
QUARTER_CAR_OUTPUTS = (
    "tire_deflection", "chassis_accel", "suspension_deflection", "suspension_velocity",
    "wheel_accel", "chassis_velocity", "wheel_velocity", "chassis_position", "wheel_position",
)


def quarter_car(car: QuarterCarParams) -> NamedStateSpace:
    """Quarter car of eq. (1) (with the tyre-force typo corrected).

    States [z, z_dot, z_t, z_t_dot] (m, m/s; deviations from static equilibrium); inputs
    ``road_height`` z_r [m] and ``lift_force`` F [N] (acting on the unsprung mass);
    outputs ``tire_deflection`` z_t - z_r [m], ``chassis_accel`` [m/s^2],
    ``suspension_deflection`` z - z_t [m], ``suspension_velocity`` [m/s],
    ``wheel_accel`` [m/s^2], ``chassis_velocity``, ``wheel_velocity`` [m/s],
    ``chassis_position``, ``wheel_position`` [m].
    """
    M, m, c, k, kt = car.sprung_mass, car.unsprung_mass, car.damping, car.spring_stiffness, car.tire_stiffness
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-k / M, -c / M, k / M, c / M],
        [0.0, 0.0, 0.0, 1.0],
        [k / m, c / m, -(k + kt) / m, -c / m],
    ])
    B = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [kt / m, 1.0 / m]])
    C = np.array([
        [0.0, 0.0, 1.0, 0.0],
        A[1],
        [1.0, 0.0, -1.0, 0.0],
        [0.0, 1.0, 0.0, -1.0],
        A[3],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ])
    D = np.zeros((C.shape[0], 2))
    D[0, 0] = -1.0
    D[4] = B[3]
    return NamedStateSpace(A, B, C, D, QUARTER_CAR_STATES, ("road_height", "lift_force"), QUARTER_CAR_OUTPUTS)


AERO_STATES = ("alpha", "alpha_rate", "wagner_x1", "wagner_x2")
AERO_OUTPUTS = ("alpha_eff", "alpha", "alpha_rate", "alpha_accel")


def aero_chain(airfoil: AirfoilParams, servo: ServoParams, speed_mps: float) -> NamedStateSpace:
    """Servo A(s) followed by the unsteady-lift lag, from angle command to effective angle.

    States [alpha, alpha_rate, x1, x2]: the applied angle [rad] and its rate [rad/s] of the
    2nd-order servo wn^2 / (s^2 + 2 zeta wn s + wn^2), and the two lag states of eq. (5)
    [rad s].  Input ``alpha_command`` [rad].  Output ``alpha_eff`` [rad] is the effective
    angle whose static lift map gives C_L:

    - ``"jones"``: a_eff = (1 - A1 - A2) alpha + (2V/c)(A1 b1 x1 + A2 b2 x2) (DC gain 1,
      high-frequency gain 1 - A1 - A2 = 0.5), the standard Jones approximation;
    - ``"paper_eq5"``: a_eff = (2V/c)(A1 b1 x1 + A2 b2 x2) as printed (DC gain A1 + A2);
    - ``"quasi_steady"``: a_eff = alpha.

    Also outputs ``alpha``, ``alpha_rate`` and ``alpha_accel`` [rad/s^2] (for the power).
    """
    wn, zeta = servo.natural_frequency, servo.damping
    g = 2.0 * speed_mps / airfoil.chord
    a1, a2, b1, b2 = airfoil.jones_a1, airfoil.jones_a2, airfoil.jones_b1, airfoil.jones_b2
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-wn * wn, -2.0 * zeta * wn, 0.0, 0.0],
        [1.0, 0.0, -g * b1, 0.0],
        [1.0, 0.0, 0.0, -g * b2],
    ])
    B = np.array([[0.0], [wn * wn], [0.0], [0.0]])
    if airfoil.unsteady_model == "jones":
        c_eff = [1.0 - a1 - a2, 0.0, g * a1 * b1, g * a2 * b2]
    elif airfoil.unsteady_model == "paper_eq5":
        c_eff = [0.0, 0.0, g * a1 * b1, g * a2 * b2]
    else:
        c_eff = [1.0, 0.0, 0.0, 0.0]
    C = np.array([c_eff, [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], A[1]])
    D = np.array([[0.0], [0.0], [0.0], [wn * wn]])
    return NamedStateSpace(A, B, C, D, AERO_STATES, ("alpha_command",), AERO_OUTPUTS)


def band_weight_filter(
    corner_rad_s: float, band_hz: float = 20.0, order: int = 4
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State space (A, B, C) of y = (s + a) B(s) u with B an analog Butterworth low-pass.

    Weighting a signal by (s + a) is dividing it by the eq. (6) road-shaping filter
    1 / (s + a), a = alpha_r V; B(s) (``order``, cut-off ``band_hz``) approximates the
    paper's 0-20 Hz integration band.  For order >= 2, C B = 0, so s B(s) u = C A x and
    y = C (A + a I) x with no direct term.
    """
    if order < 2:
        raise ValueError(f"band filter order must be >= 2, got {order!r}")
    wc = 2.0 * math.pi * band_hz
    z, p, k = scipy.signal.butter(order, wc, btype="low", analog=True, output="zpk")
    A, B, C, D = scipy.signal.zpk2ss(z, p, k)
    A, B, C = np.real(A), np.real(B), np.real(C)
    assert np.allclose(D, 0.0) and abs(float((C @ B).item())) < 1e-9 * np.abs(C).max() * np.abs(B).max()
    Cw = C @ (A + corner_rad_s * np.eye(A.shape[0]))
    return A, B.reshape(-1), Cw.reshape(-1)


def linear_plant(
    car: QuarterCarParams,
    airfoil: AirfoilParams,
    servo: ServoParams,
    speed_mps: float,
    alpha_r: float | None = 0.15,
) -> NamedStateSpace:
    """Quarter car + servo + unsteady lift (+ eq. 6 road), linearised at alpha = 0.

    States: the quarter car's, ``road_height`` (if ``alpha_r`` is given) and the aero chain's.
    Inputs: ``alpha_command`` [rad], ``road_noise`` [m/s] (the white noise u of eq. 6,
    intensity 2 alpha_r V sigma^2, when the road is a state) or ``road_height`` [m] (when
    ``alpha_r`` is None), and ``lift_force`` [N] (an extra force on the wheel).
    Outputs: the quarter car's outputs, plus ``road_height``, ``alpha``, ``alpha_eff``,
    ``lift_coefficient`` (C_La alpha_eff) and ``lift``.
    """
    qc = quarter_car(car)
    ae = aero_chain(airfoil, servo, speed_mps)
    kv = dynamic_pressure_area(airfoil, speed_mps)
    cla = airfoil.lift_slope
    road_state = alpha_r is not None
    nq, na = 4, 4
    nr = 1 if road_state else 0
    n = nq + nr + na
    iq, ir, ia = slice(0, nq), slice(nq, nq + nr), slice(nq + nr, n)
    A = np.zeros((n, n))
    A[iq, iq] = qc.A
    A[ia, ia] = ae.A
    ceff = ae.C[ae.output_index("alpha_eff")]
    # lift on the wheel: F = k_v C_La alpha_eff
    A[iq, ia] += np.outer(qc.B[:, 1], kv * cla * ceff)
    inputs = ["alpha_command", "road_noise" if road_state else "road_height", "lift_force"]
    B = np.zeros((n, 3))
    B[ia, 0] = ae.B[:, 0]
    B[iq, 2] = qc.B[:, 1]
    if road_state:
        a_t = alpha_r * speed_mps
        A[ir, ir] = -a_t
        A[iq, ir] = qc.B[:, [0]]
        B[ir, 1] = 1.0
    else:
        B[iq, 1] = qc.B[:, 0]
    # outputs
    ny_q = qc.C.shape[0]
    C_rows, D_rows = [], []
    for j in range(ny_q):
        row = np.zeros(n)
        drow = np.zeros(3)
        row[iq] = qc.C[j]
        # lift enters the outputs with a direct term on lift_force (wheel_accel)
        row[ia] += qc.D[j, 1] * kv * cla * ceff
        drow[2] = qc.D[j, 1]
        if road_state:
            row[ir] = qc.D[j, 0]
        else:
            drow[1] = qc.D[j, 0]
        C_rows.append(row)
        D_rows.append(drow)
    extra = []
    row = np.zeros(n)
    drow = np.zeros(3)
    if road_state:
        row[ir] = 1.0
    else:
        drow[1] = 1.0
    extra.append(("road_height", row, drow))
    for name in ("alpha", "alpha_eff"):
        row = np.zeros(n)
        row[ia] = ae.C[ae.output_index(name)]
        extra.append((name, row, np.zeros(3)))
    row = np.zeros(n)
    row[ia] = cla * ceff
    extra.append(("lift_coefficient", row, np.zeros(3)))
    extra.append(("lift", kv * row, np.zeros(3)))
    for _, r, d in extra:
        C_rows.append(r)
        D_rows.append(d)
    outputs = QUARTER_CAR_OUTPUTS + tuple(e[0] for e in extra)
    states = QUARTER_CAR_STATES + (("road_height",) if road_state else ()) + AERO_STATES
    return NamedStateSpace(A, B, np.array(C_rows), np.array(D_rows), states, tuple(inputs), outputs)


def paper_transfer_functions(car: QuarterCarParams, airfoil: AirfoilParams, speed_mps: float) -> dict[str, object]:
    """G1, G2, H1OL, H2OL of eqs. (2)-(3) as python-control transfer functions.

    G1 = z_def / C_lift and G2 = z_ddot / C_lift (C_lift scaled by k_v = 1/2 rho V^2 S);
    H1OL = z_def / z_r (our sign: z_def = z_t - z_r, so this is minus the printed one);
    H2OL = z_ddot / z_r_ddot.  Compare with the paper using rho = 1.2 (``docs/model_notes.md`` §1.2).
    """
    import control

    qc = quarter_car(car).to_control()
    kv = dynamic_pressure_area(airfoil, speed_mps)
    s = control.tf("s")
    td = control.ss2tf(qc[0, 1]) * kv
    ta = control.ss2tf(qc[1, 1]) * kv
    h1 = control.ss2tf(qc[0, 0])
    h2 = control.minreal(control.ss2tf(qc[1, 0]) / s**2, verbose=False)
    return {"G1": td, "G2": ta, "H1OL": h1, "H2OL": h2}


def printed_paper_transfer_functions() -> dict[str, object]:
    """The transfer functions exactly as printed in eqs. (2)-(3) of the paper."""
    import control

    s = control.tf("s")
    den = (s**2 + 6.46 * s + 90.58) * (s**2 + 64.1 * s + 5342)
    return {
        "G1": 4.63 * (s**2 + 8.06 * s + 96.77) / den,
        "G2": 37.34 * s**2 * (s + 12) / den,
        "H1OL": s**2 * (s + 55.23) * (s + 15.33) / den,
        "H2OL": 40322.58 * (s + 12) / den,
    }
