"""``aero-bench.action_range`` (SAC / TD3): validation naming the key and value, the wrapper's map from the
policy's action to the env's (clipped to the stop), and that the weights-only export of a model trained
on the wider Box reproduces the model's actions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from agents.config import ConfigError, load_config  # noqa: E402

ENV = "AeroQuarterCar-v0"


def _write(tmp_path: Path, run: dict) -> Path:
    data = {ENV: {"n_timesteps": 1000, "policy": "MlpPolicy"}, "aero-bench": run}
    p = tmp_path / "c.yml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("value, algo, needles", [
    (0.0, "sac", ["aero-bench.action_range", "> 0", "0.0"]),
    (-2.0, "td3", ["aero-bench.action_range", "-2.0"]),
    ("2", "sac", ["aero-bench.action_range", "'2'"]),
    (float("inf"), "sac", ["aero-bench.action_range", "finite", "inf"]),
    (True, "sac", ["aero-bench.action_range", "True"]),
    (2.0, "ppo", ["aero-bench.action_range", "only for sac and td3", "ppo"]),
])
def test_action_range_errors_name_the_key(tmp_path, value, algo, needles):
    with pytest.raises(ConfigError) as e:
        load_config(_write(tmp_path, {"action_range": value}), algo)
    for n in needles:
        assert n in str(e.value), (n, str(e.value))


def test_action_range_typo_is_unknown_key(tmp_path):
    with pytest.raises(ConfigError, match="aero-bench.action_rang.*unknown key.*action_range"):
        load_config(_write(tmp_path, {"action_rang": 2.0}), "sac")


def test_action_range_is_parsed(tmp_path):
    assert load_config(_write(tmp_path, {"action_range": 2}), "sac").run.action_range == 2.0
    assert load_config(_write(tmp_path, {"action_range": 1.5}), "td3").run.action_range == 1.5
    assert load_config(_write(tmp_path, {}), "sac").run.action_range is None


def _venv(action_range):
    from agents.envs import make_training_vec_env

    return make_training_vec_env({"duration_s": 0.05, "record_metrics": False}, 2, seed=0, backend="dummy",
                                 reward_baseline="none", action_range=action_range)


def test_wrapper_clips_to_the_stop():
    from agents.envs import ActionRangeVecEnv

    venv = _venv(2.0)
    assert type(venv).__doc__ == ActionRangeVecEnv.__doc__
    assert np.all(venv.action_space.low == -2.0) and np.all(venv.action_space.high == 2.0)
    a = np.array([[1.5], [-0.3]], dtype=np.float32)
    np.testing.assert_array_equal(venv.to_env(a), np.array([[1.0], [-0.3]], dtype=np.float32))
    b = np.array([[-2.0], [0.999]], dtype=np.float32)
    np.testing.assert_array_equal(venv.to_env(b), np.array([[-1.0], [0.999]], dtype=np.float32))
    # the env sees the clipped action: stepping 1.5 and 1.0 from the same road gives the same car
    outs = []
    for act in (1.5, 1.0):
        v = _venv(2.0)
        v.reset()
        obs, rew, _, _ = v.step(np.full((2, 1), act, dtype=np.float32))
        outs.append((obs, rew))
        v.close()
    np.testing.assert_array_equal(outs[0][0], outs[1][0])
    np.testing.assert_array_equal(outs[0][1], outs[1][1])
    venv.close()
    with pytest.raises(ValueError, match="action_range"):
        _venv(0.0)


def test_weights_only_export_reproduces_the_wider_box():
    from stable_baselines3 import SAC

    from agents.weights_only import policy_from_sb3

    venv = _venv(2.0)
    model = SAC("MlpPolicy", venv, policy_kwargs={"net_arch": [8, 8]}, learning_starts=0, seed=0, device="cpu")
    with __import__("torch").no_grad():  # drive the mean far out so some actions pass the stop
        model.actor.mu.weight.mul_(50.0)
    pol = policy_from_sb3(model)
    assert pol.low.tolist() == [-2.0] and pol.high.tolist() == [2.0]
    obs = np.random.default_rng(0).normal(size=(64, venv.observation_space.shape[0])).astype(np.float32)
    want, _ = model.predict(obs, deterministic=True)
    got, _ = pol.predict(obs, deterministic=True)
    np.testing.assert_allclose(got, want, atol=1e-5)
    assert np.abs(want).max() > 1.0  # beyond the stop: the env clips it (the wrapper in training)
    venv.close()


def test_off_policy_n_steps_key(tmp_path):
    data = {ENV: {"n_timesteps": 1000, "policy": "MlpPolicy", "n_steps": 10}}
    p = tmp_path / "n.yml"
    p.write_text(yaml.safe_dump(data))
    assert load_config(p, "sac").hyperparams["n_steps"] == 10
    data[ENV]["n_steps"] = 0
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"AeroQuarterCar-v0\.n_steps.*0"):
        load_config(p, "td3")
