"""H-infinity controllers of Sec. III (Corno et al.): feedback on the tyre deflection only.

Loop (Fig. 5): the controller R(s) reads the tyre deflection z_def = z_t - z_r and commands
the airfoil angle, ``alpha_command = -R(s) z_def``.  The plant seen by R is

    P(s) = G1(s) A(s),   A(s) = alpha_command -> lift coefficient
                          (10 Hz servo, Jones unsteady lag, static slope C_La),

taken from the package's own linear model (:func:`aero_env.linear_model.linear_plant`, the
model the simulator integrates), so S = 1 / (1 + G1 R A) is eq. (12).  Synthesis: the
mixed-sensitivity problem

    || [ W1 S ; W2 R S ] ||_inf < gamma

with python-control's ``augw`` (the plant ``mixsyn`` would build) and slycot's ``sb10fd``
(central controller at a given gamma) inside a gamma bisection (:func:`_gamma_iteration`):
``mixsyn``/``hinfsyn`` use ``sb10ad``, whose own gamma search mis-reports gamma on this plant.

Three designs (``DESIGNS``):

``hinf-paper``
    The most faithful non-degenerate reading of eqs. (13)-(14).  As printed, ||W_s S|| <= 1 is
    met by R = 0 (|W_s| ~ 1 with a dip to 0.86 near 7 Hz, ``docs/model_notes.md`` §5), so the
    weight is read as the bound |S| <= |W_s|, i.e. W1 = 1 / W_s.  1/W_s has a pole at s = 0
    (from the zero of W_s); the synthesis needs stable weights, so it is moved to
    s = -``integrator_eps`` (1e-6 rad/s; below 1e-4 rad/s only, irrelevant in the 0-20 Hz band).
    The paper has no effort weight; the problem is only regular with one, so W2 is a tiny
    constant (``W2 = 1e-4`` in units of 1 mm tyre deflection per full-scale angle): effectively
    free control effort.  Its gain rises without bound above 20 Hz and the angle saturates
    almost all the time.
``hinf-wheelhop``
    The paper's stated intent (attenuation at the wheel-hop resonance, Fig. 6): W1 a
    second-order band-pass on S centred at the wheel hop (12.5 Hz); W2 an effort weight on R S
    boosted 100x below 9 Hz (keeps the waterbed off the body mode, i.e. comfort), flat in the
    actuator band and rising 40 dB/decade above 100 Hz, so that R rolls off and the angle is
    not saturated most of the time.  Weights tuned for the best time-domain J_RH at the
    nominal condition under saturation with J_C no worse than +1 point (``docs/baselines.md``).

``hinf-comfort``
    ``hinf-wheelhop``'s weights plus a third row W3 T_c, T_c = H2CL / H2OL = 1 - G3 R S (the chassis
    acceleration of the closed loop over the open loop's, :func:`comfort_ratio`), in a generalised plant
    built here (:func:`comfort_augmented_plant`; ``augw`` has no such row).  W3 = comfort_gain H2OL HP
    (:func:`_w3_accel`): a ceiling on |H2CL| above hp_hz = 3 Hz; comfort_gain is the point of the
    trade-off curve of ``baselines/comfort_tradeoff.py`` with comfort >= 0 at every condition of the
    paper's grid and the best road holding (``docs/baselines.md``).

Units inside the synthesis: measurement in ``Z_UNIT`` (1 mm) and command in units of the
stall angle (full-scale action), so the weights are dimensionless; the stored controller is
in SI (rad per m).

The stored continuous controllers (``baselines/data/hinf_<name>.npz``) are what the policy
runs, so running needs no slycot; ``aero-bench synthesize`` recomputes them and a test checks
the stored matrices against a fresh synthesis.  The policy discretises the stored
continuous controller with Tustin (bilinear, no prewarping) at ``control_hz`` (default
200 Hz, the environment's default) and refuses an environment at another rate
(:meth:`HinfPolicy.check_config`); ``make_policy(name, control_hz=f)`` re-discretises the
same continuous controller for rate f.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import scipy.signal

from aero_env.linear_model import linear_plant, paper_transfer_functions
from aero_env.params import AirfoilParams, QuarterCarParams, ServoParams, TaskParams
from aero_env.policy import PerCorner
from baselines.policies import ClassicalPolicy

DATA_DIR = Path(__file__).resolve().parent / "data"
Z_UNIT = 1e-3  # m: synthesis unit of the tyre deflection
INTEGRATOR_EPS = 1e-6  # rad/s: where the pole of 1/W_s at s = 0 is moved


# ---------------------------------------------------------------------------------------
# the design model


@dataclass(frozen=True)
class DesignCondition:
    """Condition the linear design model is taken at (the benchmark's nominal condition)."""

    car: QuarterCarParams = field(default_factory=QuarterCarParams)
    airfoil: AirfoilParams = field(default_factory=AirfoilParams)
    servo: ServoParams = field(default_factory=ServoParams)
    speed_kmh: float = 200.0

    @property
    def speed_mps(self) -> float:
        return self.speed_kmh / 3.6


def plant_ss(cond: DesignCondition | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of P = G1 A: alpha_command [rad] -> tyre deflection [m] (8 states)."""
    cond = cond or DesignCondition()
    lp = linear_plant(cond.car, cond.airfoil, cond.servo, cond.speed_mps, alpha_r=None)
    sub = lp.subsystem(["alpha_command"], ["tire_deflection"])
    return sub.A, sub.B, sub.C, sub.D


def actuator_tf(cond: DesignCondition | None = None):
    """A(s) (python-control): alpha_command [rad] -> lift coefficient C_La alpha_eff [-]."""
    import control

    cond = cond or DesignCondition()
    lp = linear_plant(cond.car, cond.airfoil, cond.servo, cond.speed_mps, alpha_r=None)
    sub = lp.subsystem(["alpha_command"], ["lift_coefficient"])
    return control.minreal(control.ss2tf(control.ss(sub.A, sub.B, sub.C, sub.D)), verbose=False)


def paper_weight_ws():
    """W_s(s) of eq. (14) as printed (python-control transfer function)."""
    import control

    s = control.tf("s")
    w1, w12, w21, w2 = (2.0 * math.pi * f for f in (5.0, 6.2, 8.06, 10.0))
    return s * (s + w12) ** 3 * (s + w21) ** 3 / ((s + w1) ** 3 * (s + w2) ** 3 * (s + 1e-4))


# ---------------------------------------------------------------------------------------
# weights


@dataclass(frozen=True)
class HinfDesign:
    """One mixed-sensitivity design: its weights (functions of the parameters) and notes."""

    name: str
    description: str
    params: dict[str, float]
    w1: Callable[[dict[str, float]], Any]
    w2: Callable[[dict[str, float]], Any]
    w1_text: str
    w2_text: str
    #: optional comfort weight W3 on T_c = H2CL / H2OL (:func:`comfort_ratio`); None: mixed sensitivity only
    w3: Callable[[dict[str, float]], Any] | None = None
    w3_text: str = ""
    #: the stored controller is the central one at gamma_margin x the smallest admissible gamma
    gamma_margin: float = 1.02


def _w1_paper(p: dict[str, float]):
    import control

    s = control.tf("s")
    w1, w12, w21, w2 = (2.0 * math.pi * f for f in (5.0, 6.2, 8.06, 10.0))
    eps = p["integrator_eps"]
    # 1 / W_s with the pole at s = 0 moved to s = -eps
    return (s + 1e-4) * (s + w1) ** 3 * (s + w2) ** 3 / ((s + eps) * (s + w12) ** 3 * (s + w21) ** 3)


def _w2_const(p: dict[str, float]):
    import control

    return control.tf([p["effort_gain"]], [1.0])


def _w1_bandpass(p: dict[str, float]):
    """peak / (1 + Q^2 (w/w0 - w0/w)^2)^(1/2): 2nd-order band-pass of gain ``peak`` at f0."""
    import control

    s = control.tf("s")
    w0 = 2.0 * math.pi * p["center_hz"]
    zeta = p["zeta"]
    return p["peak"] * (2.0 * zeta * w0 * s) / (s**2 + 2.0 * zeta * w0 * s + w0**2)


def _w2_shelf(p: dict[str, float]):
    """k (s^2/wa^2 + sqrt2 s/wa + 1) / (s^2/wb^2 + sqrt2 s/wb + 1): flat k, +40 dB/dec, flat k (wb/wa)^2."""
    import control

    s = control.tf("s")
    wa = 2.0 * math.pi * p["rolloff_hz"]
    wb = wa * 10.0 ** (p["rise_decades"] / 2.0)
    num = s**2 / wa**2 + math.sqrt(2.0) * s / wa + 1.0
    den = s**2 / wb**2 + math.sqrt(2.0) * s / wb + 1.0
    return p["effort_gain"] * num / den


def _w2_wheelhop(p: dict[str, float]):
    """Effort weight of ``hinf-wheelhop``: the shelf times a low-frequency boost.

    (s + wl) / (s + wl / low_boost), wl = 2 pi low_hz: ``low_boost`` times heavier below
    ``low_hz`` (keeps R S small near the body mode, ~1.5 Hz, so comfort is not traded for
    road holding), 1 above; then flat ``effort_gain`` through the actuator band and +40 dB/dec
    from ``rolloff_hz`` for ``rise_decades`` decades (R rolls off there).
    """
    import control

    s = control.tf("s")
    wl = 2.0 * math.pi * p["low_hz"]
    return _w2_shelf(p) * (s + wl) / (s + wl / p["low_boost"])


def _w3_flat(p: dict[str, float]):
    """Flat comfort weight on T_c = H2CL / H2OL over the whole 0-20 Hz band (the trade-off's "flat" family).

    comfort_gain (lift s + wa)/(s + wa) (step s + wb)/(s + wb) B6(s), wa = 2 pi lift_hz, wb = 2 pi step_hz,
    B6 the 6th-order Butterworth low-pass at ``comfort_band_hz``: ``comfort_gain`` at s = 0 (where
    T_c = 1 for every controller), ``lift`` times more from ``lift_hz`` up, ``step`` times more again
    from ``step_hz``, rolled off steeply above the 0-20 Hz comfort band (Fig. 7's |H2CL| <= |H2OL| read
    literally).  |T_c| > 1 must go somewhere (a 1/w^2-weighted Bode integral, ``docs/baselines.md``), and
    only above 20 Hz is it free; paying there needs commands above the 10 Hz servo, which saturate.
    """
    import control
    import scipy.signal

    s = control.tf("s")
    wa = 2.0 * math.pi * p["lift_hz"]
    wb = 2.0 * math.pi * p["step_hz"]
    num, den = scipy.signal.butter(6, 2.0 * math.pi * p["comfort_band_hz"], analog=True)
    band = control.tf(num, den)
    return p["comfort_gain"] * (p["lift"] * s + wa) / (s + wa) * (p["step"] * s + wb) / (s + wb) * band


def _w3_accel(p: dict[str, float]):
    """Comfort weight of ``hinf-comfort``: the passive chassis-acceleration response above a corner.

    comfort_gain H2OL(s) s^2 / (s^2 + sqrt2 wh s + wh^2), wh = 2 pi hp_hz, H2OL of eq. (3) at the design
    condition.  On T_c = H2CL / H2OL this weights the closed loop's own chassis acceleration,
    |W3 T_c| = comfort_gain |HP| |H2CL|, so ||W3 T_c|| <= gamma is the bound
    |H2CL(j w)| <= gamma / (comfort_gain |HP(j w)|): a ceiling on the chassis-acceleration transmissibility,
    loose below ``hp_hz`` (the body mode, where no airfoil command at this authority moves |T_c| much and the
    1/w^2 Bode integral bites hardest) and flat above it, where J_C's integrand |H2|^2 is what the
    airfoil can change.  H2OL ~ 1/s^3 above the wheel hop, so the weight is band-limited by the physics.
    """
    import control

    s = control.tf("s")
    cond = DesignCondition()
    h2 = paper_transfer_functions(cond.car, cond.airfoil, cond.speed_mps)["H2OL"]
    wh = 2.0 * math.pi * p["hp_hz"]
    return p["comfort_gain"] * h2 * s**2 / (s**2 + math.sqrt(2.0) * wh * s + wh**2)


#: the weights' parameters of ``hinf-wheelhop`` (``hinf-comfort`` and the trade-off families start from them)
WHEELHOP_PARAMS: dict[str, float] = {"peak": 1.0, "center_hz": 12.5, "zeta": 0.6, "effort_gain": 0.4, "low_hz": 9.0,
                                     "low_boost": 100.0, "rolloff_hz": 100.0, "rise_decades": 1.0}
#: ``hinf-comfort``'s comfort gain: the point of the trade-off curve picked by ``baselines.comfort_tradeoff``
COMFORT_GAIN = 1.8

DESIGNS: dict[str, HinfDesign] = {
    "hinf-paper": HinfDesign(
        name="hinf-paper",
        description="W1 = 1/W_s of eq. (14) (|S| <= |W_s|), W2 = small constant (regularisation)",
        params={"integrator_eps": INTEGRATOR_EPS, "effort_gain": 1e-4},
        w1=_w1_paper,
        w2=_w2_const,
        w1_text="1/W_s(s), W_s of eq. (14) (w1, w12, w21, w2 = 2 pi [5, 6.2, 8.06, 10] rad/s), "
                "pole at 0 moved to -1e-6 rad/s",
        w2_text="constant 1e-4 (1 mm z_def per full-scale angle)",
    ),
    "hinf-wheelhop": HinfDesign(
        name="hinf-wheelhop",
        description="W1 band-pass on S at the wheel hop; W2 effort weight: boosted below the body-mode band, "
                    "flat in the actuator band, rising above it",
        params=dict(WHEELHOP_PARAMS),
        w1=_w1_bandpass,
        w2=_w2_wheelhop,
        w1_text="peak 2 zeta w0 s / (s^2 + 2 zeta w0 s + w0^2), w0 = 2 pi center_hz",
        w2_text="effort_gain (s + wl)/(s + wl/low_boost) (s^2/wa^2 + sqrt2 s/wa + 1)/(s^2/wb^2 + sqrt2 s/wb + 1), "
                "wl = 2 pi low_hz, wa = 2 pi rolloff_hz, wb = wa 10^(rise_decades/2)",
    ),
    "hinf-comfort": HinfDesign(
        name="hinf-comfort",
        description="hinf-wheelhop's two weights plus a comfort weight W3 = comfort_gain H2OL HP on "
                    "T_c = H2CL / H2OL (a ceiling on |H2CL| above hp_hz); comfort_gain chosen on the "
                    "trade-off curve (baselines/comfort_tradeoff.py)",
        params={**WHEELHOP_PARAMS, "comfort_gain": COMFORT_GAIN, "hp_hz": 3.0},
        w1=_w1_bandpass,
        w2=_w2_wheelhop,
        w3=_w3_accel,
        w1_text="as hinf-wheelhop",
        w2_text="as hinf-wheelhop",
        w3_text="comfort_gain H2OL(s) s^2 / (s^2 + sqrt2 wh s + wh^2), wh = 2 pi hp_hz, H2OL of eq. (3)",
    ),
}


#: The full car's comfort gain (``hinf-comfort`` on ``AeroFullCar-v0``): the quarter car's 1.8 loses comfort at the
#: front-left corner there (the body couples the corners); 1.95, the smallest of the gains tried
#: (1.8, 1.85, 1.9, 1.95, 2.0, 2.2, 2.5, 3, 4) with FL comfort >= 0 at all seven full-car grid conditions
#: (suite v3's roads, ``docs/references.md``), so the best road holding of them.
COMFORT_GAIN_FULL_CAR = 1.95

DESIGNS["hinf-comfort-fullcar"] = replace(
    DESIGNS["hinf-comfort"], name="hinf-comfort-fullcar",
    description="hinf-comfort's weights with the full car's comfort gain (FL comfort >= 0 at every full-car grid "
                "condition); runs at every corner of AeroFullCar-v0",
    params={**DESIGNS["hinf-comfort"].params, "comfort_gain": COMFORT_GAIN_FULL_CAR})


def known_designs() -> list[str]:
    return sorted(DESIGNS)


# ---------------------------------------------------------------------------------------
# synthesis


def _scaled_plant(cond: DesignCondition):
    import control

    A, B, C, D = plant_ss(cond)
    a_max = cond.airfoil.stall_angle
    return control.ss(A, B * a_max, C / Z_UNIT, D * a_max / Z_UNIT)


def comfort_plant_ss(cond: DesignCondition | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) of G3: alpha_command [rad] -> z_def - F_lift / k_t [m] (the states of :func:`plant_ss`).

    The chassis only feels the wheel, and the wheel feels the sum of the tyre force -k_t z_def and the
    lift F, so the closed loop's chassis acceleration over the open loop's (eq. 16 over H2OL) is

        T_c = H2CL / H2OL = 1 - G3 R S,   G3 = (k_v / k_t) A(s) H1OL(s)

    (k_v = 1/2 rho V^2 S_a): the transfer from the command to the tyre deflection the same wheel force
    would cause if it came from the road.  :func:`comfort_ratio` evaluates T_c.
    """
    cond = cond or DesignCondition()
    lp = linear_plant(cond.car, cond.airfoil, cond.servo, cond.speed_mps, alpha_r=None)
    sub = lp.subsystem(["alpha_command"], ["tire_deflection", "lift"])
    kt = cond.car.tire_stiffness
    C = sub.C[0:1] - sub.C[1:2] / kt
    D = sub.D[0:1] - sub.D[1:2] / kt
    return sub.A, sub.B, C, D


def comfort_augmented_plant(cond: DesignCondition, w1, w2, w3):
    """Generalised plant of || [W1 S; W2 R S; W3 T_c] ||_inf (python-control state space, synthesis units).

    Inputs [w, u], outputs [z1, z2, z3, y]: e = w - G u, y = e, z1 = W1 e, z2 = W2 u,
    z3 = W3 (w - G3 u); with u = R e this is z1 = W1 S w, z2 = W2 R S w, z3 = W3 (1 - G3 R S) w
    = W3 T_c w.  ``augw`` builds the first two rows the same way; it has no row for T_c.
    """
    import control

    A, B, C, D = plant_ss(cond)
    _, _, C3, D3 = comfort_plant_ss(cond)
    assert np.allclose(D, 0.0) and np.allclose(D3, 0.0)  # strictly proper (servo): no direct terms
    a_max = cond.airfoil.stall_angle
    B = B * a_max
    Cg, Cg3 = C / Z_UNIT, C3 / Z_UNIT
    w1, w2, w3 = (control.ss(w) for w in (w1, w2, w3))
    sizes = [A.shape[0], w1.nstates, w2.nstates, w3.nstates]
    edges = np.cumsum([0] + sizes)
    ig, i1, i2, i3 = (slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True))
    n = int(edges[-1])
    Ap, Bp, Cp, Dp = np.zeros((n, n)), np.zeros((n, 2)), np.zeros((4, n)), np.zeros((4, 2))
    Ap[ig, ig], Bp[ig, 1:2] = A, B
    Ap[i1, i1], Ap[i1, ig], Bp[i1, 0:1] = w1.A, -w1.B @ Cg, w1.B
    Ap[i2, i2], Bp[i2, 1:2] = w2.A, w2.B
    Ap[i3, i3], Ap[i3, ig], Bp[i3, 0:1] = w3.A, -w3.B @ Cg3, w3.B
    Cp[0, i1], Cp[0, ig], Dp[0, 0] = w1.C[0], -(w1.D @ Cg)[0], w1.D[0, 0]
    Cp[1, i2], Dp[1, 1] = w2.C[0], w2.D[0, 0]
    Cp[2, i3], Cp[2, ig], Dp[2, 0] = w3.C[0], -(w3.D @ Cg3)[0], w3.D[0, 0]
    Cp[3, ig], Dp[3, 0] = -Cg[0], 1.0
    return control.ss(Ap, Bp, Cp, Dp)


def design_of(name: str | HinfDesign) -> HinfDesign:
    """The registered design ``name`` (a :class:`HinfDesign` passes through: the trade-off's variants)."""
    if isinstance(name, HinfDesign):
        return name
    if name not in DESIGNS:
        raise KeyError(f"unknown H-infinity design {name!r}; known: {known_designs()}")
    return DESIGNS[name]


def synthesize(
    name: str | HinfDesign, params: dict[str, float] | None = None, cond: DesignCondition | None = None
) -> dict[str, Any]:
    """Synthesise design ``name`` (needs slycot); return the controller and its figures.

    Returns
    -------
    dict
        ``A, B, C, D``: the continuous controller R(s) in SI (input z_def [m], output
        alpha [rad]; the command is ``-R z_def``); ``gamma`` (achieved weighted norm),
        ``gamma_min`` (smallest admissible gamma of the bisection),
        ``norm_W1S``, ``norm_W2KS`` (``norm_W3Tc`` for a design with a comfort weight) and
        ``norm_stack`` (H-inf norms of the weighted closed loop, from a dense frequency grid),
        ``order``, ``params``, ``design``.
    """
    import control

    design = design_of(name)
    name = design.name
    p = dict(design.params)
    if params:
        unknown = sorted(set(params) - set(p))
        if unknown:
            raise KeyError(f"design {name!r} has no parameter(s) {unknown}; known: {sorted(p)}")
        p.update(params)
    cond = cond or DesignCondition()
    w1 = control.ss(design.w1(p))
    w2 = control.ss(design.w2(p))
    if design.w3 is None:
        P = control.augw(_scaled_plant(cond), w1, w2, None)
    else:
        P = comfort_augmented_plant(cond, w1, w2, design.w3(p))
    K, gamma, gamma_min = _gamma_iteration(P, margin=design.gamma_margin)
    a_max = cond.airfoil.stall_angle
    # back to SI: u [rad] = a_max * u_n, y_n = z_def / Z_UNIT
    Ak, Bk, Ck, Dk = (np.asarray(m, dtype=float) for m in (K.A, K.B, K.C, K.D))
    Bk = Bk / Z_UNIT
    Ck = Ck * a_max
    Dk = Dk * a_max / Z_UNIT
    res = {"A": Ak, "B": Bk, "C": Ck, "D": Dk, "gamma": gamma, "gamma_min": gamma_min,
           "order": Ak.shape[0], "params": p, "design": name}
    res.update(weighted_norms(design, res, p, cond))
    return res


GAMMA_RTOL = 1e-4  # relative width of the final bisection bracket
GAMMA_MARGIN = 1.02  # the stored controller is the central one at GAMMA_MARGIN * gamma_min


def _weighted_peak(cl, freq_hz: np.ndarray) -> float:
    r = np.abs(np.asarray(cl(2j * math.pi * freq_hz))).reshape(cl.noutputs, -1)
    return float(np.sqrt((r**2).sum(axis=0)).max())


def _gamma_iteration(P, nmeas: int = 1, ncon: int = 1, margin: float = GAMMA_MARGIN):
    """Bisection on gamma with slycot ``sb10fd`` (central suboptimal controller).

    ``mixsyn``/``hinfsyn`` call ``sb10ad``, whose own gamma iteration mis-reports gamma on
    these plants (its X-Riccati reciprocal condition is ~1e-14: the weakly controllable body
    mode): e.g. it returned gamma = 0.058 for a loop whose weighted norm is 2.0.  So a gamma
    is accepted only if ``sb10fd`` returns a controller, the closed loop (``P.lft(K)``) is
    stable and its weighted H-inf norm on a dense grid is <= gamma.  The stored controller is
    the one at ``margin`` (default ``GAMMA_MARGIN``) times the smallest accepted gamma
    (near-optimal central controllers are badly conditioned; ``hinf-comfort`` uses 1, the upper end
    of the final bracket, because its comfort bound has no slack to give).

    Returns (K, gamma, gamma_min) with gamma the achieved norm of the returned controller.
    """
    import control
    import slycot

    n, m, np_ = P.A.shape[0], P.B.shape[1], P.C.shape[0]
    f = _freq_grid()

    def attempt(g: float):
        try:
            Ak, Bk, Ck, Dk, _ = slycot.sb10fd(n, m, np_, ncon, nmeas, g, P.A, P.B, P.C, P.D)
        except Exception:  # noqa: BLE001 - slycot raises on an inadmissible gamma
            return None
        K = control.ss(Ak, Bk, Ck, Dk)
        cl = P.lft(K)
        if np.linalg.eigvals(cl.A).real.max() >= 0.0:
            return None
        norm = _weighted_peak(cl, f)
        if norm > g * (1.0 + 1e-6):
            return None
        return K, norm

    hi = 1.0
    while attempt(hi) is None:
        hi *= 2.0
        if hi > 1e8:
            raise RuntimeError("H-infinity synthesis found no admissible gamma below 1e8")
    lo = 0.0
    while hi - lo > GAMMA_RTOL * hi:
        mid = 0.5 * (lo + hi)
        if attempt(mid) is None:
            lo = mid
        else:
            hi = mid
    out = attempt(margin * hi)
    if out is None:
        out = attempt(hi)
    K, norm = out
    return K, norm, hi


def _freq_grid() -> np.ndarray:
    return np.logspace(-3, 3, 6000)  # Hz


def controller_response(K: dict[str, Any], freq_hz: np.ndarray) -> np.ndarray:
    """R(j 2 pi f) [rad/m] of the continuous controller."""
    s = 2j * math.pi * np.asarray(freq_hz, dtype=float)
    A, B, C, D = K["A"], K["B"], K["C"], K["D"]
    n = A.shape[0]
    out = np.empty(s.shape, dtype=complex)
    eye = np.eye(n)
    for i, si in enumerate(s):
        out[i] = (C @ np.linalg.solve(si * eye - A, B))[0, 0] + D[0, 0]
    return out


def _tf_response(sys, freq_hz: np.ndarray) -> np.ndarray:
    return np.asarray(sys(2j * math.pi * np.asarray(freq_hz))).reshape(-1)


def _ss_response(A, B, C, D, freq_hz: np.ndarray) -> np.ndarray:
    s = 2j * math.pi * np.asarray(freq_hz, dtype=float)
    eye = np.eye(A.shape[0])
    return np.array([(C @ np.linalg.solve(si * eye - A, B))[0, 0] + D[0, 0] for si in s])


def plant_response(freq_hz: np.ndarray, cond: DesignCondition | None = None) -> np.ndarray:
    """P(j 2 pi f) = G1 A [m/rad]."""
    return _ss_response(*plant_ss(cond), freq_hz)


def comfort_ratio(K: dict[str, Any], freq_hz: np.ndarray, cond: DesignCondition | None = None) -> np.ndarray:
    """T_c(j 2 pi f) = H2CL / H2OL = 1 - G3 R S of the continuous loop (:func:`comfort_plant_ss`)."""
    R = controller_response(K, freq_hz)
    S = 1.0 / (1.0 + plant_response(freq_hz, cond) * R)
    return 1.0 - _ss_response(*comfort_plant_ss(cond), freq_hz) * R * S


def weighted_norms(name: str | HinfDesign, K: dict[str, Any], params: dict[str, float] | None = None,
                   cond: DesignCondition | None = None) -> dict[str, float]:
    """||W1 S||_inf, ||W2 K S||_inf (||W3 T_c||_inf with a comfort weight) and the stacked norm
    (dense grid 1e-3..1e3 Hz)."""
    design = design_of(name)
    p = dict(design.params if params is None else params)
    cond = cond or DesignCondition()
    f = _freq_grid()
    P = plant_response(f, cond)
    R = controller_response(K, f)
    S = 1.0 / (1.0 + P * R)
    a_max = cond.airfoil.stall_angle
    KS_n = R * S * Z_UNIT / a_max  # normalised units of the synthesis
    w1 = _tf_response(design.w1(p), f)
    w2 = _tf_response(design.w2(p), f)
    a = np.abs(w1 * S)
    b = np.abs(w2 * KS_n)
    out = {"norm_W1S": float(a.max()), "norm_W2KS": float(b.max())}
    stack = a**2 + b**2
    if design.w3 is not None:
        c = np.abs(_tf_response(design.w3(p), f) * comfort_ratio(K, f, cond))
        out["norm_W3Tc"] = float(c.max())
        stack = stack + c**2
    out.update(norm_stack=float(np.sqrt(stack).max()), peak_S=float(np.abs(S).max()),
               peak_S_hz=float(f[np.abs(S).argmax()]))
    return out


def closed_loop_poles(K: dict[str, Any], cond: DesignCondition | None = None) -> np.ndarray:
    """Poles of the continuous loop P with alpha_command = -R z_def."""
    A, B, C, D = plant_ss(cond)
    Ak, Bk, Ck, Dk = K["A"], K["B"], K["C"], K["D"]
    assert np.allclose(D, 0.0)
    # u = -(Ck xk + Dk y), y = C x
    top = np.hstack([A - B @ Dk @ C, -B @ Ck])
    bot = np.hstack([Bk @ C, Ak])
    return np.linalg.eigvals(np.vstack([top, bot]))


# ---------------------------------------------------------------------------------------
# storage


_OPTIONAL_FIGURES = ("norm_W3Tc",)  # stored only for the designs that have them


def data_path(name: str) -> Path:
    return DATA_DIR / f"hinf_{name.replace('hinf-', '')}.npz"


def save_controller(res: dict[str, Any], path: str | os.PathLike | None = None) -> Path:
    path = Path(path) if path is not None else data_path(res["design"])
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = sorted(res["params"])
    tmp = path.with_suffix(".tmp.npz")
    extra = {k: res[k] for k in _OPTIONAL_FIGURES if k in res}
    np.savez(
        tmp, A=res["A"], B=res["B"], C=res["C"], D=res["D"], gamma=res["gamma"], gamma_min=res["gamma_min"],
        norm_W1S=res["norm_W1S"], norm_W2KS=res["norm_W2KS"], norm_stack=res["norm_stack"],
        peak_S=res["peak_S"], peak_S_hz=res["peak_S_hz"],
        param_names=np.array(keys), param_values=np.array([res["params"][k] for k in keys]),
        design=np.array(res["design"]), **extra,
    )
    os.replace(tmp, path)
    return path


def load_controller(name: str, path: str | os.PathLike | None = None) -> dict[str, Any]:
    """The stored continuous controller of design ``name`` (no slycot needed)."""
    if name not in DESIGNS:
        raise KeyError(f"unknown H-infinity design {name!r}; known: {known_designs()}")
    path = Path(path) if path is not None else data_path(name)
    if not path.exists():
        raise FileNotFoundError(f"{path} missing; run `aero-bench synthesize` (needs slycot)")
    with np.load(path) as z:
        res = {k: np.array(z[k]) for k in ("A", "B", "C", "D")}
        for k in ("gamma", "gamma_min", "norm_W1S", "norm_W2KS", "norm_stack", "peak_S", "peak_S_hz"):
            res[k] = float(z[k])
        for k in _OPTIONAL_FIGURES:
            if k in z.files:
                res[k] = float(z[k])
        res["params"] = {str(k): float(v) for k, v in zip(z["param_names"], z["param_values"], strict=True)}
        res["design"] = str(z["design"])
    res["order"] = res["A"].shape[0]
    return res


# ---------------------------------------------------------------------------------------
# discrete LTI policy


def discretize(K: dict[str, Any], control_hz: float, method: str = "bilinear"):
    """(Ad, Bd, Cd, Dd) of the controller at ``control_hz`` (scipy ``cont2discrete``)."""
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((K["A"], K["B"], K["C"], K["D"]), 1.0 / control_hz, method=method)
    return Ad, Bd, Cd, Dd


def _rate_mismatch(policy_name: str, designed: float, env_hz: float) -> ValueError:
    return ValueError(
        f"policy {policy_name!r} was discretised for control_hz={designed:g}, but the environment runs at "
        f"control_hz={env_hz:g}; build it for that rate with make_policy({policy_name!r}, control_hz={env_hz:g})"
    )


class DiscreteLTIPolicy(ClassicalPolicy):
    """alpha_command = -y_R with y_R the output of a discrete LTI system driven by z_def.

    Reads only sensors entry 0 (``tire_deflection``, multiplied back by its observation
    scale).  The controller state, shape (N, n), is the ``state`` of ``predict`` and is zeroed
    per car on ``episode_start``.  The command is the action ``-y_R / stall_angle``; the
    environment clips it to [-1, 1] (saturation; the controller has no anti-windup, as in
    the paper).
    """

    observation_set = "sensors"
    uses = ("tire_deflection",)
    rate_specific = True

    def __init__(self, Ad, Bd, Cd, Dd, control_hz: float, alpha_max: float | None = None,
                 name: str | None = None) -> None:
        from aero_env.observation import observation_scales

        self.Ad, self.Bd, self.Cd, self.Dd = (np.asarray(m, dtype=float) for m in (Ad, Bd, Cd, Dd))
        self.control_hz = float(control_hz)
        self.alpha_max = AirfoilParams().stall_angle if alpha_max is None else float(alpha_max)
        self.z_scale = float(observation_scales("sensors")[0])
        if name is not None:
            self.name = name
        self.order = self.Ad.shape[0]

    def check_config(self, config) -> None:
        """Refuse an environment whose control rate is not the one this controller was built for."""
        hz = float(config.task.control_hz)
        if abs(hz - self.control_hz) > 1e-9 * self.control_hz:
            raise _rate_mismatch(self.name, self.control_hz, hz)
        if config.observation.kind != self.observation_set:
            raise ValueError(f"policy {self.name!r} needs observation={self.observation_set!r}, "
                             f"the environment gives {config.observation.kind!r}")

    def linear_controller(self) -> dict[str, np.ndarray]:
        """The policy as a discrete LTI map from the simulator state to the command [rad]
        (:mod:`baselines.analysis`): measurement z_def = z_t - z_r, u = -(Cd xk + Dd z_def)."""
        from aero_env import dynamics as dyn

        Cm = np.zeros((1, dyn.N_STATES))
        Cm[0, 2], Cm[0, dyn.ROAD] = 1.0, -1.0
        return {"Ak": self.Ad, "Bk": self.Bd, "Ck": -self.Cd, "Dk": -self.Dd, "Cm": Cm}

    def _act(self, obs, state, episode_start):
        state = self._controller_state(state, obs.shape[0], self.order, episode_start)
        y = obs[:, 0:1] * self.z_scale  # tyre deflection [m]
        out = state @ self.Cd.T + y @ self.Dd.T  # R output [rad]
        new_state = state @ self.Ad.T + y @ self.Bd.T
        action = -out / self.alpha_max
        return action, new_state


class HinfPolicy(DiscreteLTIPolicy):
    """A stored H-infinity design, Tustin-discretised at ``control_hz``."""

    design_name = "hinf-wheelhop"

    def __init__(self, control_hz: float = TaskParams().control_hz, path: str | None = None,
                 controller: dict[str, Any] | None = None) -> None:
        K = controller if controller is not None else load_controller(self.design_name, path)
        self.continuous = K
        Ad, Bd, Cd, Dd = discretize(K, control_hz)
        super().__init__(Ad, Bd, Cd, Dd, control_hz, name=self.design_name)


class HinfPaperPolicy(HinfPolicy):
    """``hinf-paper``: W1 = 1/W_s of eq. (14), no effort weight to speak of (saturates)."""

    name = "hinf-paper"
    design_name = "hinf-paper"


class HinfWheelhopPolicy(HinfPolicy):
    """``hinf-wheelhop``: attenuation at the wheel hop with an effort weight rising above 10 Hz."""

    name = "hinf-wheelhop"
    design_name = "hinf-wheelhop"


class HinfComfortPolicy(HinfPolicy):
    """``hinf-comfort``: the wheel-hop attenuation with the comfort requirement |H2CL| <= |H2OL| (Fig. 7)."""

    name = "hinf-comfort"
    design_name = "hinf-comfort"


def corner_policy(name: str, control_hz: float = TaskParams().control_hz) -> HinfPolicy:
    """The stored design ``name`` as a quarter-car policy (one corner, also of a full-car design such as
    ``hinf-comfort-fullcar``): what the linear analyses (:mod:`baselines.analysis`) take."""
    pol = HinfPolicy(control_hz=control_hz, controller=load_controller(name))
    pol.name = name
    return pol


class _HinfComfortFullCarCorner(HinfPolicy):
    """One corner of ``hinf-comfort-fullcar``: the design ``hinf-comfort-fullcar`` on the quarter car's sensors."""

    name = "hinf-comfort-fullcar"
    design_name = "hinf-comfort-fullcar"


class HinfComfortFullCarPolicy(PerCorner):
    """``hinf-comfort-fullcar`` (and ``hinf-comfort`` on ``AeroFullCar-v0``): the comfort-weighted design with
    the full car's comfort gain :data:`COMFORT_GAIN_FULL_CAR` at every corner, each on its own tyre deflection
    (:class:`aero_env.policy.PerCorner`)."""

    name = "hinf-comfort-fullcar"
    rate_specific = True
    uses = tuple(f"{c}_tire_deflection" for c in ("fl", "fr", "rl", "rr"))

    def __init__(self, control_hz: float = TaskParams().control_hz, path: str | None = None,
                 controller: dict[str, Any] | None = None) -> None:
        super().__init__(_HinfComfortFullCarCorner(control_hz=control_hz, path=path, controller=controller))
        self.name = "hinf-comfort-fullcar"


# ---------------------------------------------------------------------------------------
# paper transfer functions of the closed loop (eqs. 15-16)


def closed_loop_responses(
    K: dict[str, Any], freq_hz: np.ndarray, cond: DesignCondition | None = None
) -> dict[str, np.ndarray]:
    """H1OL, H1CL = H1OL S (eq. 15), H2OL, H2CL (eq. 16, our sign z_def = z_t - z_r), S, R.

    With alpha_command = -R z_def: z_def = H1OL S z_r and z_ddot / z_r_ddot =
    H2OL - G2 A R H1OL S / s^2 (eq. 16 in our sign convention, where H1OL is minus the
    printed one; G2 A R H1OL / s^2 is then added with a minus sign as printed).
    """
    cond = cond or DesignCondition()
    tf = paper_transfer_functions(cond.car, cond.airfoil, cond.speed_mps)
    f = np.asarray(freq_hz, dtype=float)
    s = 2j * math.pi * f
    Aact = _tf_response(actuator_tf(cond), f)
    G1 = _tf_response(tf["G1"], f)
    G2 = _tf_response(tf["G2"], f)
    H1 = _tf_response(tf["H1OL"], f)
    H2 = _tf_response(tf["H2OL"], f)
    R = controller_response(K, f)
    S = 1.0 / (1.0 + G1 * Aact * R)
    return {
        "H1OL": H1, "H1CL": H1 * S, "H2OL": H2, "H2CL": H2 - G2 * Aact * R * H1 * S / s**2,
        "S": S, "R": R, "G1": G1, "G2": G2, "A": Aact,
    }
