"""The leaderboard (issue 6): suite validation, statistics, caching/resume, outputs, agent safety.

Integration tests run a tiny suite (2 conditions x 2 seeds x 2 s) so the whole file stays fast.
"""

from __future__ import annotations

import copy
import csv
import json
import os
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from aero_bench import leaderboard as lb
from aero_env.stats import bootstrap_ci, iqm, stratified_bootstrap
from leaderboard_helpers import TINY, write_suite


# ============================================================================ suite
def test_shipped_suite_is_registered_and_is_the_paper_grid():
    s = lb.load_suite()
    assert s.version == 1 and s.registered and s.content_hash == lb.SUITE_HASHES[1]
    grid = {(c.speed_kmh, c.iri, c.airfoil_area) for c in s.conditions}
    expected = {(v, 3.5, 0.1) for v in (150.0, 200.0, 250.0)} | {(200.0, i, 0.1) for i in (2.0, 3.5, 5.0)} \
        | {(200.0, 3.5, a) for a in (0.05, 0.1, 0.15)}
    assert grid == expected and len(s.conditions) == 7
    seeds = s.seeds()
    assert len(seeds) >= 5 and s.duration_s() >= 60.0 and s.env["control_hz"] == 200.0
    assert min(seeds) >= 1_000_000  # held out: training < 1000, selection < 1_000_000 (agents/seeds.py)
    assert s.seeds(quick=True) == seeds[: len(s.seeds(quick=True))]
    assert [t.paper_table for t in s.tables] == ["V", "VI", "VII"]


def _mutate(path: str, value):
    d = copy.deepcopy(TINY)
    keys = path.split(".")
    cur = d
    for k in keys[:-1]:
        cur = cur[int(k)] if isinstance(cur, list) else cur[k]
    last = keys[-1]
    if isinstance(cur, list):
        cur[int(last)] = value
    else:
        cur[last] = value
    return d


@pytest.mark.parametrize("path, value, field", [
    ("colour", "red", "colour"),                                  # unknown top-level key
    ("env.controll_hz", 100.0, "env.controll_hz"),                # unknown env key (typo)
    ("conditions.1.iri", "rough", "conditions[1].iri"),           # wrong type
    ("conditions.0.speed_kmh", True, "conditions[0].speed_kmh"),  # a bool is not a number
    ("conditions.0.speed_kmh", -50.0, "conditions[0]"),           # impossible condition
    ("conditions.1.id", "slow", "conditions[1].id"),              # duplicate id
    ("conditions.1.wind", 3.0, "conditions[1].wind"),             # unknown condition key
    ("seeds.first", 5, "seeds.first"),                            # a training road
    ("seeds.count", "ten", "seeds.count"),
    ("env.duration_s", 0.01, "conditions[0]"),                    # too short for the metrics
    ("tables.0.vary", "mass", "tables[0].vary"),
    ("tables.0.conditions", ["slow", "fast"], "tables[0].conditions[1]"),
    ("tables.0.paper_table", "VI", "tables[0].paper_table"),      # Table VI varies iri
    ("quick.seed_count", 9, "quick.seed_count"),
])
def test_suite_errors_name_the_field(tmp_path, path, value, field):
    with pytest.raises(lb.SuiteError) as exc:
        lb.load_suite(write_suite(tmp_path, _mutate(path, value)))
    assert field in str(exc.value)


def test_changed_registered_suite_is_refused_unregistered_runs(tmp_path):
    data = yaml.safe_load(lb.DEFAULT_SUITE.read_text())
    data["seeds"]["count"] = 7
    with pytest.raises(lb.SuiteError, match="version"):
        lb.load_suite(write_suite(tmp_path, data))
    data["version"] = max(lb.SUITE_HASHES) + 1  # a version nobody registered
    s = lb.load_suite(write_suite(tmp_path, data))
    assert not s.registered and s.content_hash != lb.SUITE_HASHES[1]
    assert any("not registered" in n for n in s.grade_notes())
    # the description and comments are not content
    data = yaml.safe_load(lb.DEFAULT_SUITE.read_text())
    data["description"] = "reworded"
    assert lb.load_suite(write_suite(tmp_path, data)).registered


