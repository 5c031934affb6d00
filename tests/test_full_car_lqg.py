"""``lqg`` designed on the full car (``baselines/lqg_full_car.py``).

Each test asserts a number that could be wrong: the closed loop's spectral radius, the Kalman
filter's covariance against an independent Lyapunov solve of its error dynamics, the rear road's
estimate (the preview the coupled model gives), and the evaluated road holding against the
decentralised H-infinity and the quarter car's LQG per corner.
"""

import numpy as np
import pytest
import scipy.linalg

from aero_bench.registry import for_env, make_policy
from aero_env import FULL_CAR_ENV_ID
from aero_env.evaluation import evaluate_policy
from aero_env.policy import PerCorner
from baselines import lqg_full_car as lfc

CORNERS = ("fl", "fr", "rl", "rr")


@pytest.fixture(scope="module")
def pol():
    return lfc.FullCarLQGPolicy()


def test_design_model_is_the_simulators_on_66_states(pol):
    dm = pol.gains["dm"]
    m = dm["model"]
    assert m.pade_order == 8 and m.n_states == 96 and pol.n == 66  # 14 car + 20 road + 16 aero + 16 RH
    assert dm["state_names"][14:16] == ("road_common", "road_common_lag") and dm["state_names"][-1] == "rr_rh_filter_3"
    # the gain and the filter act on all four corners: every command reads every tyre deflection
    assert pol.K.shape == (4, 66) and pol.M.shape == (66, 4)
    Dk = pol.K @ pol.M  # a_k = -Dk y_k + (terms of the prediction)
    assert np.all(np.abs(Dk) > 0)
    # symmetric car: FL and FR mirror each other (their direct gains agree)
    assert Dk[0, 0] == pytest.approx(Dk[1, 1], rel=1e-6) and Dk[2, 2] == pytest.approx(Dk[3, 3], rel=1e-6)


def test_closed_loop_is_stable(pol):
    rho = np.abs(np.linalg.eigvals(lfc.closed_loop_matrix(pol))).max()
    assert 0.9 < rho < 0.9999  # the road's slow pole (alpha_r V) stays in the loop: 1 - ~0.04 per 5 ms
    # the filter and the state feedback separately (the separation principle: their union)
    Phi, Gam, K, M, C = pol.Phi, pol.Gam, pol.K, pol.M, pol.C
    lqr = np.abs(np.linalg.eigvals(Phi - Gam @ K)).max()
    kf = np.abs(np.linalg.eigvals(Phi @ (np.eye(pol.n) - M @ C))).max()
    assert lqr < 1.0 and kf < 1.0 and max(lqr, kf) == pytest.approx(rho, rel=1e-9)


def test_kalman_covariance_is_the_stationary_error_covariance(pol):
    # the Riccati solution P (prediction error covariance) equals the stationary covariance of the
    # predictor's error e+ = Phi (I - M C) e + w - Phi M v, an independent Lyapunov solve
    g, dm = pol.gains, pol.gains["dm"]
    d = dm["scale"]
    P = g["P"] / np.outer(d, d)
    Phi = pol.Phi / d[:, None] * d[None, :]
    M, C = pol.M / d[:, None], pol.C * d[None, :]
    Qw = dm["Qw"] / np.outer(d, d) + 1e-12 * np.eye(d.size)
    Ae = Phi @ (np.eye(pol.n) - M @ C)
    Pl = scipy.linalg.solve_discrete_lyapunov(Ae, Qw + Phi @ M @ g["Rv"] @ M.T @ Phi.T)
    assert np.abs(Pl - P).max() < 1e-6 * np.abs(P).max()
    # and the Riccati equation itself
    S = C @ P @ C.T + g["Rv"]
    resid = Phi @ (P - P @ C.T @ np.linalg.solve(S, C @ P)) @ Phi.T + Qw - P
    assert np.abs(resid).max() < 1e-8 * np.abs(P).max()


