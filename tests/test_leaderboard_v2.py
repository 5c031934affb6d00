"""The leaderboard's suite v2 (issue 12): the paper's grid on the quarter car and on the full car.

A tiny two-vehicle suite (2 conditions x 2 seeds x 2 s per vehicle) runs both vehicles: each gets
its ranking, score, figures and the paper's layout (Tables V-VII, Tables II-IV with the paper's
full-car numbers); the quarter car's numbers are those of the same conditions in a one-vehicle
(suite v1) file; the cache keeps the vehicles apart; schema errors name the field.
"""

from __future__ import annotations

import copy
import csv
import json

import numpy as np
import pytest
import yaml

from aero_bench import leaderboard as lb
from aero_env import FULL_CAR_ENV_ID
from leaderboard_helpers import TINY, write_suite

CONDS = copy.deepcopy(TINY["conditions"])  # slow (150 km/h), nominal (200 km/h)
TINY2 = {
    "version": 902,
    "name": "tiny-two-vehicles",
    "description": "two conditions, two roads, two seconds, two vehicles",
    **{k: copy.deepcopy(TINY[k]) for k in ("env", "seeds", "quick")},  # (the quarter-car tiny suite's)
    "reference_policy": "hinf-wheelhop",
    "vehicles": [
        {"id": "quarter_car", "env_id": "AeroQuarterCar-v0", "conditions": copy.deepcopy(CONDS),
         "tables": [{"id": "speed", "paper_table": "V", "vary": "speed_kmh", "conditions": ["slow", "nominal"]}]},
        {"id": "full_car", "env_id": "AeroFullCar-v0", "conditions": copy.deepcopy(CONDS),
         "tables": [{"id": "speed", "paper_table": "II", "vary": "speed_kmh", "conditions": ["slow", "nominal"]}]},
    ],
}


# ============================================================================ the registered suite
def test_suite_v2_is_registered_and_is_the_paper_grid_on_both_vehicles():
    s = lb.load_suite("v2")
    assert s.version == 2 and s.registered and s.content_hash == lb.SUITE_HASHES[2] and s.multi_vehicle
    assert [(v.id, v.env_id) for v in s.vehicles] == [("quarter_car", "AeroQuarterCar-v0"),
                                                      ("full_car", "AeroFullCar-v0")]
    v1 = lb.load_suite()
    assert lb.load_suite("v1").content_hash == v1.content_hash == lb.SUITE_HASHES[1]
    assert (s.seeds(), s.duration_s(), s.env) == (v1.seeds(), v1.duration_s(), v1.env)
    assert (s.seeds(True), s.duration_s(True)) == (v1.seeds(True), v1.duration_s(True))
    (qv, q), (fv, f) = s.views()
    # the quarter car is suite v1's grid with v1's environment keywords (so the same numbers and cache keys)
    assert q.conditions == v1.conditions and q.tables == v1.tables and q.reference_policy == "hinf-wheelhop"
    assert all(q.env_kwargs(c) == v1.env_kwargs(c) for c in v1.conditions)
    # the full car: the same seven conditions, the paper's Tables II-IV, its environment keywords
    assert [c.as_dict() for c in f.conditions] == [c.as_dict() for c in v1.conditions]
    assert [t.paper_table for t in f.tables] == ["II", "III", "IV"] and f.env_id == FULL_CAR_ENV_ID
    assert all(f.env_kwargs(c)["vehicle"] == "full_car" for c in f.conditions)
    assert f.reference_policy == "hinf-wheelhop"


def test_the_papers_full_car_numbers():
    from aero_bench.leaderboard.paper import paper_row

    assert paper_row("II", 150.0) == (5.19, 1.24, 291.0) and paper_row("II", 250.0) == (8.14, 1.79, 629.0)
    assert paper_row("III", 2.0) == (9.37, 2.13, 224.0) and paper_row("III", 5.0) == (5.64, 1.22, 477.0)
    assert paper_row("IV", 0.05) == (3.78, 0.75, 377.0) and paper_row("IV", 0.15) == (10.78, 2.26, 398.0)
    assert paper_row("II", 200.0) == paper_row("III", 3.5) == paper_row("IV", 0.1) == (7.36, 1.60, 384.0)


