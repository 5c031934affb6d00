"""Leaderboard cache records are verified on every read (issue 11): a corrupt record is recomputed and noted.

Each corruption (NaN, missing key, changed seed, edited number without a matching hash, non-UTF-8
bytes, truncated JSON) of one cache file makes the next run recompute exactly that (policy,
condition), say so in the notes (console, ``leaderboard.md``, provenance), and end with the
numbers of a clean run.
"""

from __future__ import annotations

import copy
import json
import math
import shutil
from pathlib import Path

import pytest
import yaml

from aero_bench import leaderboard as lb
from aero_bench.leaderboard import cache
from leaderboard_helpers import TINY, write_suite

SUITE = {k: v for k, v in TINY.items() if k != "quick"} | {"version": 902, "name": "tiny-cache-test"}
POLICIES = ["random", "sky-hook"]  # + passive (the reference); sky-hook: the damper env's records


def run(tmp_path: Path, out: Path, logged: list[str] | None = None):
    suite = write_suite(tmp_path, SUITE)
    return lb.run_leaderboard(suite=suite, out=out, only=True, include_shipped=False, policies=POLICIES,
                              log=(logged.append if logged is not None else lambda *_: None))


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """A clean run: its output directory (with the cache) and its numbers."""
    tmp = tmp_path_factory.mktemp("clean")
    res = run(tmp, tmp / "out")
    return {"out": tmp / "out", "res": res}


def numbers(res) -> dict:
    keys = cache.REQUIRED_NUMBERS + ("tire_deflection_rms_m", "chassis_accel_rms_mps2")
    return {(r["policy"], r["condition_id"], r["seed"]): tuple(r[k] for k in keys) for r in res["records"]}


def scores(res) -> dict:
    return {p: s["score"]["point"] for p, s in res["summary"]["policies"].items()}


def test_a_clean_cache_is_reused_whole(tmp_path, clean, counting):
    out = tmp_path / "out"
    shutil.copytree(clean["out"], out)
    res = run(tmp_path, out)
    assert counting == [] and len(res["stats"].cached) == 3 * 2 and res["stats"].recomputed == []
    assert not [n for n in res["notes"] if "cache" in n]
    assert numbers(res) == numbers(clean["res"]) and set(scores(res)) == {"passive", "random", "sky-hook"}
    data = json.loads(next((out / "cache").rglob("nominal-*.json")).read_text())
    assert data["cache_format"] == cache.CACHE_FORMAT
    assert all(r[cache.HASH_KEY] == cache.record_hash(r) for r in data["records"].values())
    assert not any(cache.HASH_KEY in r for r in res["records"])  # outputs unchanged by the hash


def _edit_record(edit):
    def corrupt(path: Path) -> None:
        data = json.loads(path.read_text())
        edit(data["records"]["1000001"])
        path.write_text(json.dumps(data))  # NaN is written as a bare NaN token
    return corrupt


def _set(key, value):
    return lambda rec: rec.__setitem__(key, value)


CORRUPTIONS = {
    "nan": (_edit_record(_set("J_RH", math.nan)), "seed 1000001: J_RH is not finite"),
    "missing-key": (_edit_record(lambda rec: rec.pop("road_holding_improvement_pct")),
                    "seed 1000001: missing key 'road_holding_improvement_pct'"),
    "changed-seed": (_edit_record(_set("seed", 1_000_000)), "seed 1000001: seed is 1000000, the request is 1000001"),
    "edited-number": (_edit_record(_set("road_holding_improvement_pct", 99.0)),
                      "seed 1000001: content hash mismatch"),
    "non-utf8": (lambda p: p.write_bytes(b"\xff\xfe" + p.read_bytes()), "not UTF-8"),
    "truncated": (lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]), "malformed JSON"),
    "old-format": (lambda p: p.write_text(p.read_text().replace(f'"cache_format": {cache.CACHE_FORMAT}',
                                                                '"cache_format": 3')),
                   "cache format 3"),
}


