"""Physics against physics: the paper's printed equations, Lyapunov variances, closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aero_env import dynamics as dyn
from aero_env import rng
from aero_env.airfoil import dynamic_pressure_area, lift_coefficient
from aero_env.config import make_config
from aero_env.core import QuarterCarBatch, sigma_for_iri
from aero_env.dynamics import OUT
from aero_env.linear_model import aero_chain, paper_transfer_functions, printed_paper_transfer_functions
from aero_env.params import AirfoilParams, QuarterCarParams, ServoParams, TaskParams


def _run(config, n, actions, seed=0):
    """Run a core of n cars with a fixed action function; return stacked outputs (T, n, p)."""
    core = QuarterCarBatch(config, n)
    core.reset_cars(np.arange(n), [np.random.default_rng(seed + i) for i in range(n)])
    ys = []
    for t in range(core.max_steps):
        out = core.step(actions(t, n))
        ys.append(out["outputs"])
    return core, np.array(ys)


def test_defaults_are_table_one():
    car, af, task = QuarterCarParams(), AirfoilParams(), TaskParams()
    assert (car.sprung_mass, car.unsprung_mass, car.damping, car.spring_stiffness, car.tire_stiffness) == (
        310.0, 40.0, 2500.0, 3.0e4, 2.0e5)
    assert af.air_density == 1.275 and af.area == 0.1 and task.speed_kmh == 200.0
    assert math.isclose(math.degrees(af.stall_angle), 15.0)
    # the paper's maximum lift: about 130 N at 200 km/h, S = 0.1 m^2, reached at 15 deg
    f_max = dynamic_pressure_area(af, task.speed_mps) * lift_coefficient(af.stall_angle, af)
    assert 125.0 < f_max < 135.0
    assert lift_coefficient(math.radians(20.0), af) == pytest.approx(af.cl_max)


@pytest.mark.parametrize("name", ["G1", "G2", "H1OL", "H2OL"])
def test_transfer_functions_match_paper_with_rho_1_2(name):
    f = np.logspace(-1, 2, 400)
    s = 2j * np.pi * f
    mine = paper_transfer_functions(QuarterCarParams(), AirfoilParams(air_density=1.2), 200 / 3.6)[name]
    printed = printed_paper_transfer_functions()[name]
    rel = np.abs(np.abs(mine(s)) / np.abs(printed(s)) - 1.0)
    assert rel.max() < 1e-3
    # with Table I's rho = 1.275 the control paths are 6.25 % larger (docs/model_notes.md §1.2)
    if name in ("G1", "G2"):
        mine_t1 = paper_transfer_functions(QuarterCarParams(), AirfoilParams(), 200 / 3.6)[name]
        ratio = np.abs(mine_t1(s)) / np.abs(printed(s))
        assert ratio.mean() == pytest.approx(1.275 / 1.2, rel=1e-3)


def _flat_road(**kwargs):
    """A configuration on a flat road (IRI 0): below the keywords' plausible range (the reward's
    normalisers are undefined there), built from the dataclasses for these closed-form tests."""
    import dataclasses

    cfg = make_config(**kwargs)
    return dataclasses.replace(cfg, road=dataclasses.replace(cfg.road, iri=0.0))


def test_zero_state_zero_road_is_exact_equilibrium():
    cfg = _flat_road(duration_s=1.0)
    core, ys = _run(cfg, 2, lambda t, n: np.zeros(n))
    assert np.count_nonzero(core.x) == 0
    assert np.count_nonzero(ys) == 0
    car = cfg.car
    assert car.tire_stiffness * car.static_tire_compression == pytest.approx(
        (car.sprung_mass + car.unsprung_mass) * 9.80665, rel=1e-15)


@pytest.mark.parametrize("model,dc", [("jones", 1.0), ("paper_eq5", 0.5), ("quasi_steady", 1.0)])
def test_constant_angle_static_response(model, dc):
    """Held angle on a flat road: the wheel and body rise by F / k_t; the spring is unchanged."""
    alpha = math.radians(6.0)
    cfg = _flat_road(duration_s=8.0, airfoil={"unsteady_model": model})
    core, ys = _run(cfg, 1, lambda t, n: np.full(n, alpha / cfg.airfoil.stall_angle))
    kv = dynamic_pressure_area(cfg.airfoil, cfg.task.speed_mps)
    force = kv * lift_coefficient(dc * alpha, cfg.airfoil)
    y = ys[-1, 0]
    assert y[OUT["tire_deflection"]] == pytest.approx(force / cfg.car.tire_stiffness, rel=1e-9)
    assert abs(y[OUT["suspension_deflection"]]) < 1e-6 * abs(y[OUT["tire_deflection"]])
    assert y[OUT["alpha"]] == pytest.approx(alpha, rel=1e-12)
    assert y[OUT["passive_tire_deflection"]] == 0.0


def test_servo_step_response_closed_form():
    sv = ServoParams()
    wn, z = sv.natural_frequency, sv.damping
    cfg = _flat_road(duration_s=0.3, airfoil={"lift_curve": "linear"})
    core, ys = _run(cfg, 1, lambda t, n: np.full(n, 0.5))
    t = np.arange(1, ys.shape[0] + 1) / cfg.task.control_hz
    wd = wn * math.sqrt(1 - z * z)
    step = 1 - np.exp(-z * wn * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    expected = 0.5 * cfg.airfoil.stall_angle * step
    np.testing.assert_allclose(ys[:, 0, OUT["alpha"]], expected, rtol=0, atol=1e-12)


def test_jones_lag_transfer_function():
    """Effective angle / angle of the Jones model: 1 - A1 s/(s+b1 g) - A2 s/(s+b2 g)."""
    af = AirfoilParams()
    v = 200 / 3.6
    g = 2 * v / af.chord
    ae = aero_chain(af, ServoParams(), v)
    f = np.array([0.5, 3.0, 10.0, 40.0])
    s = 2j * np.pi * f
    ratio = ae.frequency_response("alpha_eff", "alpha_command", f) / ae.frequency_response("alpha", "alpha_command", f)
    jones = 1 - af.jones_a1 * s / (s + af.jones_b1 * g) - af.jones_a2 * s / (s + af.jones_b2 * g)
    np.testing.assert_allclose(ratio, jones, rtol=1e-10)


def test_linear_dynamics_independent_of_physics_rate():
    kw = dict(duration_s=1.0, airfoil={"lift_curve": "linear"})
    act = lambda t, n: np.full(n, math.sin(0.05 * t))  # noqa: E731
    _, y1 = _run(make_config(physics_hz=1000.0, **kw), 2, act, seed=3)
    _, y2 = _run(make_config(physics_hz=4000.0, **kw), 2, act, seed=3)
    scale = np.abs(y1).max(axis=(0, 1)) + 1e-30
    assert (np.abs(y1 - y2).max(axis=(0, 1)) / scale).max() < 1e-9


def test_nonlinear_lift_converges_with_physics_rate():
    kw = dict(duration_s=1.0)
    act = lambda t, n: np.full(n, np.sign(math.sin(0.3 * t)))  # noqa: E731  (saturating square wave)
    _, y1 = _run(make_config(physics_hz=1000.0, **kw), 1, act)
    _, y2 = _run(make_config(physics_hz=8000.0, **kw), 1, act)
    i = OUT["tire_deflection"]
    err = np.abs(y1[:, 0, i] - y2[:, 0, i]).max() / np.abs(y2[:, 0, i]).max()
    assert err < 1e-3


def test_passive_variances_match_lyapunov():
    cfg = make_config(duration_s=60.0, record_metrics=False)
    sigma = sigma_for_iri(3.5, 0.15)
    P, C = dyn.stationary_covariance(cfg.car, cfg.airfoil, cfg.servo, cfg.task.speed_mps, 0.15, sigma)
    var = np.diag(C @ P @ C.T)
    _, ys = _run(cfg, 24, lambda t, n: np.zeros(n), seed=100)
    for name, tol in [("tire_deflection", 0.03), ("chassis_accel", 0.03), ("road_height", 0.08),
                      ("suspension_deflection", 0.05), ("road_holding_signal", 0.03)]:
        sim = np.mean(ys[:, :, OUT[name]] ** 2)
        assert sim == pytest.approx(var[OUT[name]], rel=tol), name
    # the twin and the passive car coincide
    np.testing.assert_allclose(ys[:, :, OUT["tire_deflection"]], ys[:, :, OUT["passive_tire_deflection"]],
                               rtol=1e-9, atol=1e-15)


def test_stationary_start_is_stationary():
    """The first step's variance already equals the Lyapunov value (no transient)."""
    cfg = make_config(duration_s=0.05, record_metrics=False)
    sigma = sigma_for_iri(3.5, 0.15)
    P, C = dyn.stationary_covariance(cfg.car, cfg.airfoil, cfg.servo, cfg.task.speed_mps, 0.15, sigma)
    core = QuarterCarBatch(cfg, 4000)
    core.reset_cars(np.arange(4000), [np.random.default_rng(i) for i in range(4000)])
    out = core.step(np.zeros(4000))
    v = np.var(out["outputs"][:, OUT["tire_deflection"]])
    assert v == pytest.approx((C @ P @ C.T)[OUT["tire_deflection"], OUT["tire_deflection"]], rel=0.08)