def test_builtin_suite_names():
    assert lb.builtin_suites()[:2] == ["v1", "v2"]
    with pytest.raises(lb.SuiteError, match="built-in suites"):
        lb.load_suite("v99")


# ============================================================================ schema
def _mutate(path: str, value):
    d = copy.deepcopy(TINY2)
    keys = path.split(".")
    cur = d
    for k in keys[:-1]:
        cur = cur[int(k)] if isinstance(cur, list) else cur[k]
    if isinstance(cur, list):
        cur[int(keys[-1])] = value
    else:
        cur[keys[-1]] = value
    return d


@pytest.mark.parametrize("path, value, field", [
    ("vehicles.1.colour", "red", "vehicles[1].colour"),                       # unknown vehicle key
    ("vehicles.1.env_id", "AeroBus-v0", "vehicles[1].env_id"),               # unknown environment
    ("vehicles.1.env_id", 3, "vehicles[1].env_id"),                          # wrong type
    ("vehicles.1.id", "quarter_car", "vehicles[1].id"),                      # duplicate vehicle
    ("vehicles.1.conditions.0.iri", "rough", "vehicles[1].conditions[0].iri"),
    ("vehicles.1.conditions.1.wind", 3.0, "vehicles[1].conditions[1].wind"),
    ("vehicles.1.conditions.0.speed_kmh", -50.0, "vehicles[1].conditions[0]"),  # impossible full car
    ("vehicles.1.tables.0.paper_table", "V", "vehicles[1].tables[0].paper_table"),  # the quarter car's table
    ("vehicles.0.tables.0.paper_table", "II", "vehicles[0].tables[0].paper_table"),  # the full car's table
    ("vehicles.1.tables.0.paper_table", "III", "vehicles[1].tables[0].paper_table"),  # Table III varies iri
    ("vehicles.1.tables.0.conditions", ["slow", "fast"], "vehicles[1].tables[0].conditions[1]"),
    ("vehicles.1.reference_policy", "", "vehicles[1].reference_policy"),
    ("vehicles", [], "vehicles"),
    ("conditions", CONDS, "conditions"),                                     # top-level grid beside vehicles
])
def test_v2_schema_errors_name_the_field(tmp_path, path, value, field):
    with pytest.raises(lb.SuiteError) as exc:
        lb.load_suite(write_suite(tmp_path, _mutate(path, value)))
    assert field in str(exc.value), str(exc.value)


def test_missing_vehicle_keys_and_a_suite_without_a_grid(tmp_path):
    d = copy.deepcopy(TINY2)
    del d["vehicles"][1]["env_id"]
    with pytest.raises(lb.SuiteError, match=r"vehicles\[1\]\.env_id: missing required key"):
        lb.load_suite(write_suite(tmp_path, d))
    d = copy.deepcopy(TINY)
    del d["conditions"]
    with pytest.raises(lb.SuiteError, match="conditions: missing required key"):
        lb.load_suite(write_suite(tmp_path, d))


def test_changed_v2_is_refused(tmp_path):
    data = yaml.safe_load((lb.DEFAULT_SUITE.parent / "suite_v2.yml").read_text())
    data["vehicles"][1]["conditions"][6]["airfoil_area"] = 0.16
    with pytest.raises(lb.SuiteError, match="version"):
        lb.load_suite(write_suite(tmp_path, data))


# ============================================================================ a run on both vehicles
def _full_car_zero_class():
    """A policy acting on AeroFullCar-v0 itself (as a full-car LQG or PPO agent will): all angles 0."""
    from baselines.policies import ClassicalPolicy

    class _FullCarZero(ClassicalPolicy):
        name = "fc-zero"
        env_id = FULL_CAR_ENV_ID

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            obs = np.asarray(observation)
            return np.zeros((*obs.shape[:-1], 4), dtype=np.float32), state

    return _FullCarZero


