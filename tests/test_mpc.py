"""The ``mpc`` and ``clairvoyant`` references (issue 13): numbers that could be wrong.

* the condensed QP without active constraints is the LQR: its first move is -K x for any horizon;
* OSQP's solution equals a dense active-set KKT solution of the same box QP on small cases;
* the commands respect the +-15 deg stop, and the policy equals lqg's filter + the QP;
* the road preview is what the step adds; only a PrivilegedPolicy receives it;
* the clairvoyant is >= mpc, lqg and hinf-wheelhop on the same roads.
"""

from __future__ import annotations

import numpy as np
import pytest

from aero_env.evaluation import evaluate_policy
from baselines.lqg import design_model, lqr_gain
from baselines.qp import BoxQPSolver, condensed_qp, kkt_box_solve, unconstrained_solution


@pytest.fixture(scope="module")
def model():
    return design_model(200.0)


@pytest.mark.parametrize("horizon", [1, 5, 30])
def test_unconstrained_qp_is_the_lqr(model, horizon):
    qp = condensed_qp(model, horizon, 0.02)
    K = lqr_gain(model, 0.02)  # unscaled: a = -K x
    rng = np.random.default_rng(0)
    x = rng.standard_normal((6, 13)) * 1e-3 / qp.d * qp.d  # states in SI
    U = unconstrained_solution(qp, (x / qp.d) @ qp.F.T)
    np.testing.assert_allclose(U[:, 0], -(x @ K), rtol=1e-7, atol=1e-10)


def test_osqp_without_active_constraints_is_the_lqr(model):
    qp = condensed_qp(model, 20, 0.02)
    K = lqr_gain(model, 0.02)
    rng = np.random.default_rng(1)
    s = BoxQPSolver(qp.H, 1e-9, 1e-9)
    for _ in range(5):
        x = rng.standard_normal(13) * qp.d * 0.05  # small states: no bound active
        U_ref = unconstrained_solution(qp, (x / qp.d) @ qp.F.T)[0]
        assert np.abs(U_ref).max() < 0.9
        U, _ = s.solve((x / qp.d) @ qp.F.T)
        np.testing.assert_allclose(U[0], -(x @ K), atol=1e-6)


def test_osqp_equals_a_dense_kkt_solution_with_active_bounds(model):
    qp = condensed_qp(model, 8, 0.02)
    rng = np.random.default_rng(2)
    s = BoxQPSolver(qp.H, 1e-10, 1e-10)
    n_active = 0
    for _ in range(8):
        q = rng.standard_normal(8) * np.abs(np.diag(qp.H)) * 3.0
        ref = kkt_box_solve(qp.H, q)
        # the reference is a KKT point: feasible, gradient pushing outwards on the active bounds, zero inside
        g = qp.H @ ref + q
        inside = np.abs(ref) < 1 - 1e-9
        assert np.all(np.abs(ref) <= 1 + 1e-12) and np.allclose(g[inside], 0, atol=1e-9 * np.abs(q).max())
        assert np.all(g[ref >= 1 - 1e-9] <= 1e-9) and np.all(g[ref <= -1 + 1e-9] >= -1e-9)
        n_active += int((~inside).sum())
        U, _ = s.solve(q)
        np.testing.assert_allclose(U, ref, atol=1e-6)
    assert n_active > 5  # the cases do exercise the bounds


@pytest.fixture(scope="module")
def nominal_runs():
    """Three roads of 4 s at nominal: mpc, lqg, hinf-wheelhop, clairvoyant (the same roads)."""
    from baselines.clairvoyant import ClairvoyantPolicy
    from baselines.mpc import MPCPolicy
    from baselines.policies import make_policy

    seeds, kw = [1000, 1001, 1002], {"duration_s": 4.0}
    mpc = MPCPolicy(timing=True)
    out = {"mpc": evaluate_policy(mpc, seeds, kw), "mpc_policy": mpc}
    for name in ("lqg", "hinf-wheelhop"):
        out[name] = evaluate_policy(make_policy(name), seeds, kw)
    out["clairvoyant"] = evaluate_policy(ClairvoyantPolicy(), seeds, kw)
    return out


