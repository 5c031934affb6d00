"""The full car runs through the one collapsed-scheme step (no step loop of its own).

``kernels.collapsed_advance`` is the numpy backend's step for any model: the quarter car (one
corner, ``tests/test_reference_episodes.py``) and the full car of ``aero_env.full_car`` (four
corners, ~96 states) are data to it.  Checked here against the physics:

* linear lift: the step is the exact zero-order-hold solution of the continuous plant
  (matrix exponential of the augmented [A, b_u; 0, 0]);
* cubic lift with the stall: a fine Runge-Kutta integration of the nonlinear plant (the lift
  residual a function of the chain's alpha_eff) converges to the step's trajectory;
* the per-corner actuator power equals the quarter car's for the same commands (the chains are
  the same system).
"""

import numpy as np
import pytest
import scipy.linalg

from aero_env import kernels as kn
from aero_env.airfoil import LIFT_LINEAR, hinge_gain, inverse_drag_denominator, lift_params, lift_residual_force_of
from aero_env.dynamics import build_discrete_model
from aero_env.full_car.discrete import build_full_car_discrete_model
from aero_env.full_car.params import FullCarParams, TwoTrackRoadParams
from aero_env.full_car.plant import continuous_full_car_plant
from aero_env.params import AirfoilParams, QuarterCarParams, ServoParams

SPEED = 200.0 / 3.6
ALPHA_R = 0.15
T, M = 0.005, 5
STEPS = 40


def _constants(af: AirfoilParams, model) -> dict:
    return {"kv": model.kv, "amax": af.stall_angle, "inv_mu": 1.0 / QuarterCarParams().unsprung_mass,
            "inertia": af.inertia, "hk": hinge_gain(af, SPEED), "cd0": af.cd0,
            "inv_cd_den": inverse_drag_denominator(af), "static": 0.0, "noise_std": 0.0, "wc": 0.0, "we": 0.0,
            "sat": af.stall_angle}


def _full_car(af: AirfoilParams):
    m = build_full_car_discrete_model(FullCarParams(), TwoTrackRoadParams(), af, ServoParams(), SPEED, ALPHA_R,
                                      T, M)
    kind, p = lift_params(af)
    u = kn.unpack_model(m, np.ones(1), _constants(af, m), p)
    cp = continuous_full_car_plant(FullCarParams(), TwoTrackRoadParams(), af, ServoParams(), SPEED, ALPHA_R)
    return m, u, cp, kind, p


def _commands(af: AirfoilParams) -> np.ndarray:
    rng = np.random.default_rng(5)
    return (rng.uniform(-1.0, 1.0, (STEPS, 1, 4)) * af.stall_angle)  # large: the stall takes part


def _start(m, rng_seed=2) -> np.ndarray:
    x = np.zeros((1, m.n_states))
    car = m.slices["CAR"]
    x[0, car] = np.random.default_rng(rng_seed).normal(0.0, 1e-3, car.stop - car.start)
    return x


def _simulate(u, x, cmds, kind):
    out = [x]
    for c in cmds:
        x = kn.collapsed_advance(u, x, c, kind)
        out.append(x)
    return np.concatenate(out)


def test_linear_lift_step_is_the_exact_zero_order_hold():
    af = AirfoilParams(lift_curve="linear")
    m, u, cp, kind, _ = _full_car(af)
    assert u["C"] == 4 and m.n_states > 80
    cmds = _commands(af)
    got = _simulate(u, _start(m), cmds, kind)
    n = m.n_states
    aug = np.zeros((n + 4, n + 4))
    aug[:n, :n], aug[:n, n:] = cp.A, cp.b_u
    E = scipy.linalg.expm(aug * T)
    x = _start(m)[0]
    want = [x]
    for c in cmds:
        x = E[:n, :n] @ x + E[:n, n:] @ c[0]
        want.append(x)
    want = np.array(want)
    car = m.slices["CAR"]
    scale = np.abs(want[:, car]).max()
    assert np.abs(got[:, car] - want[:, car]).max() < 1e-9 * scale


def _rk4_nonlinear(cp, x, cmds, kind, p, kv, substeps=400):
    """The continuous nonlinear plant: dx/dt = A x + b_u u + b_res r(alpha_eff(x)), RK4."""
    chains = [np.arange(cp.aero(i).start, cp.aero(i).stop) for i in range(4)]

    def f(x, c):
        aeff = np.array([cp.c_eff @ x[ch] for ch in chains])
        return cp.A @ x + cp.b_u @ c + cp.b_res @ lift_residual_force_of(aeff, kv, kind, p)

    h = T / substeps
    out = [x]
    for c in cmds[:, 0]:
        for _ in range(substeps):
            k1 = f(x, c)
            k2 = f(x + 0.5 * h * k1, c)
            k3 = f(x + 0.5 * h * k2, c)
            k4 = f(x + h * k3, c)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x)
    return np.array(out)


def test_cubic_lift_step_follows_the_nonlinear_plant():
    af = AirfoilParams()
    m, u, cp, kind, p = _full_car(af)
    cmds = _commands(af)
    got = _simulate(u, _start(m), cmds, kind)
    ref = _rk4_nonlinear(cp, _start(m)[0], cmds, kind, p, m.kv)
    no_residual = _simulate(u, _start(m), cmds, LIFT_LINEAR)  # the same step without the nonlinearity
    rows = [m.out(f"{c}_tire_deflection") for c in ("fl", "fr", "rl", "rr")]
    zd = lambda xs: xs @ m.C_out[rows].T  # noqa: E731
    err = np.abs(zd(got) - zd(ref)).max()
    err_linear = np.abs(zd(no_residual) - zd(ref)).max()
    # measured: 1.2e-9 m against the nonlinearity's own 7.9e-6 m (1.5e-4; the residual held at its
    # sub-step midpoint value); the linear-lift step above is exact to 1e-14
    assert err < 0.01 * err_linear
    assert err_linear > 1e-3 * np.abs(zd(ref)).max()  # the stall matters here


def test_each_corner_power_is_the_quarter_cars():
    af = AirfoilParams()
    m, u, _, kind, p = _full_car(af)
    qm = build_discrete_model(QuarterCarParams(), af, ServoParams(), SPEED, ALPHA_R, T, M)
    uq = kn.unpack_model(qm, np.ones(1), _constants(af, qm), p)
    x = np.zeros((1, m.n_states))
    xq = [np.zeros((1, qm.Ad.shape[0])) for _ in range(4)]  # one quarter car per corner
    for c in _commands(af):
        pw = kn.step_power_rms(u, x, c, kind)
        assert np.all(pw > 0)
        for i in range(4):
            pq = kn.step_power_rms(uq, xq[i], c[:, i:i + 1], kind)
            np.testing.assert_allclose(pw[0, i], pq[0, 0], rtol=1e-9)
            xq[i] = kn.collapsed_advance(uq, xq[i], c[:, i:i + 1], kind)
        x = kn.collapsed_advance(u, x, c, kind)


@pytest.mark.parametrize("corner", range(4))
def test_one_corner_command_moves_only_that_chain(corner):
    af = AirfoilParams()
    m, u, _, kind, _ = _full_car(af)
    c = np.zeros((1, 4))
    c[0, corner] = 0.1
    x = kn.collapsed_advance(u, np.zeros((1, m.n_states)), c, kind)
    for i, chain in enumerate(m.chain_states):
        moved = np.abs(x[0, list(chain)]).max() > 0
        assert moved == (i == corner)
