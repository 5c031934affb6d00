"""Classical baselines (issue 3): H-infinity, LQR/LQG, semi-active references, their analysis."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import aero_env  # noqa: F401  (registers the env ids)
from aero_env.evaluation import evaluate_policy, summarize
from baselines import analysis, hinf, lqg
from baselines.policies import known_policies, make_policy

DOC = Path(__file__).resolve().parent.parent / "docs" / "baselines.md"
LINEAR = ("hinf-paper", "hinf-wheelhop", "hinf-comfort", "lqr", "lqg")
NOMINAL_SEEDS = list(range(1000, 1005))


@pytest.fixture(scope="module")
def nominal():
    """Nominal-condition summaries (5 seeds x 60 s, the defaults of `aero-bench evaluate`)."""
    out = {}
    for name in ("hinf-wheelhop", "lqr", "lqg", "damper-passive", "sky-hook", "ground-hook"):
        out[name] = summarize(evaluate_policy(make_policy(name), NOMINAL_SEEDS, {"duration_s": 60.0}))
    return out


# ---------------------------------------------------------------------------------------- registry


def test_unknown_policy_lists_the_known_ones():
    with pytest.raises(ValueError) as exc:
        make_policy("hinf-nope")
    msg = str(exc.value)
    for name in ("passive", "hinf-paper", "hinf-wheelhop", "lqr", "lqg", "sky-hook", "ground-hook", "damper-passive"):
        assert name in msg
    assert set(LINEAR) <= set(known_policies())


def test_cli_evaluate_accepts_every_name(capsys):
    from aero_bench.cli import main

    names = known_policies()
    argv = ["evaluate", "--seeds", "1", "--duration-s", "2"]
    for n in names:
        argv += ["--policy", n]
    assert main(argv) == 0
    table = capsys.readouterr().out
    for n in names:
        assert f"| {n} |" in table
    assert main(["evaluate", "--policy", "nope"]) == 2
    assert "known policies" in capsys.readouterr().err


def test_rate_mismatch_is_refused_and_rebuild_works():
    for name in LINEAR:
        with pytest.raises(ValueError, match=r"control_hz=200.*control_hz=500"):
            evaluate_policy(make_policy(name), [0], {"control_hz": 500.0, "duration_s": 1.0})
    # re-discretised / re-designed for the env's rate: accepted and still a stabilising loop
    for name in ("hinf-wheelhop", "lqg"):
        pol = make_policy(name, control_hz=500.0)
        assert pol.control_hz == 500.0
        assert analysis.spectral_radius(pol) < 1.0
        rec = evaluate_policy(pol, [0], {"control_hz": 500.0, "duration_s": 2.0})
        assert np.isfinite(rec[0]["J_RH"])


def test_policy_batch_and_per_car_state_reset():
    pol = make_policy("hinf-wheelhop")
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(3, 8)).astype(np.float32)
    a1, s1 = pol.predict(obs, state=None, episode_start=np.ones(3, bool))
    a2, s2 = pol.predict(obs, state=s1, episode_start=np.array([False, True, False]))
    assert a1.shape == (3, 1) and s1.shape == (3, pol.order)
    # car 1 was reset: same action as from a zero state; the others carry their state
    assert a2[1, 0] == pytest.approx(a1[1, 0])
    assert not np.allclose(a2[[0, 2]], a1[[0, 2]])
    single, _ = pol.predict(obs[0], state=None, episode_start=np.array([True]))
    assert single.shape == (1,) and single[0] == pytest.approx(a1[0, 0])
    # the LQG filter too
    q = make_policy("lqg")
    b1, t1 = q.predict(obs, episode_start=np.ones(3, bool))
    b2, _ = q.predict(obs, state=t1, episode_start=np.array([True, False, False]))
    assert b2[0, 0] == pytest.approx(b1[0, 0]) and b2[1, 0] != pytest.approx(b1[1, 0])


# ---------------------------------------------------------------------------------------- linear loops


@pytest.mark.parametrize("name", LINEAR)
def test_controller_stabilises_the_linear_closed_loop(name):
    pol = make_policy(name)
    rho = analysis.spectral_radius(pol)
    assert rho < 1.0 - 1e-7, f"{name}: sampled closed loop spectral radius {rho}"
    if name.startswith("hinf"):
        K = hinf.load_controller(name)
        assert hinf.closed_loop_poles(K).real.max() < 0.0
        # a stable controller (no windup divergence under saturation)
        assert np.linalg.eigvals(K["A"]).real.max() < 0.0
        assert np.abs(np.linalg.eigvals(pol.Ad)).max() < 1.0


def _doc_hinf_rows() -> dict[str, list[float]]:
    text = DOC.read_text()
    rows = {}
    for name in hinf.known_designs():
        m = re.search(rf"^\| {re.escape(name)} \| (\d+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|", text, re.M)
        assert m, f"no H-infinity row for {name} in {DOC}"
        rows[name] = [float(g) for g in m.groups()]
    return rows


def test_gamma_and_weighted_norms_are_what_the_docs_say():
    rows = _doc_hinf_rows()
    for name in hinf.known_designs():
        K = hinf.load_controller(name)
        fresh = hinf.weighted_norms(name, K, K["params"])
        assert fresh["norm_W1S"] == pytest.approx(K["norm_W1S"], rel=1e-9)
        assert fresh["norm_W2KS"] == pytest.approx(K["norm_W2KS"], rel=1e-9)
        # the achieved gamma bounds the stacked weighted norm (and equals it: it is measured)
        assert fresh["norm_stack"] <= K["gamma"] * (1 + 1e-9)
        order, gamma, gamma_min, n1, n2 = rows[name]
        assert order == K["order"]
        assert gamma == pytest.approx(K["gamma"], abs=6e-5)
        assert gamma_min == pytest.approx(K["gamma_min"], abs=6e-5)
        assert n1 == pytest.approx(fresh["norm_W1S"], abs=6e-5)
        assert n2 == pytest.approx(fresh["norm_W2KS"], abs=6e-5)
    # the printed requirement ||W_s S|| <= 1 is met by R = 0 (S = 1): |W_s| <= 1 everywhere
    f = np.logspace(-4, 3, 20000)
    ws = np.abs(hinf._tf_response(hinf.paper_weight_ws(), f))
    assert ws.max() <= 1.0 and 0.85 < ws[(f > 1) & (f < 20)].min() < 0.87
    # the paper's reading is (nearly) degenerate, the wheel-hop design is not
    assert rows["hinf-paper"][1] > 1.0
    assert rows["hinf-wheelhop"][1] < 0.95


def test_stored_matrices_match_a_fresh_synthesis():
    pytest.importorskip("slycot")
    from baselines.synthesize import compare

    for name in hinf.known_designs():
        stored = hinf.load_controller(name)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            fresh = hinf.synthesize(name)
        assert fresh["order"] == stored["order"]
        # (the optimal gamma to 1e-7: slycot's iteration ends 3e-8 apart on OpenBLAS's Haswell and SkylakeX kernels)
        assert fresh["gamma"] == pytest.approx(stored["gamma"], rel=1e-7)
        assert compare(stored, fresh) < 1e-6
        aligned = _state_signs_aligned(fresh, stored)
        for k in "ABCD":
            np.testing.assert_allclose(aligned[k], stored[k], rtol=1e-7, atol=1e-9 * np.abs(stored[k]).max())


def _state_signs_aligned(fresh: dict, stored: dict) -> dict:
    """``fresh`` under the state sign flips diag(s), s = +-1, that match its B and C to ``stored``'s.

    A realisation is unique only up to a similarity: slycot's may flip a state's sign with the BLAS kernels (seen
    on OpenBLAS's Haswell kernels against SkylakeX's, state 15 of a design), the same controller."""
    B, C = np.asarray(fresh["B"]), np.asarray(fresh["C"])
    ref = np.hstack([np.asarray(stored["B"]), np.asarray(stored["C"]).T])
    s = np.where(np.einsum("ij,ij->i", np.hstack([B, C.T]), ref) < 0.0, -1.0, 1.0)
    return {"A": s[:, None] * np.asarray(fresh["A"]) * s[None, :], "B": s[:, None] * B, "C": C * s[None, :],
            "D": np.asarray(fresh["D"])}


@pytest.mark.parametrize("name", LINEAR)
def test_unsaturated_simulation_matches_linear_theory(name):
    """Simulated J_RH, J_C (H2 reading) vs the sampled closed loop's transfer functions.

    Tolerance: the Welch indexes of 6 episodes x 60 s scatter by a 95 % half-width of
    ~0.0005 (J_RH) and ~0.001-0.002 (J_C) -- the same road drives the car and its twin, so
    the ratio is far tighter than either spectrum; the prediction is the expected Welch
    estimate, so only that scatter (x 4) plus a small allowance for the ratio of
    expectations and the residual cubic-lift / float32 effects (0.002, 0.004) remains.
    """
    pol = make_policy(name)
    pred = analysis.predicted_indices(pol)
    iri = 0.003 if name == "hinf-paper" else 0.03  # hinf-paper's high-frequency gain saturates even at IRI 0.3
    s = summarize(evaluate_policy(pol, list(range(6)), {"duration_s": 60.0, "iri": iri}))
    assert s["alpha_saturation_fraction"] < 1e-3
    assert abs(s["J_RH"] - pred["J_RH"]) < 4 * s["J_RH_ci95"] + 0.002, (s["J_RH"], s["J_RH_ci95"], pred)
    assert abs(s["J_C"] - pred["J_C"]) < 4 * s["J_C_ci95"] + 0.004, (s["J_C"], s["J_C_ci95"], pred)
    # and the controller does something: linear theory predicts better road holding (hinf-comfort's
    # comfort bound leaves it ~5 %, docs/baselines.md)
    assert pred["J_RH"] < (0.96 if name == "hinf-comfort" else 0.9)


# ---------------------------------------------------------------------------------------- nominal


def test_hinf_wheelhop_improves_road_holding_without_costing_comfort(nominal):
    s = nominal["hinf-wheelhop"]
    assert s["road_holding_improvement_pct"] > 4.0
    assert s["comfort_improvement_pct"] > -1.0
    assert s["alpha_saturation_fraction"] < 0.5  # not saturated most of the time


def test_lqr_is_at_least_as_good_as_lqg(nominal):
    assert nominal["lqr"]["J_RH"] <= nominal["lqg"]["J_RH"]
    assert nominal["lqg"]["road_holding_improvement_pct"] > nominal["hinf-wheelhop"]["road_holding_improvement_pct"]


def test_semi_active_references_trade_comfort_for_road_holding(nominal):
    passive = nominal["damper-passive"]
    assert passive["J_RH"] == pytest.approx(1.0, abs=1e-6)  # c = 2500 is the twin (float32 action)
    sky, ground = nominal["sky-hook"], nominal["ground-hook"]
    assert sky["comfort_improvement_pct"] > 10.0 and sky["road_holding_improvement_pct"] < -10.0
    assert ground["road_holding_improvement_pct"] > 5.0 and ground["comfort_improvement_pct"] < -10.0


# ---------------------------------------------------------------------------------------- damper env


def test_damper_env_with_constant_c_is_the_linear_car():
    """The sub-stepped damper force reproduces the linear quarter car with that damper."""
    from aero_env.linear_model import quarter_car
    from aero_env.params import QuarterCarParams

    f = np.linspace(0.01, 20.0, 4000)

    def integral(c):
        q = quarter_car(QuarterCarParams(damping=c))
        return np.trapezoid(np.abs(q.frequency_response("tire_deflection", "road_height", f)) ** 2, f)

    for c in (1500.0, 5000.0):
        s = summarize(evaluate_policy(make_policy("damper-passive", c=c), list(range(4)), {"duration_s": 30.0}))
        pred = integral(c) / integral(2500.0)
        assert s["J_RH"] == pytest.approx(pred, rel=0.01), (c, s["J_RH"], pred)


def test_damper_env_registered_and_gym_api():
    env = gym.make("AeroQuarterCarDamper-v0", duration_s=1.0, damper={"c_min": 400.0, "c_max": 5000.0})
    obs, _ = env.reset(seed=3)
    assert obs.shape == (8,)
    total = 0
    for _ in range(200):
        obs, r, term, trunc, info = env.step(np.array([0.3], dtype=np.float32))
        total += 1
        if trunc:
            break
    assert trunc and total == 200 and "metrics" in info
    assert info["damper_coefficient"] == pytest.approx(400.0 + 0.65 * 4600.0)
    with pytest.raises(ValueError):
        gym.make("AeroQuarterCarDamper-v0", damper={"c_min": 3000.0, "c_max": 1000.0})
    # a damper policy refuses the airfoil env and vice versa
    with pytest.raises(ValueError, match="damper"):
        make_policy("sky-hook").check_config(aero_env.config.make_config(observation="full_state"))


def test_lq_design_is_the_benchmark_objective():
    """The LQ cost is the reward's road-holding signal: the unsaturated lqr loop's mean square
    of y_rh (Lyapunov) is below the passive one, and the gain is the discrete Riccati gain."""
    import scipy.linalg

    pol = make_policy("lqr")
    m = pol.model
    Acl = m["Phi"] - np.outer(m["Gam"], pol.K)
    P = scipy.linalg.solve_discrete_lyapunov(Acl, m["Qw"])
    ratio = float(m["c_rh"] @ P @ m["c_rh"]) / m["rh_norm"]
    assert 0.5 < ratio < 0.9
    assert lqg.EFFORT_WEIGHT == pytest.approx(pol.effort_weight)
    assert math.isclose(m["alpha_max"], math.radians(15.0))
