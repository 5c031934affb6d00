"""Bad input to the environments is refused at construction, naming the field and the value (issue 11)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

import aero_env  # noqa: F401
from aero_env import metrics
from aero_env.config import make_config
from aero_env.evaluation import evaluate_policy
from aero_env.policy import Policy

ENVS = ["AeroQuarterCar-v0", "AeroQuarterCarDamper-v0"]


def _vec(env_id, n=2, **kw):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)


@pytest.mark.parametrize("env_id", ENVS)
def test_a_flat_road_is_refused_everywhere(env_id):
    """IRI 0 leaves the passive normalisers (and so the reward and the indexes) undefined."""
    with pytest.raises(ValueError, match=r"iri must lie in \[0.0001, 50\].*got 0"):
        gym.make(env_id, iri=0.0)
    with pytest.raises(ValueError, match=r"iri must lie in"):
        _vec(env_id, iri=0)
    with pytest.raises(ValueError, match=r"randomize\['iri'\] must lie in"):
        _vec(env_id, randomize={"iri": (0.0, 3.0)})
    with pytest.raises(ValueError, match=r"conditions\[1\]\['iri'\] must lie in"):
        _vec(env_id, conditions=[{}, {"iri": 0.0}])


def test_evaluate_refuses_a_flat_road_before_running():
    class Zero(Policy):
        name = "zero"

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros((len(observation), 1), np.float32), state

    with pytest.raises(ValueError, match="iri must lie in"):
        evaluate_policy(Zero(), seeds=[0, 1], env_kwargs={"iri": 0.0, "duration_s": 2.0})


@pytest.mark.parametrize("kwargs, field", [
    ({"record_metrics": "false"}, "record_metrics"),
    ({"car": {"sprung_mass": True}}, "sprung_mass"),
    ({"speed_kmh": True}, "speed_kmh"),
    ({"airfoil": {"area": 0.1}}, "airfoil_area"),
])
def test_booleans_and_strings_do_not_pass_as_numbers_or_flags(kwargs, field):
    with pytest.raises((TypeError, ValueError), match=field):
        gym.make("AeroQuarterCar-v0", **kwargs)


def test_booleans_do_not_pass_as_conditions_or_counts():
    with pytest.raises(ValueError, match=r"conditions\[0\]\['speed_kmh'\]"):
        _vec("AeroQuarterCar-v0", n=1, conditions=[{"speed_kmh": True}])
    with pytest.raises(ValueError, match="num_envs"):
        _vec("AeroQuarterCar-v0", n=True)


@pytest.mark.parametrize("randomize, field", [
    ({"speed_kmh": (0.1, 0.4)}, "speed_kmh"),
    ({"airfoil_area": (0.0, 0.1)}, "airfoil_area"),
    ({"speed_kmh": (150, 1e6)}, "speed_kmh"),
])
def test_randomize_ranges_meet_the_keyword_bounds_at_construction(randomize, field):
    with pytest.raises(ValueError, match=rf"randomize\['{field}'\] must lie in"):
        _vec("AeroQuarterCar-v0", randomize=randomize)


@pytest.mark.parametrize("kwargs, field", [
    ({"speed_kmh": 1e6}, "speed_kmh"),
    ({"servo": {"bandwidth_hz": 1e6}}, "bandwidth_hz"),
    ({"control_hz": 1e-5}, "control_hz"),
    ({"physics_hz": 1e9, "control_hz": 1000.0}, "physics_hz"),
    ({"airfoil_area": 50.0}, "airfoil_area"),
])
def test_absurd_parameters_get_a_plausibility_message_not_a_linalg_error(kwargs, field):
    with pytest.raises(ValueError, match=rf"{field} must lie in \[.*plausible range"):
        gym.make("AeroQuarterCar-v0", **kwargs)


@pytest.mark.parametrize("steps", [0, -3, True])
def test_max_episode_steps_must_be_positive(steps):
    with pytest.raises(ValueError, match="max_episode_steps"):
        _vec("AeroQuarterCar-v0", max_episode_steps=steps)


@pytest.mark.parametrize("env_id", ENVS)
def test_stepping_needs_a_reset_first_and_after_the_episode_ends(env_id):
    vec = _vec(env_id)
    with pytest.raises(ResetNeeded):
        vec.step(np.zeros((2, 1), np.float32))
    env = gym.make(env_id, duration_s=0.5, max_episode_steps=100).unwrapped
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(1, np.float32))
    env.reset(seed=0)
    for _ in range(100):
        _, _, _, truncated, _ = env.step(np.zeros(1, np.float32))
    assert truncated
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(1, np.float32))
    env.reset()
    env.step(np.zeros(1, np.float32))


def test_construction_does_not_cost_in_proportion_to_the_episode(monkeypatch):
    """The construction-time check of the episode-end metrics runs on a few Welch segments, not on a
    synthetic record of the whole episode (a 1e5 s episode took 35 s and 2.2 GB to build)."""
    seen = []
    real = metrics.episode_metrics

    def spy(signals, *args, **kwargs):
        seen.append(next(iter(signals.values())).shape[-1])
        return real(signals, *args, **kwargs)

    monkeypatch.setattr(metrics, "episode_metrics", spy)
    make_config(duration_s=1e5)
    make_config(duration_s=2.0)
    cap = int(4 * metrics.DEFAULT_SEGMENT_S * 200) + 16  # four Welch segments at 200 Hz
    assert seen == [cap, 400]  # (a short episode is checked at its own length)


def test_welch_records_that_cannot_fit_are_refused_before_allocation(monkeypatch):
    import aero_env.core as core

    monkeypatch.setattr(core, "physical_memory_bytes", lambda: 64 << 20)  # a 64 MiB machine
    with pytest.raises(ValueError, match=r"duration_s=600 .*GiB of Welch records.*metrics='streaming'"):
        _vec("AeroQuarterCar-v0", n=8, duration_s=600.0, metrics="welch")
    _vec("AeroQuarterCar-v0", n=8, duration_s=600.0, metrics="streaming")  # no records: fine


def test_a_profile_file_that_is_not_text_names_the_file(tmp_path):
    import os

    bad = tmp_path / "profile.csv"
    bad.write_bytes(b"\xff\xfe\x00 not text")
    with pytest.raises(ValueError, match=r"profile file .*profile.csv.* is not UTF-8"):
        gym.make("AeroQuarterCar-v0", road_model="profile", profile=str(bad))
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)  # never opened: not a regular file
    with pytest.raises(FileNotFoundError, match="not a regular file"):
        gym.make("AeroQuarterCar-v0", road_model="profile", profile=str(fifo))


def test_a_training_config_that_is_not_text_names_the_file(tmp_path):
    from agents.config import ConfigError, load_config

    bad = tmp_path / "ppo.yml"
    bad.write_bytes(b"\xff\xfe not text")
    with pytest.raises(ConfigError, match=r"ppo.yml: not UTF-8"):
        load_config(bad, algo="ppo")
