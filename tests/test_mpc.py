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


def test_mpc_is_lqg_filter_plus_qp_and_within_the_bounds():
    """One step by hand: lqg's filtered estimate, the QP's first move; commands in [-1, 1] always."""
    from baselines.mpc import MPCPolicy
    from baselines.qp import kkt_box_solve as ref_solve

    pol = MPCPolicy(horizon=6, eps_abs=1e-10, eps_rel=1e-10)
    rng = np.random.default_rng(3)
    obs = rng.standard_normal((4, 8)).astype(np.float32) * 3.0  # large deflections: the bounds bind
    a, state = pol.predict(obs, None, np.ones(4, dtype=bool))
    assert np.all(np.abs(a) <= 1.0)
    xf = pol._estimate(obs.astype(np.float64), None, np.ones(4, dtype=bool))
    q = (xf / pol.qp.d) @ pol.qp.F.T
    ref = np.array([ref_solve(pol.qp.H, qi)[0] for qi in q])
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