@pytest.fixture(scope="module")
def two_vehicles(tmp_path_factory):
    """One tiny run of both vehicles: passive, hinf-wheelhop, ground-hook (damper), lqr (full state),
    and a full-car-native policy registered for the test."""
    from baselines import policies

    mp = pytest.MonkeyPatch()
    mp.setitem(policies.POLICIES, "fc-zero", _full_car_zero_class())
    tmp = tmp_path_factory.mktemp("v2")
    logged: list[str] = []
    try:
        res = lb.run_leaderboard(suite=write_suite(tmp, TINY2), out=tmp / "out", only=True, include_shipped=False,
                                 policies=["ground-hook", "lqr", "fc-zero"], log=logged.append)
        again = lb.run_leaderboard(suite=write_suite(tmp, TINY2), out=tmp / "out", only=True,
                                   include_shipped=False, policies=["ground-hook", "lqr", "fc-zero"],
                                   log=lambda *_: None)
    finally:
        mp.undo()
    return tmp, res, again, logged


def test_both_vehicles_are_run_ranked_and_scored_apart(two_vehicles):
    _, res, _, _ = two_vehicles
    q, f = res["summary"]["quarter_car"], res["summary"]["full_car"]
    assert set(q["policies"]) == {"passive", "hinf-wheelhop", "ground-hook", "lqr"}
    assert set(f["policies"]) == {"passive", "hinf-wheelhop", "fc-zero"}  # no damper, no full-state lqr
    for s in (q, f):
        assert s["score_kind"] == "normalised" and s["reference_policy"] == "hinf-wheelhop"
        assert s["policies"]["hinf-wheelhop"]["score"]["point"] == pytest.approx(1.0)
        assert s["policies"]["passive"]["score"]["point"] == pytest.approx(0.0, abs=1e-9)  # the full car: round-off
    assert f["policies"]["fc-zero"]["score"]["point"] == pytest.approx(0.0, abs=1e-9)  # zero angles = passive
    full = [r for r in res["records"] if r["vehicle"] == "full_car"]
    assert {r["env_id"] for r in full} == {FULL_CAR_ENV_ID} and len(full) == 3 * 2 * 2
    hinf = [r for r in full if r["policy"] == "hinf-wheelhop"]
    assert all(r["road_holding_improvement_pct"] == r["fl_road_holding_improvement_pct"] for r in hinf)
    assert all(r["corner_mean_road_holding_improvement_pct"] == pytest.approx(np.mean(
        [r[f"{c}_road_holding_improvement_pct"] for c in ("fl", "fr", "rl", "rr")])) for r in hinf)
    assert "corner_mean_road_holding_improvement_pct" in f["policies"]["hinf-wheelhop"]
    assert "corner_mean_road_holding_improvement_pct" not in q["policies"]["hinf-wheelhop"]
    notes = " ".join(res["vehicles"]["full_car"].notes)
    assert "ground-hook (acts on AeroQuarterCarDamper-v0)" in notes and "lqr (observation 'full_state'" in notes
    assert "fc-zero (acts on AeroFullCar-v0)" in " ".join(res["vehicles"]["quarter_car"].notes)
    assert res["vehicles"]["full_car"].entries["hinf-wheelhop"].kind == "builtin, per corner"
    assert not res["stats"].failed


