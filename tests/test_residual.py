"""PPO as a residual on lqg (agents.residual, ``ppo-residual``): it starts as lqg, its features are written once,
its files and configs are checked."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from aero_env.evaluation import evaluate_policy  # noqa: E402

from agents.config import ConfigError, load_config  # noqa: E402
import aero_bench  # noqa: E402, F401  (registers the residual base "lqg")
from agents.residual import FrontEndAgent  # noqa: E402
from agents.weights_only import AgentFormatError, load_agent, load_weights_only  # noqa: E402
from baselines.lqg import LQGPolicy  # noqa: E402
from front_end_helpers import ConstantActor, check_the_wrapper_sees_what_the_agent_sees, front_config, shrunk_config  # noqa: E402,E501
from baselines.residual import LQGResidual  # noqa: E402
CONFIGS = Path(__file__).resolve().parent.parent / "configs"
ENV = "AeroQuarterCar-v0"
SEEDS = [1_000_000, 1_000_001]



def test_a_zero_residual_is_lqg_bit_for_bit():
    agent = FrontEndAgent(ConstantActor(0.0), LQGResidual(1.0))
    a = evaluate_policy(agent, SEEDS, {"duration_s": 5.0})
    b = evaluate_policy(LQGPolicy(), SEEDS, {"duration_s": 5.0})
    for ra, rb in zip(a, b, strict=True):
        assert ra["J_RH"] == rb["J_RH"] and ra["J_C"] == rb["J_C"] and ra["power_rms_w"] == rb["power_rms_w"]


def test_the_command_is_lqg_plus_the_scaled_residual_clipped():
    res = LQGResidual(0.5)
    obs = np.random.default_rng(0).normal(size=(6, 8)).astype(np.float32)
    f, xf, a0 = res.features(obs, None, np.ones(6, bool))
    assert f.shape == (6, 22) and f.dtype == np.float32
    np.testing.assert_array_equal(f[:, :8], obs)
    np.testing.assert_allclose(f[:, 8], a0, rtol=1e-6)
    np.testing.assert_allclose(a0, -(xf @ res.lqg.K))
    r = np.linspace(-1, 1, 6)
    np.testing.assert_array_equal(res.command(a0, r), np.clip(a0 + 0.5 * r, -1, 1))
    # a constant residual moves every command by scale * r until the stop
    agent = FrontEndAgent(ConstantActor(0.2), res)
    act, state = agent.predict(obs, None, np.ones(6, bool))
    np.testing.assert_allclose(act[:, 0], np.clip(a0 + 0.1, -1, 1), rtol=1e-6)
    np.testing.assert_allclose(state, res.next_state(xf, np.clip(a0 + 0.1, -1, 1)))


def test_the_training_wrapper_sees_what_the_agent_sees():
    """The features the policy trains on are the ones the shipped agent computes from the same sensors."""
    check_the_wrapper_sees_what_the_agent_sees({"residual": {"base": "lqg", "scale": 1.0}}, 22)


def _config(tmp_path, algo: str, env_id: str = ENV, **run) -> str:
    return front_config(tmp_path, algo, env_id, {"residual_on": "lqg", **run})


@pytest.mark.parametrize("algo, env_id, run, field, needle", [
    ("sac", ENV, {}, "residual_on", "only for ppo on AeroQuarterCar-v0"),
    ("ppo", "AeroFullCar-v0", {}, "residual_on", "AeroFullCar-v0"),
    ("ppo", ENV, {"residual_scale": 0}, "residual_scale", "> 0"),
    ("ppo", ENV, {"residual_scale": float("inf")}, "residual_scale", "got inf"),
    ("ppo", ENV, {"residual_scale": float("nan")}, "residual_scale", "got nan"),
    ("ppo", ENV, {"residual_on": "mpc"}, "residual_on", "mpc"),
])
def test_config_errors_name_the_residual_field(tmp_path, algo, env_id, run, field, needle):
    with pytest.raises(ConfigError, match=field) as e:
        load_config(_config(tmp_path, algo, env_id, **run), algo)
    assert needle in str(e.value)


def test_a_tiny_residual_run_starts_as_lqg_and_ships_as_a_residual_agent(tmp_path):
    from agents.train import train
    from agents.zoo import export_agent

    cfg = shrunk_config(tmp_path, "ppo_residual.yml", "ppo_residual.yml")
    res = train(algo="ppo", config=cfg, seed=0, run_dir=tmp_path / "run", progress_bar=False, argv=["t"],
                log=lambda msg: None)
    assert res.status == "completed"
    rows = (res.run_dir / "eval.csv").read_text().splitlines()
    j0 = float(rows[1].split(",")[2])  # the evaluation at step 0: the agent is lqg (r = tanh(0) ... ~0)
    lqg = evaluate_policy(LQGPolicy(), [10_000, 10_001], {"duration_s": 1.0})
    assert abs(j0 - np.mean([r["J_RH"] for r in lqg])) < 2e-3

    dest = export_agent(res.run_dir, tmp_path / "zoo" / "ppo_residual")
    from agents.weights_only import main as wo_main

    assert wo_main(["export", str(dest)]) == 0
    manifest = json.loads((dest / "policy.json").read_text())
    assert manifest["residual"] == {"base": "lqg", "scale": 1.0} and manifest["observation_dim"] == 22
    agent = load_agent(dest)
    assert isinstance(agent, FrontEndAgent) and agent.files_sha256
    trusted = load_agent(res.run_dir, trust_pickle=True)
    a = evaluate_policy(agent, SEEDS, {"duration_s": 2.0})
    b = evaluate_policy(trusted, SEEDS, {"duration_s": 2.0})
    for ra, rb in zip(a, b, strict=True):
        assert abs(ra["J_RH"] - rb["J_RH"]) < 1e-9


def test_a_manifest_with_a_bad_residual_is_refused(tmp_path):
    import shutil

    from agents.zoo import ZOO_DIR

    src = ZOO_DIR / "ppo"
    for bad in ({"base": "mpc", "scale": 1.0}, {"base": "lqg", "scale": -1.0}, {"base": "lqg"},
                {"base": "lqg", "scale": float("nan")}):
        d = tmp_path / "agent"
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir()
        shutil.copy(src / "policy.safetensors", d / "policy.safetensors")
        m = json.loads((src / "policy.json").read_text())
        m.pop("observer", None)
        m["residual"] = bad
        (d / "policy.json").write_text(json.dumps(m))
        with pytest.raises(AgentFormatError, match="residual"):
            load_weights_only(d / "policy.json")
