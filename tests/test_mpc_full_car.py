"""``mpc-fullcar`` (issue 13, the full car's ``mpc``): numbers that could be wrong.

* without an active bound the first move is ``lqg-fullcar``'s LQR move on the same Kalman estimate (the QP's
  algebra to 1e-8, through OSQP at tight tolerances to 1e-6);
* with active bounds every predicted command of every corner is inside the box and OSQP's plan is the exact
  (active-set) solution; a warm-started solve equals a cold one to the solver's tolerance;
* bad settings raise an error naming the field and the value; the names route (``mpc`` on ``AeroFullCar-v0`` is
  ``mpc-fullcar``, the quarter car's at every corner ``mpc-per-corner``); ``check_config`` re-designs;
* it beats ``lqg`` (``lqg-fullcar``) on the corner mean on every road of a small set.
"""

from __future__ import annotations

import numpy as np
import pytest

from aero_env import FULL_CAR_ENV_ID
from aero_env.evaluation import add_corner_means, evaluate_policy
from baselines.lqg_full_car import FullCarLQGPolicy
from baselines.mpc_full_car import FullCarMPCPolicy, MPCPerCornerPolicy
from baselines.qp import BoxQPSolver, kkt_box_solve, unconstrained_solution


def _obs(rng, n, size):
    """(n, 35) observations whose tyre deflections (entries 0, 8, 16, 24) are ``size`` x N(0, 1) (scaled units)."""
    obs = np.zeros((n, 35))
    obs[:, [0, 8, 16, 24]] = size * rng.standard_normal((n, 4))
    return obs


@pytest.mark.parametrize("horizon", [1, 10])
def test_unconstrained_first_move_is_lqg_fullcars_lqr_move(horizon):
    mpc = FullCarMPCPolicy(horizon=horizon, eps_abs=1e-10, eps_rel=1e-10)
    lqg = FullCarLQGPolicy()
    rng = np.random.default_rng(0)
    obs = _obs(rng, 3, 0.02)
    xf = mpc._estimate(obs, np.zeros((3, mpc.n)))
    np.testing.assert_array_equal(xf, lqg._estimate(obs, np.zeros((3, lqg.n))))  # the same filter
    lqr = -(xf @ lqg.K.T)
    assert 0.0 < np.abs(lqr).max() < 0.5  # no bound active
    U = unconstrained_solution(mpc.qp, (xf / mpc.qp.d) @ mpc.qp.F.T)
    np.testing.assert_allclose(U[:, :4], lqr, rtol=1e-8, atol=1e-8 * np.abs(lqr).max())
    a, (xp, plans, _) = mpc.predict(obs, episode_start=np.ones(3, bool))
    a_lqg, xp_lqg = lqg.predict(obs, episode_start=np.ones(3, bool))
    np.testing.assert_allclose(a, a_lqg, atol=1e-6)
    np.testing.assert_allclose(plans, U, atol=1e-6)
    np.testing.assert_allclose(xp, xp_lqg, rtol=1e-5, atol=1e-6 * np.abs(xp_lqg).max())


def test_active_bounds_plans_in_the_box_and_exact():
    mpc = FullCarMPCPolicy(horizon=6, eps_abs=1e-9, eps_rel=1e-9)
    rng = np.random.default_rng(1)
    obs = _obs(rng, 4, 3.0)
    a, (_, plans, _) = mpc.predict(obs, episode_start=np.ones(4, bool))
    assert plans.shape == (4, 24) and a.shape == (4, 4) and a.dtype == np.float32
    assert np.all(np.abs(plans) <= 1.0) and np.sum(np.abs(plans) > 1.0 - 1e-6) >= 4  # some bounds active
    xf = mpc._estimate(obs, np.zeros((4, mpc.n)))
    q = (xf / mpc.qp.d) @ mpc.qp.F.T
    assert np.abs(unconstrained_solution(mpc.qp, q)).max() > 1.5  # the unconstrained plan leaves the box
    for i in range(4):
        np.testing.assert_allclose(plans[i], kkt_box_solve(mpc.qp.H, q[i]), atol=1e-5)
    np.testing.assert_array_equal(a, plans[:, :4].astype(np.float32))


