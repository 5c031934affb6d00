"""Learned agents: config validation, tiny training runs, resume, interrupt, loading as policies."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from aero_env.evaluation import evaluate_policy  # noqa: E402

from agents import seeds as seed_mod  # noqa: E402
from agents.config import ConfigError, load_config  # noqa: E402
from agents.train import train  # noqa: E402
from agents.weights_only import UnsafeAgentFile, WeightsOnlyPolicy  # noqa: E402
from agents.zoo import ZOO_DIR, load_agent  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
ENV = "AeroQuarterCar-v0"
LEADERBOARD = [seed_mod.LEADERBOARD_FIRST_SEED, seed_mod.LEADERBOARD_FIRST_SEED + 1]

# per-algorithm shrinking of the shipped configs to a few seconds of training
TINY = {
    "ppo": {"n_steps": 256, "batch_size": 128, "n_epochs": 2},
    "sac": {"learning_starts": 300, "buffer_size": 20_000, "batch_size": 64},
    "td3": {"learning_starts": 300, "buffer_size": 20_000, "batch_size": 64},
}


def tiny_config(tmp_path: Path, algo: str, steps: int = 2048, name: str | None = None, **run) -> Path:
    """The shipped configs/<algo>.yml, shrunk: 1 s episodes, 2 envs, a few thousand steps."""
    data = yaml.safe_load((CONFIGS / f"{algo}.yml").read_text())
    sec = data[ENV]
    sec.update(TINY[algo], n_timesteps=steps, n_envs=2)
    sec["env_kwargs"] = {**sec.get("env_kwargs", {}), "duration_s": 1.0}
    sec["policy_kwargs"] = "dict(net_arch=[16, 16])"
    data["aero-bench"] = {**data.get("aero-bench", {}), "eval_freq": 1000, "n_eval_episodes": 2,
                          "eval_duration_s": 1.0, "checkpoint_freq": 1000, **run}
    p = tmp_path / (name or f"{algo}.yml")
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def quiet(msg: str) -> None:
    pass


# ---------------------------------------------------------------------- configs
@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_shipped_configs_validate(algo):
    cfg = load_config(CONFIGS / f"{algo}.yml", algo)
    assert cfg.env_id == ENV and cfg.n_timesteps >= 100_000 and cfg.policy == "MlpPolicy"
    assert cfg.env_config().reward.mode == "j_rh"  # trains for the default reward ...
    assert cfg.env_config().observation.kind == "sensors"  # ... on the default observation
    kw = cfg.sb3_kwargs()
    assert "policy_kwargs" in kw and "net_arch" in kw["policy_kwargs"]


def _write(tmp_path: Path, section: dict, run: dict | None = None, top: dict | None = None) -> Path:
    base = {"n_timesteps": 1000, "policy": "MlpPolicy", **section}
    data = {ENV: base, **(top or {})}
    if run is not None:
        data["aero-bench"] = run
    p = tmp_path / "bad.yml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("section, run, top, algo, needles", [
    ({"n_stepz": 64}, None, None, "ppo", ["bad.yml", f"{ENV}.n_stepz", "unknown key", "did you mean 'n_steps'"]),
    ({"n_steps": "64"}, None, None, "ppo", [f"{ENV}.n_steps", "integer", "'64'"]),
    ({"learning_rate": "fast"}, None, None, "ppo", [f"{ENV}.learning_rate", "lin_"]),
    ({"gamma": 1.5}, None, None, "ppo", [f"{ENV}.gamma", "<= 1"]),
    ({"normalize": "yes"}, None, None, "ppo", [f"{ENV}.normalize"]),
    ({"normalize": {"norm_obz": True}}, None, None, "ppo", [f"{ENV}.normalize.norm_obz"]),
    ({"train_freq": 4}, None, None, "ppo", [f"{ENV}.train_freq", "sac/td3 hyperparameter"]),
    ({"train_freq": [4, "days"]}, None, None, "sac", [f"{ENV}.train_freq"]),
    ({"ent_coef": "auto_x"}, None, None, "sac", [f"{ENV}.ent_coef"]),
    ({"noise_type": "normal"}, None, None, "td3", ["noise_std", "go together"]),
    ({"policy_kwargs": "dict(net_arch=[64, 64], actvation_fn=nn.ReLU)"}, None, None, "ppo",
     [f"{ENV}.policy_kwargs", "actvation_fn", "did you mean 'activation_fn'"]),
    ({"policy_kwargs": "__import__('os').system('true')"}, None, None, "ppo", [f"{ENV}.policy_kwargs", "not allowed"]),
    ({"policy_kwargs": 64}, None, None, "ppo", [f"{ENV}.policy_kwargs", "string"]),
    ({"env_kwargs": {"speed_kmh": "fast"}}, None, None, "ppo", [f"{ENV}.env_kwargs", "speed_kmh", "number"]),
    ({"env_kwargs": {"sped_kmh": 200}}, None, None, "ppo", [f"{ENV}.env_kwargs", "sped_kmh", "speed_kmh"]),
    ({"env_kwargs": {"road_model": "profile", "profile": "no/such/road.csv"}}, None, None, "ppo",
     [f"{ENV}.env_kwargs.profile", "file not found", "no/such/road.csv"]),
    ({"env_wrapper": "x.Y"}, None, None, "ppo", [f"{ENV}.env_wrapper", "not support"]),
    ({"n_envs": 0}, None, None, "ppo", [f"{ENV}.n_envs"]),
    ({"policy": "CnnPolicy"}, None, None, "ppo", [f"{ENV}.policy", "MlpPolicy"]),
    ({"n_steps": 8, "n_envs": 2, "batch_size": 64}, None, None, "ppo", [f"{ENV}.batch_size", "exceeds"]),
    ({}, {"eval_frq": 10}, None, "ppo", ["aero-bench.eval_frq", "did you mean 'eval_freq'"]),
    ({}, {"n_eval_episodes": 2.5}, None, "ppo", ["aero-bench.n_eval_episodes", "integer"]),
    ({}, {"backend": "gpu"}, None, "ppo", ["aero-bench.backend", "dummy"]),
    ({}, None, {"AeroQuarterCar-v1": {}}, "ppo", ["AeroQuarterCar-v1", "unknown top-level key"]),
])
def test_config_errors_name_the_field(tmp_path, section, run, top, algo, needles):
    p = _write(tmp_path, section, run, top)
    with pytest.raises(ConfigError) as e:
        load_config(p, algo)
    for n in needles:
        assert n in str(e.value), (n, str(e.value))


def test_config_missing_file_and_section(tmp_path):
    with pytest.raises(ConfigError, match="config file not found: .*nope.yml"):
        load_config(tmp_path / "nope.yml", "ppo")
    p = tmp_path / "other.yml"
    p.write_text(yaml.safe_dump({"CartPole-v1": {"n_timesteps": 10, "policy": "MlpPolicy"}}))
    with pytest.raises(ConfigError, match=f"{ENV}: missing section"):
        load_config(p, "ppo")
    p.write_text(yaml.safe_dump({ENV: {"policy": "MlpPolicy"}}))
    with pytest.raises(ConfigError, match=f"{ENV}.n_timesteps: missing"):
        load_config(p, "ppo")


def test_cli_rejects_bad_config_before_training(tmp_path, capsys):
    from aero_bench.cli import main

    p = _write(tmp_path, {"n_steps": "many"})
    run_dir = tmp_path / "run"
    assert main(["train", "--algo", "ppo", "--config", str(p), "--run-dir", str(run_dir)]) == 2
    err = capsys.readouterr().err
    assert f"{ENV}.n_steps" in err and "'many'" in err
    assert not run_dir.exists()  # nothing was started
    assert main(["train", "--algo", "ppo", "--config", str(tmp_path / "missing.yml")]) == 2
    assert "config file not found" in capsys.readouterr().err
    good = tiny_config(tmp_path, "ppo")
    assert main(["train", "--algo", "ppo", "--config", str(good), "--seed", "999",
                 "--run-dir", str(run_dir)]) == 2  # 999 + 2 envs leaves the training seed range
    assert "0..999" in capsys.readouterr().err and not run_dir.exists()


def test_policy_kwargs_and_schedules_match_zoo(tmp_path):
    import torch

    p = _write(tmp_path, {"learning_rate": "lin_1e-3", "clip_range": "lin_0.2",
                          "policy_kwargs": "dict(net_arch=dict(pi=[8], vf=[8]), activation_fn=nn.ReLU, "
                                           "ortho_init=False)",
                          "normalize": "dict(norm_obs=True, norm_reward=False)"})
    cfg = load_config(p, "ppo")
    kw = cfg.sb3_kwargs()
    assert kw["learning_rate"](1.0) == pytest.approx(1e-3) and kw["learning_rate"](0.5) == pytest.approx(5e-4)
    assert kw["clip_range"](0.25) == pytest.approx(0.05)
    assert kw["policy_kwargs"]["activation_fn"] is torch.nn.ReLU
    assert cfg.normalize.norm_obs and not cfg.normalize.norm_reward


# ---------------------------------------------------------------------- seeds
def test_seed_ranges_are_disjoint():
    tr, dev, ev = seed_mod.TRAIN_SEEDS, seed_mod.DEV_SEEDS, seed_mod.EVAL_SEEDS
    assert tr.stop <= dev.start and dev.stop <= ev.start and ev.stop <= seed_mod.LEADERBOARD_FIRST_SEED
    assert seed_mod.eval_seeds(3) == [10_000, 10_001, 10_002]
    seed_mod.check_train_seed(992, 8)
    with pytest.raises(ValueError, match="0..999"):
        seed_mod.check_train_seed(993, 8)


# ---------------------------------------------------------------------- training
@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_tiny_training_run_gives_an_evaluable_policy(tmp_path, algo):
    cfg = tiny_config(tmp_path, algo)
    res = train(algo=algo, config=cfg, seed=0, run_dir=tmp_path / "run", progress_bar=False, argv=["test"], log=quiet)
    rd = res.run_dir
    assert res.status == "completed" and res.exit_code == 0 and res.num_timesteps >= 2048
    rec = json.loads((rd / "run.json").read_text())
    assert rec["algo"] == algo and rec["seed"] == 0 and rec["status"] == "completed"
    assert rec["num_timesteps"] == res.num_timesteps and rec["versions"]["stable-baselines3"]
    assert "commit" in rec and rec["command"].startswith("aero-bench train --algo " + algo)
    assert rec["config"][ENV]["n_timesteps"] == 2048 and rec["eval_road_seeds"] == [10_000, 10_001]
    assert load_config(rd / "config.yml", algo).n_timesteps == 2048  # resolved config reloads
    assert list((rd / "tb").iterdir())  # TensorBoard logs
    curve = (rd / "eval.csv").read_text().splitlines()
    assert curve[0].startswith("timesteps,wall_s,J_RH") and len(curve) >= 4  # steps 0, 1000, 2000, final
    assert (rd / "best.json").exists() and (rd / "latest.json").exists()
    assert not [p for p in rd.rglob("*") if ".tmp" in p.name]  # no temporaries left

    from aero_bench.registry import make_policy

    for ref in (rd, rd / json.loads((rd / "latest.json").read_text())["path"] / "model.zip"):
        with pytest.raises(UnsafeAgentFile, match="--trust-pickle"):  # a run's files are SB3 pickles
            make_policy(str(ref))
        agent = make_policy(str(ref), trust_pickle=True)  # the weights-only actor of the trusted pickles
        if algo == "ppo":  # configs/ppo.yml's actor reads lqg's Kalman estimate too: the actor behind its observer
            from agents.residual import FrontEndAgent

            assert isinstance(agent, FrontEndAgent) and agent.manifest["observer"] == "kalman"
        assert isinstance(getattr(agent, "actor", agent), WeightsOnlyPolicy) and agent.algo.lower() == algo
        assert agent.manifest["obs_normalization"] is not None
        recs = evaluate_policy(agent, LEADERBOARD, {"duration_s": 1.0})
        assert len(recs) == 2 and all(math.isfinite(r["J_RH"]) for r in recs)
        a1, _ = agent.predict(np.zeros(8, dtype=np.float32), deterministic=True)
        # the policy's bounds: [-1, 1], or +-action_range (SAC/TD3; the env clips to the stop)
        r = load_config(rd / "config.yml", algo).run.action_range or 1.0
        assert agent.low.tolist() == [-r] and agent.high.tolist() == [r]
        assert a1.shape == (1,) and -r <= float(a1[0]) <= r


def test_periodic_evaluation_does_not_change_the_training(tmp_path):
    """The same PPO run with evaluations every 1000 steps and every 4000: the same weights.  (Building the
    evaluated actor draws from torch's global generator, which PPO's action noise also draws from; the
    evaluator forks it.  Before, a run's result changed with its eval_freq.)"""
    import torch

    from stable_baselines3 import PPO

    weights = []
    for freq in (1000, 4000):
        cfg = tiny_config(tmp_path, "ppo", steps=3072, name=f"ppo_{freq}.yml", eval_freq=freq)
        res = train(algo="ppo", config=cfg, seed=0, run_dir=tmp_path / f"run{freq}", progress_bar=False,
                    argv=["test"], log=quiet)
        latest = res.run_dir / json.loads((res.run_dir / "latest.json").read_text())["path"]
        weights.append(PPO.load(latest / "model.zip", device="cpu").policy.state_dict())
    assert weights[0].keys() == weights[1].keys()
    for k in weights[0]:
        assert torch.equal(weights[0][k], weights[1][k]), k


def test_loaded_policy_normalises_like_vecnormalize(tmp_path):
    """The loaded agent's predict == model.predict on VecNormalize-normalised observations."""
    cfg = tiny_config(tmp_path, "ppo", steps=1024)
    res = train(algo="ppo", config=cfg, seed=1, run_dir=tmp_path / "run", progress_bar=False, argv=["t"], log=quiet)
    agent = load_agent(res.run_dir / "checkpoints" / f"step_{res.num_timesteps:010d}", trust_pickle=True)
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.envs import make_training_vec_env

    from agents.policies import with_critic_entries

    # configs/ppo.yml: the actor reads the sensors and lqg's Kalman estimate (21 features), the privileged critic
    # also the simulator's states
    venv = make_training_vec_env({"duration_s": 1.0}, 1, 0, backend="native", reward_baseline="passive_twin",
                                 critic_observation="state", front={"observer": "kalman"})
    vn = VecNormalize.load(str(Path(agent.path) / "vecnormalize.pkl"), venv)
    vn.training = False
    features = np.random.default_rng(0).normal(size=(5, 21)).astype(np.float32) * 3
    full = with_critic_entries(features, agent.model)
    assert full.shape == (5, venv.observation_space.shape[0]) and full.shape[1] > 21
    np.testing.assert_allclose(agent.normalizer(full), vn.normalize_obs(full), rtol=1e-6, atol=1e-6)
    a, _ = agent.actor.predict(features)
    b, _ = agent.model.predict(vn.normalize_obs(full), deterministic=True)
    np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)
    assert np.abs(agent.normalizer.mean).sum() > 0  # statistics were learned, not defaults


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_resume_continues_the_step_count(tmp_path, algo):
    cfg = tiny_config(tmp_path, algo, steps=1500)
    logs: list[str] = []
    r1 = train(algo=algo, config=cfg, seed=0, run_dir=tmp_path / "run", progress_bar=False, argv=["t"], log=quiet)
    n1 = r1.num_timesteps
    latest = json.loads((r1.run_dir / "latest.json").read_text())
    assert latest["num_timesteps"] == n1
    r2 = train(resume=r1.run_dir, timesteps=3000, progress_bar=False, argv=["t2"], log=logs.append)
    assert r2.status == "completed" and r2.num_timesteps >= 3000 and r2.num_timesteps > n1
    assert not [m for m in logs if m.startswith("warning")]  # roads' random streams restored
    rec = json.loads((r2.run_dir / "run.json").read_text())
    s1, s2 = rec["sessions"]
    assert s2["start_timesteps"] == s1["end_timesteps"] == n1 and s2["end_timesteps"] == r2.num_timesteps
    assert rec["target_timesteps"] == 3000 and rec["wall_s"] >= s1["wall_s"] + s2["wall_s"] - 0.1
    steps = [int(line.split(",")[0]) for line in (r2.run_dir / "eval.csv").read_text().splitlines()[1:]]
    assert steps == sorted(steps) and steps[0] == 0 and steps[-1] == r2.num_timesteps
    agent = load_agent(r2.run_dir / json.loads((r2.run_dir / "latest.json").read_text())["path"], trust_pickle=True)
    assert agent.model.num_timesteps == r2.num_timesteps
    if algo == "sac":
        assert agent.model.num_timesteps > 1500  # trained past the first session on the restored buffer
    else:  # a target already reached: nothing to do, nothing changes
        r3 = train(resume=r1.run_dir, timesteps=100, progress_bar=False, argv=["t3"], log=quiet)
        assert r3.status == "completed" and r3.num_timesteps == r2.num_timesteps
    with pytest.raises(ConfigError, match="does not match"):
        train(algo="td3" if algo != "td3" else "ppo", resume=r1.run_dir, log=quiet)
    with pytest.raises(ConfigError, match="not empty"):
        train(algo=algo, config=cfg, run_dir=r1.run_dir, log=quiet)