# ============================================================================ statistics
def test_iqm_of_known_arrays():
    scipy_stats = pytest.importorskip("scipy.stats")
    assert iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert iqm([1, 2, 3, 4, 100]) == pytest.approx(3.0)  # int(0.25 * 5) = 1 cut each side
    x = np.random.default_rng(0).standard_cauchy(101)
    assert iqm(x) == pytest.approx(scipy_stats.trim_mean(x, 0.25))
    m = np.random.default_rng(1).normal(size=(3, 4, 10))
    np.testing.assert_allclose(iqm(m, axis=(-2, -1)), [scipy_stats.trim_mean(a.ravel(), 0.25) for a in m])


def test_bootstrap_ci_covers_the_mean():
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, 1.0, size=200)
    est = bootstrap_ci(x, seed=0)
    assert est["point"] == pytest.approx(x.mean())
    assert est["lo"] < x.mean() < est["hi"] and est["lo"] < 3.0 < est["hi"]
    assert 0.2 < est["hi"] - est["lo"] < 0.4  # ~ 2 x 1.96 / sqrt(200)
    # frequentist coverage of the 95 % percentile interval, n = 40
    cover = 0
    for k in range(200):
        e = bootstrap_ci(rng.normal(0.0, 1.0, 40), n_boot=400, seed=k)
        cover += e["lo"] < 0.0 < e["hi"]
    assert 0.88 <= cover / 200 <= 0.99


def test_stratified_bootstrap_resamples_within_tasks_and_pairs_arrays():
    a = np.array([[1.0, 1.0, 1.0], [5.0, 5.0, 5.0]])  # no within-task spread
    est = stratified_bootstrap([a], lambda x: x.mean(axis=(-2, -1)))
    assert est["point"] == est["lo"] == est["hi"] == 3.0  # a pooled bootstrap would spread
    b = np.random.default_rng(0).normal(10, 1, size=(2, 8))
    ratio = stratified_bootstrap([b, b], lambda x, y: x.mean(axis=(-2, -1)) / y.mean(axis=(-2, -1)))
    assert ratio["lo"] == ratio["hi"] == 1.0  # paired: the same indices for both arrays


def _fake_records(policy, rh, cond_ids, seeds):
    return [{"policy": policy, "condition_id": c, "seed": s, "road_holding_improvement_pct": float(rh[i, j]),
             "comfort_improvement_pct": 0.5 * float(rh[i, j]), "power_rms_w": 1.0, "alpha_saturation_fraction": 0.0}
            for i, c in enumerate(cond_ids) for j, s in enumerate(seeds)]


def test_normalised_score_passive_zero_reference_one(tmp_path):
    data = copy.deepcopy(TINY)
    data["reference_policy"] = "hinf-wheelhop"
    suite = lb.validate_suite(data)
    seeds, cids = suite.seeds(), [c.id for c in suite.conditions]
    rng = np.random.default_rng(0)
    ref = 8.0 + rng.normal(0, 0.5, (2, 2))
    recs = (_fake_records("hinf-wheelhop", ref, cids, seeds) + _fake_records("passive", np.zeros((2, 2)), cids, seeds)
            + _fake_records("half", ref / 2, cids, seeds))
    summ = lb.aggregate(recs, suite, ["hinf-wheelhop", "passive", "half"], seeds)
    assert summ["score_kind"] == "normalised"
    P = summ["policies"]
    assert P["hinf-wheelhop"]["score"]["point"] == pytest.approx(1.0)
    assert P["passive"]["score"]["point"] == 0.0
    assert P["half"]["score"]["lo"] == pytest.approx(0.5) == P["half"]["score"]["hi"]  # paired resampling
    notes = []
    summ = lb.aggregate(recs, suite, ["passive", "half"], seeds, notes)  # reference absent
    assert summ["score_kind"] == "raw_rh_pct" and any("not on the leaderboard" in n for n in notes)
    assert summ["policies"]["half"]["score"]["point"] == pytest.approx(ref.mean() / 2)


# ============================================================================ run, cache, outputs
def run_tiny(tmp_path, **kw):
    kw.setdefault("policies", ["random"])
    kw.setdefault("log", lambda *_: None)
    return lb.run_leaderboard(suite=write_suite(tmp_path, TINY), out=tmp_path / "out", only=True,
                              include_shipped=False, **kw)