def test_the_filter_previews_the_rear_road(pol):
    # one-step prediction error variance of each tyre deflection over its passive variance: the rear
    # wheels' road is known from the front tyre deflections L / V earlier (the delay chain), so the
    # rear tyre deflection is predicted 5x better than the front one (measured 0.062 and 0.317)
    g, dm = pol.gains, pol.gains["dm"]
    m = dm["model"]
    from aero_env.full_car.models import full_car_stationary_factor

    key = lfc.condition_key(lfc._nominal_config())
    L0 = full_car_stationary_factor(key[0], key[1], key[2], key[3], key[4] / 3.6, key[5])[dm["states"]]
    ratio = {}
    for c in CORNERS:
        r = m.C_out[m.out(f"{c}_tire_deflection"), dm["states"]]
        ratio[c] = (r @ g["P"] @ r) / (r @ L0 @ L0.T @ r)
    assert ratio["fl"] == pytest.approx(ratio["fr"], rel=1e-4) and ratio["rl"] == pytest.approx(ratio["rr"], rel=1e-4)
    assert 0.25 < ratio["fl"] < 0.4 and ratio["rl"] < 0.08


def test_registry_routes_lqg_on_the_full_car():
    full = for_env(make_policy("lqg"), FULL_CAR_ENV_ID, "lqg")
    assert isinstance(full, lfc.FullCarLQGPolicy) and full.env_id == FULL_CAR_ENV_ID
    assert for_env(make_policy("lqg", control_hz=500.0), FULL_CAR_ENV_ID, "lqg").control_hz == 500.0
    assert isinstance(for_env(make_policy("hinf-wheelhop"), FULL_CAR_ENV_ID, "hinf-wheelhop"), PerCorner)
    per = make_policy("lqg-per-corner")
    assert isinstance(per, PerCorner) and per.name == "lqg-per-corner" and per.control_hz == 200.0
    assert make_policy("lqg").env_id == "AeroQuarterCar-v0"  # the quarter car keeps its own


def test_predict_shapes_state_and_refusals(pol):
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(3, 35)).astype(np.float32)
    a, s = pol.predict(obs, episode_start=np.ones(3, bool))
    assert a.shape == (3, 4) and a.dtype == np.float32 and s.shape == (3, 66)
    a1, _ = pol.predict(obs[1])
    assert a1.shape == (4,) and np.allclose(a1, a[1], rtol=1e-6)
    a2, _ = pol.predict(obs, state=s, episode_start=np.array([False, True, False]))
    assert np.allclose(a2[1], a[1], rtol=1e-6) and not np.allclose(a2[0], a[0])
    with pytest.raises(ValueError, match=r"control_hz=200.*control_hz=500"):
        evaluate_policy(lfc.FullCarLQGPolicy(), [0], {"control_hz": 500.0, "duration_s": 0.5})


def test_check_config_designs_for_the_environments_condition():
    from aero_env.config import make_config

    p = lfc.FullCarLQGPolicy()
    K0 = p.K.copy()
    p.check_config(make_config(vehicle="full_car", speed_kmh=150.0, airfoil_area=0.2))
    assert p.gains["dm"]["model"].pade_order == 10 and p.n == 70  # 4 + 2 x 10 road states at 150 km/h
    assert p.K.shape == (4, 70)
    p.check_config(make_config(vehicle="full_car"))
    assert np.array_equal(p.K, K0)  # cached per configuration
    with pytest.raises(ValueError, match="full_car"):
        p.check_config(make_config())


def test_beats_decentralised_hinf_and_the_quarter_car_lqg_per_corner():
    seeds, kw = list(range(1000, 1004)), {"duration_s": 10.0}

    def corners(policy):
        recs = evaluate_policy(policy, seeds, kw)
        return {c: float(np.mean([r[f"{c}_road_holding_improvement_pct"] for r in recs])) for c in CORNERS}

    fc = corners(for_env(make_policy("lqg"), FULL_CAR_ENV_ID, "lqg"))
    hinf = corners(for_env(make_policy("hinf-wheelhop"), FULL_CAR_ENV_ID, "hinf-wheelhop"))
    per = corners(make_policy("lqg-per-corner"))
    # measured (seeds 1000-1003, 10 s): FL +9.72, hinf-wheelhop +7.42, lqg per corner +9.68;
    # rear +20.3 / +20.5 against +9.8 / +9.7 (the front road previewed through the delay chain)
    assert fc["fl"] > hinf["fl"] + 2.0 and 9.0 < fc["fl"] < 10.5
    assert fc["fl"] >= per["fl"] - 0.1
    for c in ("rl", "rr"):
        assert fc[c] > per[c] + 8.0 and fc[c] > hinf[c] + 10.0