@pytest.mark.parametrize("rti", [False, True])
def test_warm_start_gives_the_cold_start_solution(rti):
    from baselines.qp import shifted
    from baselines.rti_full_car import linearised_qp

    eps = 1e-6
    mpc = FullCarMPCPolicy(eps_abs=eps, eps_rel=eps, rti=rti, timing=True)
    rng = np.random.default_rng(2)
    state, start = None, np.ones(2, bool)
    for _ in range(30):  # a trajectory of saturating measurements: the warm start is the previous plan shifted
        _, state = mpc.predict(_obs(rng, 2, 1.5), state=state, episode_start=start)
        start = np.zeros(2, bool)
    xp, plans, duals = state
    obs = _obs(rng, 2, 1.5)
    _, (_, warm, _) = mpc.predict(obs, state=state, episode_start=start)
    xf = mpc._estimate(obs, xp)
    if rti:  # this step's QP: linearised along the previous plan shifted one step
        H, q = linearised_qp(mpc.linearisation, xf, shifted(plans, 4))
    else:
        H, q = np.broadcast_to(mpc.qp.H, (2,) + mpc.qp.H.shape), (xf / mpc.qp.d) @ mpc.qp.F.T
    for i in range(2):
        cold, _ = BoxQPSolver(H[i], eps, eps).solve(q[i])
        np.testing.assert_allclose(warm[i], cold, atol=50 * eps)
        np.testing.assert_allclose(warm[i], kkt_box_solve(H[i], q[i]), atol=50 * eps)
    assert np.all(np.abs(warm) <= 1.0)
    assert np.any(np.abs(warm) > 1.0 - 1e-6)


def test_episode_start_and_single_observation():
    mpc = FullCarMPCPolicy(eps_abs=1e-9, eps_rel=1e-9)  # (equal to the solver's tolerance: OSQP after a Hessian
    # update depends on its history at that level)
    rng = np.random.default_rng(3)
    obs = _obs(rng, 3, 0.2)
    a, s = mpc.predict(obs, episode_start=np.ones(3, bool))
    a1, _ = mpc.predict(obs[1])
    assert a1.shape == (4,) and np.allclose(a1, a[1], atol=1e-6)
    a2, _ = mpc.predict(obs, state=s, episode_start=np.array([False, True, False]))
    assert np.allclose(a2[1], a[1], atol=1e-6) and not np.allclose(a2[0], a[0], atol=1e-3)


@pytest.mark.parametrize("field, value", [("horizon", 0), ("horizon", -3), ("horizon", 2.5), ("horizon", True),
                                          ("effort_weight", 0.0), ("eps_abs", -1e-4), ("eps_rel", float("nan"))])
def test_bad_settings_name_the_field_and_value(field, value):
    with pytest.raises(ValueError, match=rf"{field} .*{value!r}"):
        FullCarMPCPolicy(**{field: value})


def test_routing_and_per_condition_design():
    from aero_bench.registry import for_env, make_policy
    from aero_env.config import make_config
    from aero_env.policy import PerCorner
    from baselines.mpc import MPCPolicy

    full = for_env(make_policy("mpc"), FULL_CAR_ENV_ID, "mpc")
    assert isinstance(full, FullCarMPCPolicy) and full.name == "mpc-fullcar" and full.env_id == FULL_CAR_ENV_ID
    assert for_env(make_policy("mpc", control_hz=500.0), FULL_CAR_ENV_ID, "mpc").control_hz == 500.0
    per = make_policy("mpc-per-corner")
    assert isinstance(per, (PerCorner, MPCPerCornerPolicy)) and isinstance(per.policy, MPCPolicy)
    assert per.name == "mpc-per-corner" and per.env_id == FULL_CAR_ENV_ID
    assert type(make_policy("mpc")) is MPCPolicy  # the quarter car keeps its own
    p = FullCarMPCPolicy(horizon=4)
    p.check_config(make_config(vehicle="full_car", speed_kmh=150.0))
    assert p.n == 70 and p.qp.H.shape == (16, 16) and p.qp.Phi.shape == (70, 70)
    ref = FullCarLQGPolicy(speed_kmh=150.0)
    # the same Riccati design by two code paths (the QP's DARE on the scaled model, lqg's on the unscaled one); gains
    # reach 3e8 at 150 km/h, and a fresh clone's CI saw 2.7e-9 relative on 7 of 280 entries (1e-10 locally)
    np.testing.assert_allclose(p.qp.K / p.qp.d[None, :], ref.K, rtol=1e-7, atol=1e-12 * np.abs(ref.K).max())
    with pytest.raises(ValueError, match="full_car"):
        p.check_config(make_config())


def test_beats_lqg_on_every_road():
    seeds, kw = [1000, 1001, 1002], {"duration_s": 8.0}
    lqg = add_corner_means(evaluate_policy(FullCarLQGPolicy(), seeds, kw))
    mpc = add_corner_means(evaluate_policy(FullCarMPCPolicy(), seeds, kw))

    def diff(key):
        return np.array([m[key] - r[key] for m, r in zip(mpc, lqg, strict=True)])

    # measured when written (seeds 1000-1002, 8 s; lqg corner mean +15.52, +15.27, +15.22 %): corner mean
    # +0.356, +0.426, +0.351 points, front left +0.074, +0.287, +0.107 (the bar is on the leaderboard's
    # roads: docs/references.md)
    assert np.all(diff("corner_mean_road_holding_improvement_pct") > 0.2)
    assert np.all(diff("fl_road_holding_improvement_pct") > 0.03)