def test_clairvoyant_is_above_every_causal_policy_on_the_same_roads(nominal_runs):
    cv = np.array([r["road_holding_improvement_pct"] for r in nominal_runs["clairvoyant"]])
    for name in ("mpc", "lqg", "hinf-wheelhop"):
        rh = np.array([r["road_holding_improvement_pct"] for r in nominal_runs[name]])
        assert np.all(cv > rh), (name, cv, rh)
    assert cv.mean() > 15.0  # the preview is worth much more than the causal loops' ~10 %


def test_mpc_commands_respect_the_stop_and_solve_every_step(nominal_runs):
    pol = nominal_runs["mpc_policy"]
    assert len(pol.solve_times) == 3 * 800  # one solve per car and control step
    for r in nominal_runs["mpc"]:
        assert r["road_holding_improvement_pct"] > 5.0


@pytest.mark.parametrize("rti", [False, True])
def test_mpc_is_lqg_filter_plus_qp_and_within_the_bounds(rti):
    """One step by hand: lqg's filtered estimate, the QP's first move (with rti: the QP linearised along
    the zero plan); commands in [-1, 1] always."""
    from baselines.mpc import MPCPolicy
    from baselines.qp import kkt_box_solve as ref_solve
    from baselines.rti import linearised_qp

    pol = MPCPolicy(horizon=6, eps_abs=1e-10, eps_rel=1e-10, rti=rti)
    rng = np.random.default_rng(3)
    obs = rng.standard_normal((4, 8)).astype(np.float32) * 3.0  # large deflections: the bounds bind
    a, state = pol.predict(obs, None, np.ones(4, dtype=bool))
    assert np.all(np.abs(a) <= 1.0)
    xf = pol._estimate(obs.astype(np.float64), None, np.ones(4, dtype=bool))
    if rti:
        H, q = linearised_qp(pol.qp, pol.residual, pol.model["Phi"], pol.model["Gam"], xf, np.zeros((4, 6)))
    else:
        H, q = np.broadcast_to(pol.qp.H, (4, 6, 6)), (xf / pol.qp.d) @ pol.qp.F.T
    ref = np.array([ref_solve(Hi, qi)[0] for Hi, qi in zip(H, q, strict=True)])
    np.testing.assert_allclose(a[:, 0], ref, atol=1e-5)
    assert np.any(np.abs(ref) == 1.0)
    for _ in range(20):
        a, state = pol.predict(obs * rng.standard_normal((4, 1)).astype(np.float32), state, np.zeros(4, dtype=bool))
        assert np.all(np.abs(a) <= 1.0)


def test_road_preview_is_what_the_step_adds():
    from aero_env.config import make_config
    from aero_env.privileged import road_preview
    from aero_env.vector_env import AeroQuarterCarVectorEnv

    cfg = make_config(duration_s=0.5)
    env = AeroQuarterCarVectorEnv(num_envs=2, config=cfg, metrics="welch", backend="numpy")
    env.reset(seed=[5, 6])
    pv = road_preview(env.core)
    assert pv.increments.shape == (2, 100, 21) and not pv.increments.flags.writeable
    m = env.core._kernel_model(200.0, 0.1)
    x = env.core.x.copy()
    for t in range(30):
        env.step(np.zeros(2, dtype=np.float32))  # passive: the lift residual is zero, the step is linear
        xn = env.core.x.copy()
        np.testing.assert_allclose(xn, x @ m.Ad.T + pv.increments[:, t], rtol=1e-12, atol=1e-14 * np.abs(xn).max())
        x = xn
    with pytest.raises(ValueError, match="right after the reset"):
        road_preview(env.core)


def test_only_a_privileged_policy_receives_the_road():
    from aero_env.policy import PerCorner, PrivilegedPolicy
    from baselines.clairvoyant import ClairvoyantPolicy
    from baselines.policies import make_policy

    assert isinstance(ClairvoyantPolicy(), PrivilegedPolicy) and not ClairvoyantPolicy.realisable
    assert not isinstance(make_policy("lqg"), PrivilegedPolicy) and make_policy("lqg").realisable
    assert not make_policy("lqr").realisable and make_policy("mpc").realisable
    pol = ClairvoyantPolicy()
    with pytest.raises(RuntimeError, match="has no road"):
        pol.predict(np.zeros((1, 22), dtype=np.float32))
    with pytest.raises(ValueError, match="sensors"):
        PerCorner(pol)


