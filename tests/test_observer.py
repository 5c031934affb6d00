"""The Kalman observer (agents.residual, ``observer: kalman``; the shipped ``ppo``'s memory): the actor reads the
sensors and ``lqg``'s own Kalman estimate and commands alone; its features are written once, its files and configs
are checked."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from aero_env.evaluation import evaluate_policy  # noqa: E402

from agents.config import ConfigError, load_config  # noqa: E402
import aero_bench  # noqa: E402, F401  (registers the observer "kalman")
from agents.residual import FrontEndAgent  # noqa: E402
from agents.weights_only import AgentFormatError, load_agent, load_weights_only  # noqa: E402
from baselines.lqg import LQGPolicy  # noqa: E402
from front_end_helpers import ConstantActor, check_the_wrapper_sees_what_the_agent_sees, front_config, shrunk_config  # noqa: E402,E501
from baselines.residual import KalmanObserver  # noqa: E402

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
ENV = "AeroQuarterCar-v0"
SEEDS = [1_000_000, 1_000_001]


class LinearActor:
    """``r = -K x`` on the observer's features (the estimate unscaled): ``lqg``'s law, written as an actor."""

    name = "linear"

    def __init__(self, obs: KalmanObserver) -> None:
        self.K, self.scale, self.n_sensors = obs.lqg.K, 1.0 / obs.inv_scale, 8

    def predict(self, features, state=None, episode_start=None, deterministic=True):
        x = features[:, self.n_sensors:].astype(np.float64) * self.scale
        return (-(x @ self.K))[:, None].astype(np.float32), None



def test_lqg_law_on_the_observer_is_lqg():
    """The estimate the actor reads is ``lqg``'s own: ``lqg``'s gain on it drives the car as ``lqg`` does (to the
    features' float32 rounding; the command is the actor's alone)."""
    a = evaluate_policy(FrontEndAgent(LinearActor(KalmanObserver()), KalmanObserver()), SEEDS, {"duration_s": 5.0})
    b = evaluate_policy(LQGPolicy(), SEEDS, {"duration_s": 5.0})
    for ra, rb in zip(a, b, strict=True):
        assert ra["J_RH"] == pytest.approx(rb["J_RH"], rel=2e-5) and ra["J_C"] == pytest.approx(rb["J_C"], rel=2e-5)


def test_the_features_are_the_sensors_and_the_scaled_estimate_and_the_command_is_the_actors():
    obs = KalmanObserver()
    rng = np.random.default_rng(0)
    y = rng.normal(size=(6, 8)).astype(np.float32)
    f, xf, a0 = obs.features(y, None, np.ones(6, bool))
    assert f.shape == (6, obs.feature_dim(8)) == (6, 21) and f.dtype == np.float32
    np.testing.assert_array_equal(f[:, :8], y)
    np.testing.assert_array_equal(xf, obs.lqg._estimate(y.astype(np.float64), None, np.ones(6, bool)))
    np.testing.assert_allclose(f[:, 8:], xf * obs.inv_scale, rtol=1e-6)
    np.testing.assert_array_equal(a0, 0.0)
    agent = FrontEndAgent(ConstantActor(1.7), obs)  # beyond the stop: clipped
    act, state = agent.predict(y, None, np.ones(6, bool))
    np.testing.assert_array_equal(act, 1.0)
    np.testing.assert_allclose(state, obs.lqg._predict(xf, np.ones(6)))


def test_the_estimate_is_memory():
    """Two cars with the same sensors now and different pasts read different features."""
    obs = KalmanObserver()
    y = np.zeros((2, 8), np.float32)
    xp = np.zeros((2, obs.n))
    xp[1] = obs.lqg._predict(np.full((1, obs.n), 0.01), np.ones(1))[0]
    f, _, _ = obs.features(y, xp, np.zeros(2, bool))
    np.testing.assert_array_equal(f[0, :8], f[1, :8])
    assert np.abs(f[0, 8:] - f[1, 8:]).max() > 1e-3


def test_the_training_wrapper_sees_what_the_agent_sees():
    """The features the policy trains on are the ones the shipped agent computes from the same sensors."""
    check_the_wrapper_sees_what_the_agent_sees({"observer": "kalman"}, 21)


def _config(tmp_path, algo: str, env_id: str = ENV, **run) -> str:
    return front_config(tmp_path, algo, env_id, {"observer": "kalman", **run})


@pytest.mark.parametrize("algo, env_id, run, needle", [
    ("ppo", "AeroFullCar-v0", {}, "AeroFullCar-v0"),
    ("ppo", ENV, {"residual_on": "lqg"}, "without residual_on"),
    ("ppo", ENV, {"observer": "luenberger"}, "luenberger"),
])
def test_config_errors_name_the_observer_field(tmp_path, algo, env_id, run, needle):
    with pytest.raises(ConfigError, match="observer") as e:
        load_config(_config(tmp_path, algo, env_id, **run), algo)
    assert needle in str(e.value)


def test_a_tiny_observer_run_ships_as_a_front_end_agent(tmp_path):
    from agents.train import train
    from agents.weights_only import main as wo_main
    from agents.zoo import export_agent

    assert yaml.safe_load((CONFIGS / "ppo.yml").read_text())["aero-bench"]["observer"] == "kalman"
    cfg = shrunk_config(tmp_path, "ppo.yml", "ppo.yml")
    res = train(algo="ppo", config=cfg, seed=0, run_dir=tmp_path / "run", progress_bar=False, argv=["t"],
                log=lambda msg: None)
    assert res.status == "completed"
    dest = export_agent(res.run_dir, tmp_path / "zoo" / "ppo")
    assert wo_main(["export", str(dest)]) == 0
    manifest = json.loads((dest / "policy.json").read_text())
    assert manifest["observer"] == "kalman" and "residual" not in manifest and manifest["observation_dim"] == 21
    agent = load_agent(dest)
    assert isinstance(agent, FrontEndAgent) and isinstance(agent.front, KalmanObserver) and agent.files_sha256
    a = evaluate_policy(agent, SEEDS, {"duration_s": 2.0})
    b = evaluate_policy(load_agent(res.run_dir, trust_pickle=True), SEEDS, {"duration_s": 2.0})
    for ra, rb in zip(a, b, strict=True):
        assert abs(ra["J_RH"] - rb["J_RH"]) < 1e-9


@pytest.mark.parametrize("entries, needle", [
    ({"observer": "luenberger"}, "luenberger"),
    ({"observer": "kalman", "residual": {"base": "lqg", "scale": 1.0}}, "exclude each other"),
])
def test_a_manifest_with_a_bad_observer_is_refused(tmp_path, entries, needle):
    from agents.zoo import ZOO_DIR

    src = ZOO_DIR / "ppo_residual"
    d = tmp_path / "agent"
    d.mkdir()
    shutil.copy(src / "policy.safetensors", d / "policy.safetensors")
    m = json.loads((src / "policy.json").read_text())
    m.update(entries)
    (d / "policy.json").write_text(json.dumps(m))
    with pytest.raises(AgentFormatError, match=needle):
        load_weights_only(d / "policy.json")