# --- the lift curve by real-time iteration (rti=True, baselines/rti_full_car.py) ---

@pytest.fixture(scope="module")
def rti_policy():
    return FullCarMPCPolicy(horizon=6, rti=True)


def test_rti_at_rest_is_the_linear_qp(rti_policy):
    from baselines.rti_full_car import linearised_qp

    p, r = rti_policy, rti_policy.linearisation
    x0 = np.random.default_rng(4).standard_normal((2, p.n)) * p.qp.d * 0.1
    x0[:, r.chain] = 0.0  # the chains at rest, a zero plan: no residual, no slope
    H, q = linearised_qp(r, x0, np.zeros((2, 24)))
    np.testing.assert_allclose(H, np.broadcast_to(p.qp.H, H.shape), rtol=0, atol=1e-10 * np.abs(p.qp.H).max())
    q_lin = (x0 / p.qp.d) @ p.qp.F.T
    np.testing.assert_allclose(q, q_lin, rtol=0, atol=1e-10 * np.abs(q_lin).max())


def test_rti_gradient_is_that_of_the_cost_predicted_with_the_lift_curve(rti_policy):
    from baselines.rti_full_car import linearised_qp, residual_increment

    p, r = rti_policy, rti_policy.linearisation
    rng = np.random.default_rng(5)
    x0 = rng.standard_normal((1, p.n)) * p.qp.d * 0.5
    guess = np.clip(rng.standard_normal((1, 24)) * 0.8, -1.0, 1.0)
    H, q = linearised_qp(r, x0, guess)
    Phi, Gam, d, N = p.Phi, p.Gam, p.qp.d, p.horizon

    def cost(U):  # the nonlinear prediction: the linear model plus the four corners' residual lift
        x, J = x0.copy(), 0.0
        for j in range(N):
            u = U[None, 4 * j:4 * j + 4]
            x = x @ Phi.T + u @ Gam.T + residual_increment(r, x, u)
            xs = x[0] / d
            J += xs @ (p.qp.P if j == N - 1 else p.qp.Q) @ xs + p.qp.rho * float(np.sum(u * u))
        return J

    h, eye = 1e-6, np.eye(24)
    fd = np.array([(cost(guess[0] + h * eye[k]) - cost(guess[0] - h * eye[k])) / (2 * h) for k in range(24)])
    np.testing.assert_allclose(H[0] @ guess[0] + q[0], fd, rtol=0, atol=1e-4 * np.abs(fd).max())
    lin = (x0 / d) @ p.qp.F.T + guess @ p.qp.H  # the linear QP's gradient: differs (the lift saturates)
    assert np.abs(lin[0] - fd).max() > 1e-2 * np.abs(fd).max()


def test_rti_prediction_is_the_simulators_step(rti_policy):
    from aero_env.config import make_config
    from aero_env.privileged import road_preview
    from aero_env.vector_env import AeroQuarterCarVectorEnv
    from baselines.rti_full_car import residual_increment

    p, r = rti_policy, rti_policy.linearisation
    env = AeroQuarterCarVectorEnv(num_envs=2, config=make_config(vehicle="full_car", duration_s=0.5),
                                  metrics="welch", backend="numpy")
    env.reset(seed=[7, 8])
    idx = p.gains["dm"]["states"]
    pv = road_preview(env.core).increments[:, :, idx]
    rng = np.random.default_rng(6)
    miss = 0.0  # the linear prediction's largest error relative to the tolerance
    for t in range(40):  # commands at and near the stop: the lift curve's flat part
        a = np.clip(rng.choice([-1.0, 1.0], size=(2, 4)) * rng.uniform(0.6, 1.2, size=(2, 4)), -1.0, 1.0)
        a = a.astype(np.float32).astype(float)  # what the environment is given
        x = env.core.x[:, idx].copy()
        env.step(a.astype(np.float32))
        want = env.core.x[:, idx]
        linear = x @ p.Phi.T + a @ p.Gam.T + pv[:, t]
        np.testing.assert_allclose(linear + residual_increment(r, x, a), want, rtol=1e-9,
                                   atol=1e-11 * np.abs(want).max())
        miss = max(miss, float(np.max(np.abs(linear - want) / (1e-9 * np.abs(want) + 1e-11 * np.abs(want).max()))))
    assert miss > 1e3
