"""``clairvoyant`` and ``hinf-comfort`` on ``AeroFullCar-v0`` (issue 13, the full-car parts): numbers that could be
wrong.

* the four-command condensed QP without active constraints is the full car's LQR (``lqr-fullcar``'s gain) for
  any horizon; OSQP equals a dense active-set KKT solution with active bounds; the adjoint disturbance term is
  the dense product;
* the road preview is what the full car's step adds (both tracks, the rear delay chains);
* the clairvoyant beats ``lqr-fullcar``, ``lqg-fullcar`` and ``mpc`` (per corner) on every road of a small set;
* on the leaderboard the full car gets a ``clairvoyant`` row (not realisable) and the headroom column;
* ``hinf-comfort`` on the full car is ``hinf-comfort-fullcar``, whose FL comfort is >= 0 at all seven full-car
  grid conditions of suite v3 (its roads), and which trades road holding for it against the quarter car's gain.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from aero_env.evaluation import add_corner_means, evaluate_policy
from baselines.lqg_full_car import _nominal_config, condition_key, design, lqr_gain, scaled_lq
from baselines.qp import BoxQPSolver, condense, disturbance_term, kkt_box_solve, unconstrained_solution


@pytest.fixture(scope="module")
def dm():
    return design(condition_key(_nominal_config()))["dm"]


@pytest.mark.parametrize("horizon", [1, 4, 25])
def test_unconstrained_four_command_qp_is_the_full_car_lqr(dm, horizon):
    qp = condense(scaled_lq(dm, 0.02), horizon, 0.02)
    assert qp.n_inputs == 4 and qp.horizon == horizon and qp.H.shape == (4 * horizon, 4 * horizon)
    K = lqr_gain(dm, 0.02)  # (4, n), SI states
    x = np.random.default_rng(0).standard_normal((3, K.shape[1])) * dm["scale"] * 0.1
    U = unconstrained_solution(qp, (x / qp.d) @ qp.F.T)
    np.testing.assert_allclose(U[:, :4], -(x @ K.T), rtol=1e-6, atol=1e-9 * np.abs(x @ K.T).max())


def test_four_command_osqp_is_the_kkt_solution_and_the_adjoint_term_the_dense_product(dm):
    qp = condense(scaled_lq(dm, 0.02), 3, 0.02, disturbance=True)
    rng = np.random.default_rng(1)
    s = BoxQPSolver(qp.H, 1e-10, 1e-10)
    n_active = 0
    for _ in range(6):
        q = rng.standard_normal(12) * np.abs(np.diag(qp.H)) * 3.0
        ref = kkt_box_solve(qp.H, q)
        U, _ = s.solve(q)
        np.testing.assert_allclose(U, ref, atol=1e-6)
        n_active += int(np.sum(np.abs(ref) == 1.0))
    assert n_active > 0
    z = rng.standard_normal((2, 3, qp.Phi.shape[0]))
    ref = z.reshape(2, -1) @ qp.G.T
    np.testing.assert_allclose(disturbance_term(qp, z), ref, rtol=1e-9, atol=1e-11 * np.abs(ref).max())


def test_full_car_road_preview_is_what_the_step_adds():
    from aero_env.config import make_config
    from aero_env.privileged import road_preview
    from aero_env.vector_env import AeroQuarterCarVectorEnv

    env = AeroQuarterCarVectorEnv(num_envs=2, config=make_config(vehicle="full_car", duration_s=0.5),
                                  metrics="welch", backend="numpy")
    env.reset(seed=[5, 6])
    pv = road_preview(env.core)
    assert pv.increments.shape == (2, 100, env.core.n_x) and not pv.increments.flags.writeable
    m = env.core._kernel_model(200.0, 0.1)
    x = env.core.x.copy()
    for t in range(30):
        env.step(np.zeros((2, 4), dtype=np.float32))  # passive: linear
        xn = env.core.x.copy()
        np.testing.assert_allclose(xn, x @ m.Ad.T + pv.increments[:, t], rtol=1e-12, atol=1e-14 * np.abs(xn).max())
        x = xn
    assert np.abs(pv.increments).max() > 0.0


def _rh(policy, seeds, kw):
    """(corner-mean RH per road, FL RH per road, records)."""
    recs = add_corner_means(evaluate_policy(policy, seeds, kw))
    return (np.array([r["corner_mean_road_holding_improvement_pct"] for r in recs]),
            np.array([r["fl_road_holding_improvement_pct"] for r in recs]), recs)


def test_clairvoyant_beats_the_causal_and_full_state_policies_on_every_road():
    """3 roads x 8 s at nominal: the ceiling above lqr-fullcar, lqg-fullcar and mpc (now mpc-fullcar; the numbers
    were written with mpc per corner) on each road, in
    the mean of the 4 corners (when written, road 1000: +23.99, +15.95, +15.52, +10.10 %) and at the front-left
    corner the leaderboard ranks and takes the headroom of (+23.51, +10.50, +9.88, +9.51 %)."""
    from aero_bench import registry
    from aero_env import FULL_CAR_ENV_ID

    seeds, kw = [1000, 1001, 1002], {"duration_s": 8.0}
    clv = registry.for_env(registry.make_policy("clairvoyant"), FULL_CAR_ENV_ID, "clairvoyant")
    assert clv.name == "clairvoyant-fullcar" and not clv.realisable
    ceiling, ceiling_fl, recs = _rh(clv, seeds, kw)
    assert all(r["alpha_saturation_fraction"] < 0.9 for r in recs)
    for name in ("lqr-fullcar", "lqg", "mpc"):
        other, other_fl, _ = _rh(registry.for_env(registry.make_policy(name), FULL_CAR_ENV_ID, name), seeds, kw)
        assert np.all(ceiling > other + 5.0), (name, ceiling, other)
        assert np.all(ceiling_fl > other_fl + 5.0), (name, ceiling_fl, other_fl)


def test_clairvoyant_refuses_another_condition_and_needs_the_road():
    from aero_env.config import make_config
    from baselines.clairvoyant_full_car import FullCarClairvoyantPolicy

    pol = FullCarClairvoyantPolicy()
    with pytest.raises(RuntimeError, match="has no road"):
        pol.predict(np.zeros((1, 100), dtype=np.float32))
    with pytest.raises(ValueError, match="observation='full_state'"):
        pol.check_config(make_config(vehicle="full_car"))
    with pytest.raises(ValueError, match="resolve_every"):
        FullCarClairvoyantPolicy(window=5, resolve_every=6)


def test_tiny_full_car_leaderboard_has_the_ceiling_and_the_headroom(tmp_path):
    from aero_bench import leaderboard as lb
    from aero_bench.leaderboard.aggregate import not_realisable, ranked
    from leaderboard_helpers import TINY, write_suite

    conds = copy.deepcopy(TINY["conditions"])
    data = {"version": 913, "name": "tiny-full-car-references", "description": "the full car's references",
            **{k: copy.deepcopy(TINY[k]) for k in ("env", "seeds", "quick")}, "reference_policy": "hinf-wheelhop",
            "references": ["clairvoyant", "hinf-comfort"],
            "vehicles": [{"id": "full_car", "env_id": "AeroFullCar-v0", "conditions": conds,
                          "tables": [{"id": "speed", "paper_table": "II", "vary": "speed_kmh",
                                      "conditions": ["slow", "nominal"]}]}]}
    res = lb.run_leaderboard(write_suite(tmp_path, data), out=tmp_path / "out", only=True, include_shipped=False,
                             policies=["clairvoyant", "hinf-comfort", "lqg"], log=lambda *_: None)
    s = res["summary"]["full_car"] if "full_car" in res["summary"] else res["summary"]
    assert "clairvoyant" in not_realisable(s) and "clairvoyant" not in ranked(s) and "hinf-comfort" in ranked(s)
    assert s["headroom_policy"] == "clairvoyant"
    assert s["policies"]["clairvoyant"]["headroom"]["point"] == pytest.approx(1.0)
    assert 0.2 < s["policies"]["lqg"]["headroom"]["point"] < 1.0
    entries = res["vehicles"]["full_car"].entries
    assert entries["clairvoyant"].kind.endswith("designed on the full car: clairvoyant-fullcar")
    assert entries["hinf-comfort"].kind.endswith("designed on the full car: hinf-comfort-fullcar")
    assert "headroom captured" in res["markdown"] and "NOT REALISABLE" in res["markdown"]


def test_hinf_comfort_on_the_full_car_keeps_fl_comfort_at_every_grid_condition():
    """Suite v3's seven full-car conditions on its 20 roads x 60 s (~20 s): FL comfort >= 0 everywhere (when
    written: +0.035 % at 150 km/h the smallest), and paired on the same roads at nominal, the full car's gain buys
    comfort with road holding against the quarter car's (1.8: RH +6.40 %, comfort -0.14 %)."""
    from aero_bench import registry
    from aero_bench.leaderboard.suite import load_suite
    from aero_env import FULL_CAR_ENV_ID
    from aero_env.policy import PerCorner
    from baselines import hinf

    suite = load_suite("v3")
    view = next(v for v, _ in suite.views() if v.env_id == FULL_CAR_ENV_ID)
    seeds = suite.seeds()
    assert seeds == list(range(1_000_000, 1_000_020))
    pol = registry.for_env(registry.make_policy("hinf-comfort"), FULL_CAR_ENV_ID, "hinf-comfort")
    assert pol.name == "hinf-comfort-fullcar" and pol.policy.continuous["params"]["comfort_gain"] == 1.95
    for c in view.conditions:
        recs = evaluate_policy(pol, seeds, {**c.as_dict(), "duration_s": 60.0})
        fl = np.array([r["fl_comfort_improvement_pct"] for r in recs])
        assert fl.mean() >= 0.0, (c.id, fl.mean())
        if c.id == "nominal":
            quarter = evaluate_policy(PerCorner(hinf.HinfComfortPolicy()), seeds, {**c.as_dict(), "duration_s": 60.0})
            d_c = fl - np.array([r["fl_comfort_improvement_pct"] for r in quarter])
            d_rh = np.array([r["fl_road_holding_improvement_pct"] for r in recs]) - np.array(
                [r["fl_road_holding_improvement_pct"] for r in quarter])
            assert np.all(d_c > 0.0) and np.all(d_rh < 0.0)
