"""The actuator interface: every registered env id is an actuator of the one core."""

import gymnasium as gym
import pytest

import aero_env  # noqa: F401
from aero_env.actuators import ACTUATORS, Actuator, actuator_name_for_env_id
from aero_env.evaluation import evaluate_policy
from aero_env.policy import Policy


@pytest.mark.parametrize("name", sorted(ACTUATORS))
def test_each_actuator_is_a_registered_env_on_the_one_core(name):
    cls = ACTUATORS[name]
    assert issubclass(cls, Actuator) and cls.name == name
    assert actuator_name_for_env_id(cls.env_id) == name
    env = gym.make(cls.env_id, duration_s=0.5, max_episode_steps=100)
    core = env.unwrapped.core
    assert type(core.actuator) is cls and core.backend in cls.backends
    assert core.extra_signals == cls.extra_signals
    assert set(cls.extra_metrics.values()) == set(cls.extra_signals)
    obs, _ = env.reset(seed=0)
    assert obs[-1] == pytest.approx(core.actuator.rest_action(), abs=1e-7)  # previous_action at reset


def test_an_unknown_env_id_is_refused_by_name():
    with pytest.raises(ValueError, match="'AeroFlyingCar-v0'"):
        actuator_name_for_env_id("AeroFlyingCar-v0")

    class Elsewhere(Policy):
        name = "elsewhere"
        env_id = "AeroFlyingCar-v0"

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return observation[:, :1] * 0.0, state

    with pytest.raises(ValueError, match="policy 'elsewhere'.*AeroFlyingCar-v0"):
        evaluate_policy(Elsewhere(), seeds=[0], env_kwargs={"duration_s": 0.5})