# ============================================================================ the leaderboard
def test_suite_v3_is_v2_plus_the_references_and_v1_v2_do_not_run_them():
    from aero_bench import leaderboard as lb
    from aero_bench.leaderboard.entries import resolve_policies

    v2, v3 = lb.load_suite("v2"), lb.load_suite("v3")
    assert v3.registered and v3.content_hash == lb.SUITE_HASHES[3]
    assert v3.references == ("mpc", "clairvoyant", "hinf-comfort")
    assert [v.conditions for v in v3.vehicles] == [v.conditions for v in v2.vehicles]
    assert lb.load_suite("v1").references == v2.references == ()
    names = [e.name for e in resolve_policies(include_shipped=False, references=v2.references)]
    assert "mpc" not in names and "clairvoyant" not in names and "hinf-comfort" not in names and "lqr" in names
    names3 = {e.name: e for e in resolve_policies(include_shipped=False, references=v3.references)}
    assert {"mpc", "clairvoyant", "hinf-comfort"} <= set(names3)
    assert not names3["clairvoyant"].realisable and not names3["lqr"].realisable and names3["mpc"].realisable


def test_tiny_v3_run_marks_the_unrealisable_and_reports_headroom(tmp_path):
    import copy

    from aero_bench import leaderboard as lb
    from leaderboard_helpers import TINY, write_suite

    data = copy.deepcopy(TINY)
    data.update({"version": 903, "references": ["mpc", "clairvoyant"], "reference_policy": "lqg"})
    res = lb.run_leaderboard(write_suite(tmp_path, data), out=tmp_path / "out", only=True, include_shipped=False,
                             policies=["mpc", "clairvoyant", "lqr"], log=lambda *_: None)
    s = res["summary"]
    from aero_bench.leaderboard.aggregate import not_realisable, ranked

    assert set(not_realisable(s)) == {"lqr", "clairvoyant"} and "clairvoyant" not in ranked(s)
    assert "mpc" in ranked(s) and "lqg" in ranked(s)
    assert s["policies"]["clairvoyant"]["headroom"]["point"] == pytest.approx(1.0)
    for p in ("mpc", "lqg", "lqr"):
        h = s["policies"][p]["headroom"]["point"]
        assert 0.2 < h < 1.0, (p, h)
        for c in ("slow", "nominal"):
            per = s["policies"][p]["conditions"][c]
            assert per["headroom"]["point"] == pytest.approx(
                per["road_holding_improvement_pct"]["point"]
                / s["policies"]["clairvoyant"]["conditions"][c]["road_holding_improvement_pct"]["point"])
    md = res["markdown"]
    assert "Not realisable (marked, not ranked)" in md and "NOT REALISABLE" in md and "headroom captured" in md


def test_disturbance_term_is_the_dense_product(model):
    from baselines.qp import disturbance_term

    qp = condensed_qp(model, 12, 0.02, disturbance=True)
    z = np.random.default_rng(3).standard_normal((4, 12, 13))
    ref = z.reshape(4, -1) @ qp.G.T
    np.testing.assert_allclose(disturbance_term(qp, z), ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())


def _nonlinear_cost(qp, rm, model, x0, U):
    """The QP's cost along U on the design model with the residual lift (the prediction RTI linearises)."""
    from baselines.lift_residual import CHAIN

    d, Phi, Gam = qp.d, model["Phi"], model["Gam"]
    x, J = x0.copy(), qp.rho * float(U @ U)
    for j, u in enumerate(U):
        x = x @ Phi.T + u * Gam + rm.increment(x[None, CHAIN], np.array([u * rm.amax]))[0]
        xs = x / d
        J += xs @ (qp.P if j == U.size - 1 else qp.Q) @ xs
    return J


