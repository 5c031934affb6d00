"""PPO on the full car (issue 12): ``aero-bench train`` with configs/ppo_fullcar.yml (native vector env
through the SB3 adapter, passive-twin baseline, selection by the corner mean of J_RH), the weights-only
export with its ``env_id``, and the shipped ``ppo-fullcar`` agent against the decentralised H-infinity."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from aero_env.evaluation import add_corner_means, evaluate_policy, summarize_corners  # noqa: E402

from agents.config import ConfigError, load_config  # noqa: E402
from agents.envs import get_rng_states, make_training_vec_env, set_rng_states  # noqa: E402
from agents.train import train  # noqa: E402
from agents.weights_only import export_sb3, load_agent, load_sb3_trusted  # noqa: E402
from agents.zoo import SHIPPED, SHIPPED_NAMES, shipped_dir  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "ppo_fullcar.yml"
FULL = "AeroFullCar-v0"
NOMINAL = {"speed_kmh": 200.0, "iri": 3.5, "airfoil_area": 0.1, "control_hz": 200.0}


def quiet(msg: str) -> None:
    pass


def tiny_config(tmp_path: Path, steps: int = 4096) -> Path:
    """configs/ppo_fullcar.yml shrunk: 8 cars, 1 s episodes, a few thousand steps, 2 evaluation roads."""
    data = yaml.safe_load(CONFIG.read_text())
    sec = data[FULL]
    sec.update(n_timesteps=steps, n_envs=8, n_steps=128, batch_size=256, n_epochs=2,
               policy_kwargs="dict(net_arch=[16, 16], log_std_init=-1.0)")
    sec["env_kwargs"] = {**sec["env_kwargs"], "duration_s": 1.0}
    data["aero-bench"].update(eval_freq=2048, n_eval_episodes=2, eval_duration_s=1.0, checkpoint_freq=2048)
    p = tmp_path / "ppo_fullcar.yml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


# ---------------------------------------------------------------------- config
def test_the_shipped_config_trains_the_full_car():
    cfg = load_config(CONFIG, "ppo")  # the env id is the file's section
    assert cfg.env_id == FULL and cfg.is_full_car and cfg.action_dim == 4
    assert cfg.run.backend == "native" and cfg.run.reward_baseline == "passive_twin" and cfg.run.torch_threads == 1
    assert cfg.env_config().vehicle == "full_car" and cfg.env_config().reward.mode == "j_rh"
    assert cfg.n_envs * cfg.hyperparams["n_steps"] >= 16384
    # the quarter car's config still names its own env
    assert load_config(ROOT / "configs" / "ppo.yml", "ppo").env_id == "AeroQuarterCar-v0"


def test_config_with_two_environments_or_a_vehicle_key_is_refused(tmp_path):
    data = yaml.safe_load(CONFIG.read_text())
    two = {**data, "AeroQuarterCar-v0": data[FULL]}
    p = tmp_path / "two.yml"
    p.write_text(yaml.safe_dump(two))
    with pytest.raises(ConfigError, match="several environments"):
        load_config(p, "ppo")
    data[FULL]["env_kwargs"]["vehicle"] = "full_car"
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"AeroFullCar-v0\.env_kwargs\.vehicle"):
        load_config(p, "ppo")


# ---------------------------------------------------------------------- training envs
def test_native_full_car_with_the_passive_twin():
    """Action 0 at every corner earns exactly 0 across auto-resets; random actions earn the plain
    reward minus the passive car's; the roads' generators resume on both cars."""
    kw = {**NOMINAL, "duration_s": 0.5, "record_metrics": False}
    shaped = make_training_vec_env(kw, 3, seed=5, backend="native", reward_baseline="passive_twin", env_id=FULL)
    plain = make_training_vec_env(kw, 3, seed=5, backend="native", env_id=FULL)
    passive = make_training_vec_env(kw, 3, seed=5, backend="native", env_id=FULL)
    assert shaped.action_space.shape == (4,) and shaped.observation_space.shape == (35,)
    obs = [v.reset() for v in (shaped, plain, passive)]
    assert obs[0].tobytes() == obs[1].tobytes() == obs[2].tobytes()
    rng = np.random.default_rng(0)
    acc = np.zeros((3, 3))
    for _ in range(250):  # 2.5 episodes of 100 steps
        a = rng.uniform(-1, 1, (3, 4)).astype(np.float32)
        acc[0] += shaped.step(a)[1]
        acc[1] += plain.step(a)[1]
        acc[2] += passive.step(np.zeros((3, 4), np.float32))[1]
    np.testing.assert_allclose(acc[0], acc[1] - acc[2], rtol=1e-5)
    assert (acc[0] != 0).all()
    zero = make_training_vec_env(kw, 2, seed=9, backend="native", reward_baseline="passive_twin", env_id=FULL)
    zero.reset()
    assert sum(float(np.abs(zero.step(np.zeros((2, 4), np.float32))[1]).sum()) for _ in range(150)) == 0.0
    # resume: the states of the first env continue the same roads in a fresh one (and its twin)
    states = get_rng_states(shaped)
    assert states is not None and len(states) == 3
    fresh = make_training_vec_env(kw, 3, seed=None, backend="native", reward_baseline="passive_twin", env_id=FULL)
    assert set_rng_states(fresh, states)
    copy = make_training_vec_env(kw, 3, seed=None, backend="native", reward_baseline="passive_twin", env_id=FULL)
    set_rng_states(copy, get_rng_states(shaped))
    o1, o2 = fresh.reset(), copy.reset()
    assert o1.tobytes() == o2.tobytes()
    r1 = [fresh.step(np.zeros((3, 4), np.float32))[1] for _ in range(20)]
    assert float(np.abs(np.array(r1)).sum()) == 0.0  # the twin drew the same roads as its car


def test_corner_means_and_their_intervals():
    recs = [{f"{c}_{k}": v + i for c, v in zip(("fl", "fr", "rl", "rr"), (1.0, 2.0, 3.0, 4.0), strict=True)
             for k in ("J_RH", "road_holding_improvement_pct", "J_C", "comfort_improvement_pct")}
            for i in range(3)]
    for r in recs:
        r.update(J_RH=r["fl_J_RH"], road_holding_improvement_pct=0.0)
    s = summarize_corners(add_corner_means(recs))
    assert s["corner_mean_J_RH"] == pytest.approx(3.5) and s["J_RH"] == pytest.approx(2.0)
    assert s["corner_mean_J_RH_ci95"] == pytest.approx(4.302653 * 1.0 / np.sqrt(3), rel=1e-5)  # t(0.975, 2)


# ---------------------------------------------------------------------- a tiny run
def test_tiny_full_car_run_and_its_weights_only_agent(tmp_path):
    res = train("ppo", tiny_config(tmp_path), seed=3, run_dir=tmp_path / "run", progress_bar=False, log=quiet,
                argv=["aero-bench", "train"])
    rd = res.run_dir
    assert res.status == "completed" and res.exit_code == 0 and res.num_timesteps == 4096
    assert res.selection_metric == "corner_mean_J_RH"
    run = json.loads((rd / "run.json").read_text())
    assert run["env_id"] == FULL and run["selection_metric"] == "corner_mean_J_RH"
    assert run["status"] == "completed" and run["train_road_seeds"] == [3, 10]
    curve = (rd / "eval.csv").read_text().splitlines()
    assert "corner_mean_J_RH" in curve[0].split(",") and "J_RH" in curve[0].split(",") and len(curve) >= 3
    best = json.loads((rd / "best.json").read_text())
    assert best["selection_metric"] == "corner_mean_J_RH" and best["corner_mean_J_RH"] == pytest.approx(
        res.best_J_RH) and 0.5 < best["J_RH"] < 1.5
    assert (rd / json.loads((rd / "latest.json").read_text())["path"] / "env_rng.json").is_file()
    meta = json.loads((rd / best["path"] / "meta.json").read_text())
    assert meta["env_id"] == FULL
    # weights-only export of the best model: it acts on the full car, (N, 35) -> (N, 4)
    model, vn, meta = load_sb3_trusted(rd)
    mpath = export_sb3(model, tmp_path / "agent" / "policy.json", vn, name="tiny", env_id=meta["env_id"])
    agent = load_agent(mpath.parent)
    assert agent.env_id == FULL and agent.obs_dim == 35 and agent.action_dim == 4
    a, _ = agent.predict(np.zeros((5, 35), np.float32))
    assert a.shape == (5, 4) and np.all(np.abs(a) <= 1.0)
    rec = evaluate_policy(agent, [1000], {**NOMINAL, "duration_s": 1.0})[0]
    assert rec["env_id"] == FULL and "rr_J_RH" in rec
    # resume continues the run (the corner-mean best is read back)
    res2 = train(resume=rd, timesteps=5120, progress_bar=False, log=quiet, argv=["aero-bench", "train"])
    assert res2.status == "completed" and res2.num_timesteps >= 5120 and res2.best_J_RH <= res.best_J_RH


# ---------------------------------------------------------------------- the shipped agent
def test_ppo_fullcar_is_registered_apart_from_the_quarter_car_agents():
    assert "ppo-fullcar" in SHIPPED_NAMES and "ppo-fullcar" not in SHIPPED  # (not on the quarter-car leaderboard)
    assert shipped_dir("ppo-fullcar").name == "ppo_fullcar"


@pytest.mark.skipif(not (shipped_dir("ppo-fullcar") / "policy.json").is_file(), reason="ppo-fullcar not shipped")
def test_shipped_ppo_fullcar_beats_the_decentralised_hinf():
    """On 8 development roads (never trained on, nor used for selection) x 20 s at nominal: the front-left
    corner's road holding and the corners' mean beat hinf-wheelhop per corner, on the same roads."""
    from aero_bench.registry import for_env, make_policy

    agent = make_policy("ppo-fullcar")
    assert agent.env_id == FULL and agent.obs_dim == 35 and agent.action_dim == 4
    assert json.loads((shipped_dir("ppo-fullcar") / "policy.json").read_text())["env_id"] == FULL
    assert for_env(agent, FULL) is agent  # the evaluator builds the full car for it, no PerCorner
    hinf = for_env(make_policy("hinf-wheelhop", control_hz=200.0), FULL)
    seeds = list(range(2000, 2008))
    kw = {**NOMINAL, "physics_hz": 1000.0, "duration_s": 20.0}
    ours = add_corner_means(evaluate_policy(agent, seeds, kw))
    ref = add_corner_means(evaluate_policy(hinf, seeds, kw))
    fl = np.array([a["road_holding_improvement_pct"] - b["road_holding_improvement_pct"]
                   for a, b in zip(ours, ref, strict=True)])
    mean = np.array([a["corner_mean_road_holding_improvement_pct"] - b["corner_mean_road_holding_improvement_pct"]
                     for a, b in zip(ours, ref, strict=True)])
    s, h = summarize_corners(ours), summarize_corners(ref)
    assert h["road_holding_improvement_pct"] == pytest.approx(7.15, abs=0.3)  # the reference itself
    # measured: FL difference +0.50 (per-road sd 0.36; 7 of the 8 roads better, one -0.04) on the roads of
    # the per-input canonical noise factor (+0.38 before it, +0.59 on the roads of the shipping commit); corner
    # mean at least +4.2 on every road.  The paired 95 % interval of the FL difference must lie above zero.
    half = 2.365 * fl.std(ddof=1) / np.sqrt(len(seeds))  # Student t, 7 dof
    assert fl.mean() - half > 0.1, (fl.mean(), half, fl)
    assert mean.min() > 3.5, mean
    assert s["corner_mean_road_holding_improvement_pct"] > h["corner_mean_road_holding_improvement_pct"] + 3.0
    assert s["comfort_improvement_pct"] > h["comfort_improvement_pct"]