def test_both_tables_with_the_papers_numbers(two_vehicles):
    tmp, res, _, _ = two_vehicles
    out = tmp / "out"
    md = (out / "leaderboard.md").read_text()
    assert md == two_vehicles[2]["markdown"]  # the second (cached) run wrote it
    q, f = md.index("## quarter_car: `AeroQuarterCar-v0`"), md.index("## full_car: `AeroFullCar-v0`")
    quarter, full = md[q:f], md[f:]
    assert "Table V layout" in quarter and "+5.35" in quarter and "+7.41" in quarter and "Table II" not in quarter
    assert "Per policy: the paper's Table II layout" in full and "full car, front-left corner, Table II" in full
    assert "+5.19" in full and "+1.24" in full and "| 291 |" in full and "+7.36" in full and "| 384 |" in full
    assert "FL road holding %" in full and "road holding % (mean of 4 corners)" in full
    assert "#### hinf-wheelhop" in quarter and "#### hinf-wheelhop" in full and "#### ground-hook" not in full
    assert "UNREGISTERED" in md and "metric_convention = `H2`" in md
    for vid in ("quarter_car", "full_car"):
        for png in (f"tradeoff_{vid}.png", f"score_{vid}.png"):
            assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summ = json.loads((out / "summary.json").read_text())
    assert summ["vehicles"]["full_car"]["env_id"] == FULL_CAR_ENV_ID
    assert set(summ["vehicles"]["full_car"]["summary"]["policies"]) == {"passive", "hinf-wheelhop", "fc-zero"}
    with open(out / "episodes.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["vehicle"] for r in rows} == {"quarter_car", "full_car"} and len(rows) == len(res["records"])


def test_the_cache_keeps_the_vehicles_apart(two_vehicles):
    tmp, res, again, _ = two_vehicles
    files = sorted((tmp / "out" / "cache").rglob("*.json"))
    hinf = [p for p in files if p.parent.name.startswith("hinf-wheelhop@") and p.name.startswith("nominal-")]
    assert len(hinf) == 2  # one per vehicle: the environment keywords (vehicle) differ
    envs = {json.loads(p.read_text())["env_kwargs"].get("vehicle") for p in hinf}
    assert envs == {None, "full_car"}
    assert not again["stats"].computed and len(again["stats"].cached) == len(res["stats"].computed)
    key = lambda r: (r["vehicle"], r["policy"], r["condition_id"], r["seed"])  # noqa: E731
    assert {key(r): r["J_RH"] for r in again["records"]} == {key(r): r["J_RH"] for r in res["records"]}


def test_the_quarter_car_of_v2_is_the_one_vehicle_suite(two_vehicles, tmp_path):
    """Suite v1 stays reproducible: the same conditions as a one-vehicle (v1-format) suite give the
    v2 quarter car's numbers, recomputed from scratch (another output directory, no cache)."""
    _, res, _, _ = two_vehicles
    one = copy.deepcopy(TINY)
    one["reference_policy"] = "hinf-wheelhop"
    r1 = lb.run_leaderboard(suite=write_suite(tmp_path, one), out=tmp_path / "out", only=True, include_shipped=False,
                            policies=["ground-hook", "lqr"], log=lambda *_: None)
    assert "vehicle" not in r1["records"][0] and "vehicles" not in r1
    key = lambda r: (r["policy"], r["condition_id"], r["seed"])  # noqa: E731
    mine = {key(r): (r["J_RH"], r["J_C"], r["power_rms_w"]) for r in r1["records"]}
    theirs = {key(r): (r["J_RH"], r["J_C"], r["power_rms_w"]) for r in res["records"] if r["vehicle"] == "quarter_car"}
    assert mine == theirs
    assert r1["summary"]["policies"]["lqr"]["score"] == res["summary"]["quarter_car"]["policies"]["lqr"]["score"]
    assert r1["markdown"].startswith("# AeroQuarterCar-v0 leaderboard")


def test_cli_suite_by_name(tmp_path, capsys, monkeypatch):
    """``--suite v2`` names the built-in file (checked without running it: the loader is stubbed)."""
    from aero_bench.cli import main
    from aero_bench.leaderboard import command, pipeline  # (both imported before patching: command binds
    # pipeline.run_leaderboard at its import, and the patch must not become the value restored)

    seen = {}

    def fake(suite=None, **kw):
        seen["suite"] = lb.load_suite(suite)
        raise SystemExit(0)

    monkeypatch.setattr(pipeline, "run_leaderboard", fake)
    monkeypatch.setattr(command, "run_leaderboard", fake)
    with pytest.raises(SystemExit):
        main(["leaderboard", "--suite", "v2", "--out", str(tmp_path / "o")])
    assert seen["suite"].version == 2 and seen["suite"].registered
    assert pipeline.default_out(False, seen["suite"]).as_posix() == "results/leaderboard-v2"
    assert pipeline.default_out(True, lb.load_suite()).as_posix() == "results/leaderboard-quick"
