"""The privileged critic (``critic_observation: state``): what the critic reads, what the actor reads, the export."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

import torch as th  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402

from agents.config import ConfigError, load_config  # noqa: E402
from agents.envs import make_training_vec_env  # noqa: E402
from agents.policies import BoundedMeanMlpPolicy, PrivilegedCriticMlpPolicy, SquashedMlpPolicy  # noqa: E402
from agents.weights_only import policy_from_sb3, verify_against_sb3  # noqa: E402

ENV = {"duration_s": 0.05, "record_metrics": False}  # 10 steps: an episode ends inside the test


def _venvs(n: int = 3, seed: int = 7):
    kw = {"backend": "native", "reward_baseline": "passive_twin"}
    return (make_training_vec_env(ENV, n, seed, **kw),
            make_training_vec_env(ENV, n, seed, critic_observation="state", **kw))


def test_the_critic_entries_are_the_car_and_twin_states_after_the_unchanged_sensors():
    plain, priv = _venvs()
    assert priv.sensor_dim == 8 and priv.observation_space.shape == (8 + 21 + 21,)
    car, twin = priv.cores
    o0, p0 = plain.reset(), priv.reset()
    np.testing.assert_array_equal(p0[:, :8], o0)
    rng = np.random.default_rng(0)
    for t in range(12):
        a = rng.uniform(-1, 1, size=(3, 1)).astype(np.float32)
        before = np.concatenate([car.x, twin.x], axis=1).astype(np.float32)
        o, r, d, info = plain.step(a)
        p, rp, dp, infop = priv.step(a)
        np.testing.assert_array_equal(p[:, :8], o)  # the sensors, bit for bit
        np.testing.assert_array_equal(rp, r)
        np.testing.assert_array_equal(dp, d)
        np.testing.assert_array_equal(p[:, 8:29], car.x.astype(np.float32))
        np.testing.assert_array_equal(p[:, 29:], twin.x.astype(np.float32))
        assert not np.any(p[:, 29 + 5])  # the twin's alpha: passive
        if d.any():  # an episode's end: the terminal observation carries the states one step before it
            assert t == 9 and d.all()
            for i in range(3):
                term = infop[i]["terminal_observation"]
                np.testing.assert_array_equal(term[:8], info[i]["terminal_observation"])
                np.testing.assert_array_equal(term[8:], before[i])
    assert t == 11


def _model(policy=BoundedMeanMlpPolicy):
    _, priv = _venvs(2)
    return PPO(policy, priv, n_steps=16, batch_size=16, seed=0, device="cpu",
               policy_kwargs={"net_arch": {"pi": [16, 16], "vf": [16, 16]}, "actor_inputs": priv.sensor_dim})


@pytest.mark.parametrize("policy", [BoundedMeanMlpPolicy, SquashedMlpPolicy, PrivilegedCriticMlpPolicy])
def test_the_actor_reads_the_sensors_only_and_the_critic_reads_everything(policy):
    model = _model(policy)
    obs = th.as_tensor(np.random.default_rng(1).normal(size=(64, 50)), dtype=th.float32)
    other = obs.clone()
    other[:, 8:] = th.as_tensor(np.random.default_rng(2).normal(size=(64, 42)), dtype=th.float32)
    with th.no_grad():
        a1, a2 = model.policy._predict(obs, True), model.policy._predict(other, True)
        v1, v2 = model.policy.predict_values(obs), model.policy.predict_values(other)
        lp1 = model.policy.evaluate_actions(obs, a1)[1]
        lp2 = model.policy.evaluate_actions(other, a1)[1]
    assert th.equal(a1, a2) and th.equal(lp1, lp2)
    assert (v1 - v2).abs().min() > 0  # every sample's value moved
    assert model.policy.mlp_extractor.policy_net[0].in_features == 8
    assert model.policy.mlp_extractor.value_net[0].in_features == 50


def test_a_privileged_critic_model_exports_its_actor_on_the_sensors(tmp_path):
    from stable_baselines3.common.vec_env import VecNormalize

    _, priv = _venvs(2)
    vn = VecNormalize(priv, norm_obs=True, norm_reward=False)
    model = PPO(BoundedMeanMlpPolicy, vn, n_steps=16, batch_size=16, seed=0, device="cpu",
                policy_kwargs={"net_arch": {"pi": [16, 16], "vf": [16, 16]}, "actor_inputs": 8})
    model.learn(64)
    model.save(tmp_path / "m")
    loaded = PPO.load(tmp_path / "m", device="cpu")  # the actor's size survives the save
    assert loaded.policy.mlp_extractor.actor_inputs == 8
    pol = policy_from_sb3(loaded, vn)
    assert pol.obs_dim == 8 and pol.obs_mean.shape == (8,)
    np.testing.assert_array_equal(pol.obs_mean, vn.obs_rms.mean[:8])
    assert verify_against_sb3(pol, loaded, vn) < 1e-6


def _config(tmp_path, algo: str, **run) -> str:
    data = {"AeroQuarterCar-v0": {"n_timesteps": 1000, "policy": "MlpPolicy", "n_envs": 2},
            "aero-bench": {"backend": "native", **run}}
    p = tmp_path / f"{algo}.yml"
    p.write_text(yaml.safe_dump(data))
    return str(p)


@pytest.mark.parametrize("algo, run, needle", [
    ("sac", {"critic_observation": "state"}, "only for ppo with backend: native"),
    ("ppo", {"critic_observation": "state", "backend": "dummy"}, "backend 'dummy'"),
    ("ppo", {"critic_observation": "simulator"}, "simulator"),
])
def test_config_errors_name_critic_observation(tmp_path, algo, run, needle):
    with pytest.raises(ConfigError, match="critic_observation") as e:
        load_config(_config(tmp_path, algo, **run), algo)
    assert needle in str(e.value)


def test_gaussian_with_a_privileged_critic_takes_actor_inputs(tmp_path):
    cfg = load_config(_config(tmp_path, "ppo", critic_observation="state"), "ppo")
    assert cfg.policy_class() is PrivilegedCriticMlpPolicy
    with pytest.raises(ValueError, match="backend='native'"):
        make_training_vec_env(ENV, 2, 0, backend="dummy", critic_observation="state")
