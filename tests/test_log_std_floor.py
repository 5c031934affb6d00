"""``aero-bench.log_std_min`` (agents.policies.LogStdFloorMixin): the Gaussian's log std is max(log_std, floor); the
floor is validated naming the field, reaches the policy, and survives a save and a load."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

import torch as th  # noqa: E402
from gymnasium import spaces  # noqa: E402

from agents.config import ConfigError, load_config  # noqa: E402
from agents.policies import BoundedMeanMlpPolicy, PrivilegedCriticMlpPolicy, SquashedMlpPolicy  # noqa: E402

ENV = "AeroQuarterCar-v0"
OBS = spaces.Box(-np.inf, np.inf, (5,), np.float32)
ACT = spaces.Box(-1.0, 1.0, (1,), np.float32)


@pytest.mark.parametrize("cls", [BoundedMeanMlpPolicy, PrivilegedCriticMlpPolicy, SquashedMlpPolicy])
@pytest.mark.parametrize("log_std, want", [(-3.0, -1.0), (-0.5, -0.5)])
def test_the_std_is_floored_and_gets_no_gradient_below_the_floor(cls, log_std, want):
    pol = cls(OBS, ACT, lambda _: 1e-3, net_arch=[8], log_std_init=log_std, log_std_min=-1.0)
    obs = th.zeros((4, 5))
    dist = pol.get_distribution(obs)
    np.testing.assert_allclose(dist.distribution.stddev.detach().numpy(), math.exp(want), rtol=1e-6)
    actions = th.full((4, 1), 0.3)
    pol.evaluate_actions(obs, actions)[1].sum().backward()
    assert (pol.log_std.grad.abs().sum().item() == 0.0) == (log_std < -1.0)


def test_without_a_floor_the_std_is_sb3s():
    pol = BoundedMeanMlpPolicy(OBS, ACT, lambda _: 1e-3, net_arch=[8], log_std_init=-3.0)
    np.testing.assert_allclose(pol.get_distribution(th.zeros((2, 5))).distribution.stddev.detach().numpy(),
                               math.exp(-3.0), rtol=1e-6)


def _config(tmp_path, algo: str, **run) -> str:
    data = {ENV: {"n_timesteps": 1000, "policy": "MlpPolicy", "n_envs": 2}, "aero-bench": run}
    p = tmp_path / f"{algo}.yml"
    p.write_text(yaml.safe_dump(data))
    return str(p)


@pytest.mark.parametrize("algo, run, needle", [
    ("sac", {"log_std_min": -1.0}, "only for ppo"),
    ("ppo", {"log_std_min": -1.0}, "action_distribution 'gaussian'"),
    ("ppo", {"log_std_min": "low", "action_distribution": "bounded_mean_gaussian"}, "a number"),
    ("ppo", {"log_std_min": -50, "action_distribution": "bounded_mean_gaussian"}, ">= -20"),
])
def test_config_errors_name_the_field(tmp_path, algo, run, needle):
    with pytest.raises(ConfigError, match="log_std_min") as e:
        load_config(_config(tmp_path, algo, **run), algo)
    assert needle in str(e.value)


def test_the_floor_reaches_the_model_and_survives_save_and_load(tmp_path):
    from stable_baselines3 import PPO

    from agents.train import new_model, training_env

    cfg = load_config(_config(tmp_path, "ppo", backend="native", action_distribution="bounded_mean_gaussian",
                              critic_observation="state", log_std_min=-1.25), "ppo")
    model, _ = new_model(cfg, training_env(cfg, 0), seed=0)
    assert model.policy.log_std_min == -1.25
    model.save(tmp_path / "m.zip")
    assert PPO.load(tmp_path / "m.zip", device="cpu").policy.log_std_min == -1.25
