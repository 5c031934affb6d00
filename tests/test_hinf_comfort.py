"""``hinf-comfort`` (issue 13): the comfort ratio T_c = H2CL / H2OL, the shipped design's frequency-domain
bound, its re-synthesis, a short run of its comfort, and the trade-off tooling."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from baselines import comfort_tradeoff as ct
from baselines import hinf


@pytest.mark.parametrize("name", hinf.known_designs())
def test_comfort_ratio_is_eq16_over_the_open_loop(name):
    """1 - G3 R S (the wheel's total force, :func:`hinf.comfort_plant_ss`) equals eq. (16) / H2OL."""
    K = hinf.load_controller(name)
    f = np.logspace(-2, 2, 400)
    d = hinf.closed_loop_responses(K, f)
    np.testing.assert_allclose(hinf.comfort_ratio(K, f), d["H2CL"] / d["H2OL"], rtol=1e-9, atol=1e-12)
    # with no controller the closed loop is the open loop
    zero = {"A": np.zeros((1, 1)) - 1.0, "B": np.zeros((1, 1)), "C": np.zeros((1, 1)), "D": np.zeros((1, 1))}
    np.testing.assert_allclose(hinf.comfort_ratio(zero, f), 1.0, atol=1e-15)


def test_hinf_comfort_bounds_the_closed_loop_chassis_acceleration():
    """The property the shipped design satisfies: |W3 T_c| <= gamma at every frequency, W3 = g H2OL HP, i.e.
    |H2CL(j w)| <= gamma / (g |HP(j w)|) (eq. 16; <= sqrt2 gamma / g from the 3 Hz corner up); and what it
    does not: Fig. 7's literal |H2CL| <= |H2OL| over all of 0-20 Hz."""
    K = hinf.load_controller("hinf-comfort")
    p = K["params"]
    assert p["comfort_gain"] == hinf.COMFORT_GAIN and p["hp_hz"] == 3.0
    f = np.logspace(-3, 3, 60001)
    d = hinf.closed_loop_responses(K, f)
    wh = 2.0 * math.pi * p["hp_hz"]
    s = 2j * math.pi * f
    hp = np.abs(s**2 / (s**2 + math.sqrt(2.0) * wh * s + wh**2))
    h2cl = np.abs(d["H2CL"])
    assert (h2cl * p["comfort_gain"] * hp).max() <= K["gamma"] * (1.0 + 1e-6)
    above = (f >= p["hp_hz"]) & (f <= 20.0)
    assert h2cl[above].max() <= math.sqrt(2.0) * K["gamma"] / p["comfort_gain"]
    # the weight is eq. (3)'s H2OL times HP: the bound is the synthesis' own row
    w3 = np.abs(hinf._tf_response(hinf.DESIGNS["hinf-comfort"].w3(p), f))
    np.testing.assert_allclose(w3, p["comfort_gain"] * hp * np.abs(d["H2OL"]), rtol=1e-6)
    assert K["norm_W3Tc"] == pytest.approx(hinf.weighted_norms("hinf-comfort", K)["norm_W3Tc"], rel=1e-9)
    band = f <= 20.0
    assert (h2cl / np.abs(d["H2OL"]))[band].max() > 1.0  # the literal reading is not met (docs/baselines.md)


def test_hinf_comfort_stored_is_a_fresh_synthesis():
    pytest.importorskip("slycot")
    from baselines.synthesize import compare

    stored = hinf.load_controller("hinf-comfort")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        fresh = hinf.synthesize(ct.family_design(ct.SHIPPED_FAMILY, hinf.COMFORT_GAIN))
    assert fresh["params"] == stored["params"]
    assert fresh["gamma"] == pytest.approx(stored["gamma"], rel=1e-9)
    assert compare(stored, fresh) < 1e-6


def test_hinf_comfort_keeps_comfort_in_a_short_run():
    """Simulation with saturation, IRI 2 m/km (a grid condition), road seeds 1000..1004 x 20 s: comfort >= 0,
    and road holding improved (+7.6 % and +0.06 % when written)."""
    K = hinf.load_controller("hinf-comfort")
    s = ct.evaluate_controller(K, list(range(1000, 1005)), {"speed_kmh": 200.0, "iri": 2.0, "airfoil_area": 0.1,
                                                            "duration_s": 20.0})
    assert s["comfort_improvement_pct"] >= 0.0, s["comfort_improvement_pct"]
    assert s["road_holding_improvement_pct"] > 5.0


def test_grid_is_suite_v1_and_tables_layout():
    from aero_bench.leaderboard.suite import load_suite

    suite = load_suite("v1")
    mine = sorted(tuple(c.values()) for _, c in ct.grid_conditions())
    theirs = sorted((c.speed_kmh, c.iri, c.airfoil_area) for c in suite.conditions)
    assert mine == theirs and len(mine) == 7
    # the RMS distance of the paper's own numbers to themselves is 0, and the layout has the nine rows
    lab = {lab: c for lab, c in ct.grid_conditions()}
    from aero_env.paper_results import PAPER_TABLES

    paper = {}
    for t in ct.TABLES:
        for v, (rh, cf, _) in PAPER_TABLES[t]["rows"].items():
            cond = {**ct.PAPER_NOMINAL, PAPER_TABLES[t]["vary"]: float(v)}
            name = next(k for k, c in lab.items() if c == cond)
            paper[name] = {"road_holding_improvement_pct": rh, "comfort_improvement_pct": cf}
    rows = ct.tables_rows(paper)
    assert len(rows) == 9 and ct.rms_distance(rows) == (0.0, 0.0)
    shifted = {k: {kk: vv + 1.0 for kk, vv in v.items()} for k, v in paper.items()}
    assert ct.rms_distance(ct.tables_rows(shifted)) == pytest.approx((1.0, 1.0))


def test_paper_point_position_on_a_curve():
    rows = [{"nominal": {"road_holding_improvement_pct": rh, "comfort_improvement_pct": c}}
            for rh, c in ((8.0, -1.0), (6.0, 0.0), (2.0, 2.0))]
    rh_at_c, c_at_rh = ct.paper_point_position(rows)
    assert rh_at_c == pytest.approx(6.0 + (2.0 - 6.0) * ct.PAPER_POINT[1] / 2.0)
    assert c_at_rh == pytest.approx(-1.0 + (8.0 - ct.PAPER_POINT[0]) / 2.0)