def test_reward_estimates_minus_j_rh_and_ranks_like_it():
    """Proportional tyre-deflection feedback at several gains: return ranks like J_RH."""
    from aero_env.evaluation import evaluate_policy

    class Gain:
        def __init__(self, g):
            self.g = g

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.clip(-self.g * obs[:, :1], -1, 1), state

    j, r = [], []
    # the servo, the lift lag and the hold put the wheel-hop band past 90 deg of phase, so a
    # positive gain on the tyre deflection (the naive "push the wheel back") worsens it
    for g in (0.6, 0.0, -0.3, -0.8):
        recs = evaluate_policy(Gain(g), range(6), {"duration_s": 30.0})
        j.append(np.mean([x["J_RH"] for x in recs]))
        r.append(np.mean([x["mean_reward"] for x in recs]))
    assert np.argsort(j).tolist() == np.argsort(-np.array(r)).tolist()
    assert j[0] > 1.0  # a worsening policy has J_RH > 1
    np.testing.assert_allclose(-np.array(r), j, rtol=0.1)


def test_counter_normals_are_standard_and_batch_independent():
    keys = np.arange(1, 50001, dtype=np.uint64) * np.uint64(7919)
    z = rng.counter_normals(keys, 3, 4)
    assert abs(z.mean()) < 0.01 and abs(z.std() - 1) < 0.01
    assert abs(np.corrcoef(z[:, 0], z[:, 1])[0, 1]) < 0.02
    np.testing.assert_array_equal(rng.counter_normals(keys[10:12], 3, 4), z[10:12])
    assert not np.array_equal(rng.counter_normals(keys[:5], 4, 4), z[:5])


@pytest.mark.parametrize("r", [1, 3, 4, 8])
def test_counter_normals_block_equals_consecutive_counters(r):
    """The damper env draws a whole control step's sub-step normals in one call: same bits."""
    keys = np.random.default_rng(5).integers(0, 2**63, 37, dtype=np.uint64)
    block = rng.counter_normals_block(keys, 5 * 41, r, 5)
    assert block.shape == (37, 5, r)
    for j in range(5):
        np.testing.assert_array_equal(block[:, j], rng.counter_normals(keys, 5 * 41 + j, r))