def test_rti_qp_is_the_first_order_model_of_the_nonlinear_prediction(model):
    """At the guess, H u~ + q is the gradient of the cost predicted with the lift curve (finite differences);
    with the chain at rest and a zero guess (the residual's slope 0) it is the linear QP."""
    from baselines.lift_residual import residual_model
    from baselines.rti import linearised_qp

    N = 10
    qp = condensed_qp(model, N, 0.02)
    rm = residual_model(200.0)
    rng = np.random.default_rng(4)
    x0 = np.zeros((2, 13))
    x0[:, :5] = rng.standard_normal((2, 5)) * qp.d[:5] * 0.3
    x0[1, 5:9] = np.array([0.15, 0.5, 0.1, 0.0]) * qp.d[5:9]  # a deflected airfoil chain
    guess = np.stack([np.zeros(N), 0.8 * np.sin(np.arange(N) / 2.0)])
    H, q = linearised_qp(qp, rm, model["Phi"], model["Gam"], x0, guess)
    np.testing.assert_allclose(H[0], qp.H, rtol=1e-9, atol=1e-9 * np.abs(qp.H).max())
    np.testing.assert_allclose(q[0], qp.F @ (x0[0] / qp.d), rtol=1e-7, atol=1e-9 * np.abs(q[0]).max())
    g = H[1] @ guess[1] + q[1]
    h = 1e-6
    fd = np.array([(_nonlinear_cost(qp, rm, model, x0[1], guess[1] + h * e)
                    - _nonlinear_cost(qp, rm, model, x0[1], guess[1] - h * e)) / (2 * h) for e in np.eye(N)])
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())
    assert np.abs(H[1] - qp.H).max() > 1e-3 * np.abs(qp.H).max()  # the lift slope differs along the guess


def test_scheduled_mpc_designs_for_the_environments_speed_and_area():
    from aero_env.config import make_config
    from baselines.mpc import MPCPolicy

    pol = MPCPolicy()  # scheduled by default
    nominal_H = pol.qp.H.copy()
    pol.check_config(make_config(speed_kmh=250.0, airfoil_area=0.15, iri=5.0))
    ref = design_model(200.0, 250.0, 3.5, 0.15)  # the roughness stays nominal
    np.testing.assert_array_equal(pol.model["Phi"], ref["Phi"])
    np.testing.assert_array_equal(pol.K, lqr_gain(ref, pol.effort_weight))
    assert pol.residual.kv > 1.5 * MPCPolicy().residual.kv  # (250/200)^2 x 1.5
    assert not np.allclose(pol.qp.H, nominal_H)
    plain = MPCPolicy(scheduled=False)
    plain.check_config(make_config(speed_kmh=250.0))
    np.testing.assert_array_equal(plain.qp.H, nominal_H)  # unscheduled: lqg's nominal design


def test_mpc_runs_at_every_corner_of_the_full_car():
    """`mpc-per-corner` is the quarter car's mpc at every corner of AeroFullCar-v0 (PerCorner), one solve per
    corner, car and step, scheduled on the full car's speed (`mpc` there is `mpc-fullcar`:
    tests/test_mpc_full_car.py); any quarter-car MPC object given to for_env without its name runs so too."""
    from aero_bench import registry
    from aero_env import FULL_CAR_ENV_ID
    from baselines.mpc import MPCPolicy

    assert isinstance(registry.make_policy("mpc-per-corner").policy, MPCPolicy)
    inner = MPCPolicy(timing=True)
    pol = registry.for_env(inner, FULL_CAR_ENV_ID)
    assert pol.policy is inner and pol.env_id == FULL_CAR_ENV_ID
    recs = evaluate_policy(pol, [1000, 1001], {"duration_s": 3.0, "speed_kmh": 250.0})
    assert len(inner.solve_times) == 4 * 2 * 600
    assert inner.model["Phi"] is design_model(200.0, 250.0, 3.5, 0.1)["Phi"]
    for r in recs:
        assert r["fl_road_holding_improvement_pct"] > 5.0 and r["rr_road_holding_improvement_pct"] > 5.0