def test_cache_resume_recomputes_only_the_missing_entry(tmp_path, counting):
    r1 = run_tiny(tmp_path)
    assert len(counting) == 4  # (passive, random) x 2 conditions, one call each with both seeds
    assert all(len(c[2]) == 2 for c in counting)
    r2 = run_tiny(tmp_path)
    assert len(counting) == 4 and len(r2["stats"].cached) == 4  # nothing redone
    files = sorted((tmp_path / "out" / "cache").rglob("*.json"))
    assert len(files) == 4
    victim = next(f for f in files if f.parent.name.startswith("random@") and f.name.startswith("nominal-"))
    victim.unlink()  # as if interrupted before this (policy, condition) finished
    r3 = run_tiny(tmp_path)
    assert counting[4:] == [("random", 200.0, (1_000_000, 1_000_001))]
    key = lambda r: (r["policy"], r["condition_id"], r["seed"])  # noqa: E731
    a = {key(r): r["J_RH"] for r in r1["records"]}
    b = {key(r): r["J_RH"] for r in r3["records"]}
    assert a == b  # the recomputed entry is the same as the original
    # a different episode length is a different condition key: recomputed, not reused
    lb.run_leaderboard(suite=write_suite(tmp_path, TINY), out=tmp_path / "out", only=True, include_shipped=False,
                       quick=True, policies=["random"], log=lambda *_: None)
    assert len(counting) == 5 + 4 and all(c[2] == (1_000_000,) for c in counting[5:])
    # fewer seeds of an already computed condition: served from the cache
    fewer = copy.deepcopy(TINY)
    fewer.update(version=901, seeds={"first": 1_000_000, "count": 1}, quick={})
    lb.run_leaderboard(suite=write_suite(tmp_path, fewer, "fewer.yml"), out=tmp_path / "out", only=True,
                       include_shipped=False, policies=["random"], log=lambda *_: None)
    assert len(counting) == 9