@pytest.mark.parametrize("case", list(CORRUPTIONS))
def test_a_corrupt_record_is_recomputed_and_noted(tmp_path, clean, counting, case):
    corrupt, reason = CORRUPTIONS[case]
    out = tmp_path / "out"
    shutil.copytree(clean["out"], out)
    victim = next(f for f in (out / "cache").rglob("nominal-*.json") if f.parent.name.startswith("random@"))
    corrupt(victim)
    logged: list[str] = []
    res = run(tmp_path, out, logged)
    # the whole condition in one batch, as in a clean run (random's draws depend on the batch)
    assert counting == [("random", 200.0, (1_000_000, 1_000_001))]
    assert not res["stats"].failed and set(scores(res)) == {"passive", "random", "sky-hook"}
    assert numbers(res) == numbers(clean["res"]) and scores(res) == scores(clean["res"])
    notes = res["stats"].recomputed
    assert len(notes) == 1 and str(victim) in notes[0] and reason in notes[0] and "recomputed" in notes[0], notes
    assert notes[0] in res["notes"] and any(notes[0] in m for m in logged)
    assert notes[0] in (out / "leaderboard.md").read_text()
    assert notes[0] in json.loads((out / "summary.json").read_text())["provenance"]["notes"]
    # the file was rewritten (atomically, verified): the next run recomputes nothing
    counting.clear()
    again = run(tmp_path, out)
    assert counting == [] and again["stats"].recomputed == []
    assert not [p for p in victim.parent.iterdir() if p.suffix == ".tmp"]


def test_cli_exit_code_stays_zero_and_says_so(tmp_path, clean, capsys):
    from aero_bench.cli import main

    out = tmp_path / "out"
    shutil.copytree(clean["out"], out)
    victim = next(f for f in (out / "cache").rglob("slow-*.json") if f.parent.name.startswith("passive@"))
    CORRUPTIONS["nan"][0](victim)
    suite = tmp_path / "suite.yml"
    suite.write_text(yaml.safe_dump(SUITE, sort_keys=False))
    assert main(["leaderboard", "--suite", str(suite), "--out", str(out), "--only", "--no-shipped",
                 "--policy", *POLICIES]) == 0
    printed = capsys.readouterr().out
    assert "J_RH is not finite" in printed and "recomputed" in printed


def test_records_are_checked_against_the_request():
    """Unit: a record claiming another condition, policy or environment is refused."""
    suite = lb.validate_suite(copy.deepcopy(SUITE))
    cond = suite.conditions[1]
    entry = lb.resolve_policies(["random"], only=True)[-1]
    kw = suite.env_kwargs(cond)
    good = {k: 0.5 for k in cache.REQUIRED_NUMBERS}
    good.update(seed=7, condition_id=cond.id, policy_id=entry.policy_id, observation="sensors", road_model="shaped",
                env_id="AeroQuarterCar-v0", **{k: kw[k] for k in cache.ENV_FIELDS})
    good = cache._hashed(good)
    assert cache.record_problem(good, "7", entry, cond, kw) is None
    for key, value, needle in (("condition_id", "slow", "condition_id is 'slow'"),
                               ("policy_id", "other@1", "policy_id"), ("speed_kmh", 150.0, "speed_kmh is 150.0"),
                               ("duration_s", 60.0, "duration_s"),
                               ("env_id", "AeroFullCar-v0", "env_id is 'AeroFullCar-v0'"),  # another vehicle's
                               ("power_rms_w", "1.0", "not a number"),
                               ("mean_reward", math.inf, "not a number (None)"), ("seed", True, "seed is True")):
        bad = cache._hashed({**good, key: value})  # (strict JSON: an infinity reads back as null)
        assert needle in cache.record_problem(bad, "7", entry, cond, kw), (key, value)
    assert "not a JSON object" in cache.record_problem([1, 2], "7", entry, cond, kw)
    assert "no content hash" in cache.record_problem({k: v for k, v in good.items() if k != cache.HASH_KEY},
                                                     "7", entry, cond, kw)