def test_failed_save_leaves_no_partial_model(tmp_path):
    from agents import checkpoints as ck

    class Boom:
        def save(self, path):
            Path(path).write_bytes(b"partial")
            raise OSError("disk full")

    dest = tmp_path / "checkpoints" / "step_0000000001"
    with pytest.raises(OSError, match="disk full"):
        ck.save_model_dir(dest, Boom(), None, {})
    assert not dest.exists() and not list((tmp_path / "checkpoints").iterdir())


def test_time_budget_stops_with_a_checkpoint(tmp_path):
    cfg = tiny_config(tmp_path, "ppo", steps=10_000_000)
    res = train(algo="ppo", config=cfg, seed=0, run_dir=tmp_path / "run", progress_bar=False,
                max_minutes=0.05, argv=["t"], log=quiet)
    assert res.status.startswith("stopped") and res.exit_code == 0 and 0 < res.num_timesteps < 10_000_000
    assert json.loads((res.run_dir / "latest.json").read_text())["num_timesteps"] == res.num_timesteps


def test_sigterm_leaves_a_loadable_checkpoint(tmp_path):
    cfg = tiny_config(tmp_path, "ppo", steps=10_000_000, checkpoint_freq=10_000_000)
    run_dir = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "aero_bench.cli", "train", "--algo", "ppo", "--config", str(cfg), "--seed", "0",
         "--run-dir", str(run_dir), "--no-progress-bar"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 90
        log = run_dir / "train.log"
        while time.time() < deadline and proc.poll() is None:  # wait until it is training
            if log.exists() and "step 1000" in log.read_text():
                break
            time.sleep(0.2)
        assert proc.poll() is None, proc.communicate()
        assert not (run_dir / "latest.json").exists()  # no periodic checkpoint before the signal
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    rec = json.loads((run_dir / "run.json").read_text())
    assert rec["status"] == "interrupted"
    latest = json.loads((run_dir / "latest.json").read_text())
    assert latest["num_timesteps"] == rec["num_timesteps"] > 0
    agent = load_agent(run_dir / latest["path"], trust_pickle=True)
    recs = evaluate_policy(agent, LEADERBOARD[:1], {"duration_s": 1.0})
    assert math.isfinite(recs[0]["J_RH"])
    r2 = train(resume=run_dir, timesteps=latest["num_timesteps"] + 1000, progress_bar=False, argv=["t"], log=quiet)
    assert r2.num_timesteps >= latest["num_timesteps"] + 1000


def test_shipped_names_resolve_or_say_not_shipped():
    from aero_bench.registry import make_policy

    for name in ("ppo", "sac"):
        if (ZOO_DIR / name).exists():
            agent = make_policy(name)
            assert evaluate_policy(agent, LEADERBOARD[:1], {"duration_s": 1.0})[0]["J_RH"] > 0
        else:
            with pytest.raises(ValueError, match=f"'{name}' agent is not shipped yet"):
                make_policy(name)
    with pytest.raises(ValueError, match="unknown policy"):
        make_policy("no-such-policy")
    with pytest.raises(ValueError, match="no agent at"):
        make_policy("runs/no/such/run")