def test_outputs_exist_and_contain_the_rows(tmp_path):
    res = run_tiny(tmp_path)
    out = tmp_path / "out"
    md = (out / "leaderboard.md").read_text()
    for p in ("passive", "random"):
        assert f"| {p} |" in md and f"### {p}" in md
    assert "Table V layout" in md and "+5.35" in md and "+7.41" in md  # the paper's H-infinity column
    assert "metric_convention = `H2`" in md and "UNREGISTERED" in md
    with open(out / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * 2 * 2
    assert {r["policy"] for r in rows} == {"passive", "random"}
    assert all(r["suite_hash"] == res["suite"].content_hash and r["suite_version"] == "900" for r in rows)
    assert all(abs(float(r["road_holding_improvement_pct"])) < 1e-9 for r in rows if r["policy"] == "passive")
    js = json.loads((out / "episodes.json").read_text())
    prov = js["provenance"]
    assert prov["suite"]["version"] == 900 and prov["suite"]["content_hash"] == res["suite"].content_hash
    assert "numpy" in prov["versions"] and "commit" in prov and prov["metric_convention"] == "H2"
    assert len(js["episodes"]) == 8
    summ = json.loads((out / "summary.json").read_text())["summary"]
    assert set(summ["policies"]) == {"passive", "random"}
    for png in ("tradeoff.png", "score.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_leaderboard_subcommand(tmp_path, capsys):
    from aero_bench.cli import main

    rc = main(["leaderboard", "--suite", str(write_suite(tmp_path, TINY)), "--out", str(tmp_path / "o"),
               "--only", "--no-shipped", "--policy", "passive"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "| passive |" in out and (tmp_path / "o" / "leaderboard.md").exists()


# ============================================================================ agent files: safety
class _Payload:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _evil_files(tmp_path: Path) -> tuple[Path, dict[str, Path]]:
    marker = tmp_path / "PWNED"
    blob = pickle.dumps(_Payload(marker))
    files = {}
    for suffix in (".pkl", ".pt"):
        files[suffix] = tmp_path / f"evil{suffix}"
        files[suffix].write_bytes(blob)
    z = tmp_path / "evil.zip"  # shaped like an SB3 zip: pickles inside
    with zipfile.ZipFile(z, "w") as zf:
        zf.writestr("data", json.dumps({"policy_class": {":serialized:": blob.hex()}}))
        zf.writestr("policy.pth", blob)
        zf.writestr("pytorch_variables.pth", blob)
    files[".zip"] = z
    return marker, files


def test_payload_is_live_when_unpickled(tmp_path):
    """The crafted payload really runs code when unpickled (so the refusal tests mean something)."""
    marker, files = _evil_files(tmp_path)
    live = tmp_path / "LIVE"
    blob = pickle.dumps(_Payload(live))
    subprocess.run([sys.executable, "-c", "import pickle, sys; pickle.loads(sys.stdin.buffer.read())"],
                   input=blob, check=True)
    assert live.exists()
    assert not marker.exists()


def test_pickle_files_are_refused_without_executing(tmp_path, counting, capsys):
    from aero_bench.cli import main
    from agents.weights_only import UnsafeAgentFile, load_agent

    marker, files = _evil_files(tmp_path)
    for f in files.values():
        with pytest.raises(UnsafeAgentFile, match="--trust-pickle"):
            load_agent(f)
        assert not marker.exists()
    rc = main(["leaderboard", "--suite", str(write_suite(tmp_path, TINY)), "--out", str(tmp_path / "o"),
               "--only", "--no-shipped", "--policy", str(files[".zip"])])
    assert rc == 2 and "--trust-pickle" in capsys.readouterr().err
    assert not marker.exists() and counting == []  # refused before any work


def test_weights_only_pair_never_unpickles(tmp_path, monkeypatch, tiny_ppo):
    import hashlib

    import torch

    from agents.weights_only import AgentFormatError, load_weights_only

    marker, files = _evil_files(tmp_path)
    blob = files[".pkl"].read_bytes()
    # a manifest whose "safetensors" is a pickle (with the right hash): a parse error, no execution
    manifest = json.loads(tiny_ppo["path"].read_text())
    manifest.update(weights_file="evil.safetensors", weights_sha256=hashlib.sha256(blob).hexdigest())
    (tmp_path / "evil.safetensors").write_bytes(blob)
    (tmp_path / "evil.json").write_text(json.dumps(manifest))
    with pytest.raises(AgentFormatError, match="safetensors"):
        load_weights_only(tmp_path / "evil.json")
    assert not marker.exists()

    # and a valid pair loads with every unpickling entry point disabled
    def boom(*a, **k):
        raise AssertionError("something tried to unpickle")

    monkeypatch.setattr(pickle, "load", boom)
    monkeypatch.setattr(pickle, "loads", boom)
    monkeypatch.setattr(pickle, "Unpickler", boom)
    monkeypatch.setattr(torch, "load", boom)
    pol = load_weights_only(tiny_ppo["path"])
    a, _ = pol.predict(np.zeros(pol.obs_dim, dtype=np.float32))
    assert a.shape == (1,)


# ============================================================================ weights-only round trip
@pytest.fixture(scope="module")
def tiny_ppo(tmp_path_factory):
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import aero_env  # noqa: F401
    from agents.weights_only import export_sb3

    d = tmp_path_factory.mktemp("agent")
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("AeroQuarterCar-v0", duration_s=2.0)] * 2))
    venv.seed(0)
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=64, n_epochs=2, seed=0, device="cpu",
                policy_kwargs={"net_arch": [32, 32]})
    model.learn(512)
    venv.training = False
    path = export_sb3(model, d / "tiny.json", venv, name="tiny-ppo")
    return {"model": model, "venv": venv, "path": path}


def test_weights_only_round_trip_matches_sb3(tiny_ppo):
    from agents.weights_only import load_agent, verify_against_sb3

    model, venv = tiny_ppo["model"], tiny_ppo["venv"]
    pol = load_agent(tiny_ppo["path"])
    m = json.loads(tiny_ppo["path"].read_text())
    assert m["algo"] == "PPO" and m["hidden_sizes"] == [32, 32] and m["activation"] == "tanh"
    assert m["obs_normalization"] is not None and m["output"] == "clip"
    # on observations of real episodes ...
    from aero_env.vector_env import AeroQuarterCarVectorEnv
    from aero_env.config import make_config

    env = AeroQuarterCarVectorEnv(num_envs=4, config=make_config(duration_s=2.0))
    obs, _ = env.reset(seed=[1_000_000 + k for k in range(4)])
    worst = 0.0
    for _ in range(50):
        ours, _ = pol.predict(obs, deterministic=True)
        ref, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
        worst = max(worst, float(np.max(np.abs(ours - ref))))
        obs, *_ = env.step(ours)
    assert worst <= 1e-6
    # ... and on random ones (some beyond the normalisation clip)
    assert verify_against_sb3(pol, model, venv, seed=3) <= 1e-6
    single, _ = pol.predict(obs[0])
    assert single.shape == (1,) and np.allclose(single, pol.predict(obs)[0][0])


def test_sac_actor_round_trip(tmp_path):
    import gymnasium as gym
    from stable_baselines3 import SAC

    import aero_env  # noqa: F401
    from agents.weights_only import export_sb3, load_weights_only, verify_against_sb3

    env = gym.make("AeroQuarterCar-v0", duration_s=2.0)
    model = SAC("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [16, 16]})
    path = export_sb3(model, tmp_path / "sac.json")
    pol = load_weights_only(path)
    assert pol.manifest["output"] == "tanh" and pol.manifest["obs_normalization"] is None
    assert verify_against_sb3(pol, model, None, seed=4) <= 1e-6


def test_file_agent_on_the_leaderboard_with_file_hash(tmp_path, tiny_ppo, counting):
    from agents.weights_only import agent_files_hash

    res = lb.run_leaderboard(suite=write_suite(tmp_path, TINY), out=tmp_path / "out", only=True,
                             include_shipped=False, policies=[str(tiny_ppo["path"])], log=lambda *_: None)
    assert not res["stats"].failed
    h = agent_files_hash(tiny_ppo["path"])
    rows = [r for r in res["records"] if r["policy"] == "tiny-ppo"]
    assert len(rows) == 4 and all(r["policy_file_sha256"] == h for r in rows)
    assert all(h[:12] in r["policy_id"] for r in rows)
    assert "| tiny-ppo |" in res["markdown"]


def test_trusted_sb3_zip_loads_to_the_same_actor(tmp_path, tiny_ppo):
    """With --trust-pickle an SB3 zip (+ vecnormalize.pkl beside it) runs through the same actor."""
    from agents.weights_only import load_agent

    d = tmp_path / "model"
    d.mkdir()
    tiny_ppo["model"].save(d / "model.zip")
    tiny_ppo["venv"].save(d / "vecnormalize.pkl")
    trusted = load_agent(d / "model.zip", trust_pickle=True, name="trusted")
    safe = load_agent(tiny_ppo["path"])
    obs = np.random.default_rng(0).normal(size=(64, safe.obs_dim)).astype(np.float32)
    np.testing.assert_array_equal(trusted.predict(obs)[0], safe.predict(obs)[0])
    assert trusted.files_sha256 and trusted.files_sha256 != safe.files_sha256


# ============================================================================ optional packages missing
def test_shipped_agent_without_torch_is_a_note(monkeypatch):
    from agents import weights_only

    def missing(*modules):
        raise ImportError("agents need torch (not installed): pip install 'aero-env[rl]'")

    monkeypatch.setattr(weights_only, "require", missing)
    notes: list[str] = []
    entries = lb.resolve_policies(notes=notes)
    assert entries and not [e for e in entries if e.kind == "shipped"]
    assert any("'ppo'" in n and "aero-env[rl]" in n for n in notes), notes


def test_figures_skipped_without_matplotlib(tmp_path, monkeypatch):
    from aero_bench.leaderboard import report

    monkeypatch.setattr(report, "matplotlib_available", lambda: False)
    logged: list[str] = []
    run_tiny(tmp_path, log=logged.append)
    out = tmp_path / "out"
    assert (out / "leaderboard.md").exists() and not (out / "tradeoff.png").exists()
    assert any("matplotlib" in m for m in logged)


def test_references_on_another_actuator_are_not_ranked():
    """The damper references act through the suspension: listed in their own table, not in the ranking
    or the charts (issue 11)."""
    from aero_bench.leaderboard.aggregate import other_actuators, ranked

    est = {"point": 0.0, "lo": 0.0, "hi": 0.0}
    summary = {"policies": {
        "lqg": {"score": {**est, "point": 1.3}, "env_id": "AeroQuarterCar-v0"},
        "ground-hook": {"score": {**est, "point": 2.0}, "env_id": "AeroQuarterCarDamper-v0"},
        "passive": {"score": est},
    }}
    assert ranked(summary) == ["lqg", "passive"]
    assert other_actuators(summary) == ["ground-hook"]
