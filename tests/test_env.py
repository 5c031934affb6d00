"""The Gymnasium interface of ``AeroQuarterCar-v0`` (issue 2): single env, native vector env,
registration, determinism, pickling, actions, bad input, road models, randomisation, render.

Every test asserts something that could be wrong.  Episodes are short (``duration_s``)
wherever the full 10 s is not the point.
"""

from __future__ import annotations

import math
import os
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import aero_env
from aero_env.env import AeroQuarterCarEnv
from aero_env.observation import FULL_STATE_NAMES, SENSOR_NAMES, observation_scales
from aero_env.vector_env import AeroQuarterCarVectorEnv

ENV_ID = "AeroQuarterCar-v0"

#: Keys issue 2 requires in ``info["metrics"]`` at the end of an episode.
METRIC_KEYS = (
    "J_RH", "J_C", "road_holding_improvement_pct", "comfort_improvement_pct", "power_rms_w",
    "tire_deflection_rms_m", "passive_tire_deflection_rms_m", "chassis_accel_rms_mps2",
    "passive_chassis_accel_rms_mps2", "road_height_rms_m", "alpha_saturation_fraction",
    "wheel_liftoff_fraction", "speed_kmh", "iri", "airfoil_area", "control_hz",
)
#: The numeric performance metrics (no condition entries).
PERF_KEYS = METRIC_KEYS[:12]

FULL_RANDOMIZE = {"speed_kmh": (150, 250), "iri": (2, 5), "airfoil_area": (0.05, 0.15)}


def make(**kw) -> gym.Env:
    return gym.make(ENV_ID, **kw)


def make_vec(num_envs: int, **kw):
    return gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kw)


def run_episode(env: gym.Env, actions: np.ndarray, seed: int | None = None):
    """Step through ``actions`` (or until truncation); return obs, rewards, last info."""
    obs, _ = env.reset(seed=seed)
    obs_list, rewards = [obs.copy()], []
    info: dict = {}
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        obs_list.append(obs.copy())
        rewards.append(r)
        assert term is False
        if trunc:
            break
    return np.array(obs_list), np.array(rewards), info


def episode_steps(env: gym.Env) -> int:
    return env.unwrapped.core.max_steps


# ---------------------------------------------------------------- 1. check_env, spaces
@pytest.mark.parametrize("observation", ["sensors", "full_state"])
def test_check_env_unwrapped_passes_without_warnings(observation):
    env = make(observation=observation, duration_s=0.5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


def test_check_env_on_wrapped_env_only_warns_about_the_wrapper():
    env = make(duration_s=0.5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    messages = [str(w.message) for w in caught]
    # Gymnasium always warns that a wrapped env is not env.unwrapped; nothing else may appear.
    assert all("different from the unwrapped version" in m for m in messages), messages


@pytest.mark.parametrize("observation, dim, names",
                         [("sensors", 8, SENSOR_NAMES), ("full_state", 22, FULL_STATE_NAMES)])
def test_spaces(observation, dim, names):
    env = make(observation=observation, duration_s=0.5)
    a = env.action_space
    assert isinstance(a, gym.spaces.Box)
    assert a.shape == (1,) and a.dtype == np.float32
    assert np.all(a.low == -1.0) and np.all(a.high == 1.0)
    o = env.observation_space
    assert isinstance(o, gym.spaces.Box)
    assert o.shape == (dim,) and o.dtype == np.float32
    assert len(names) == dim and env.unwrapped.observation_names == names
    obs, _ = env.reset(seed=0)
    assert obs.shape == (dim,) and obs.dtype == np.float32 and obs in o
    assert len(observation_scales(observation)) == dim


# ---------------------------------------------------------------- 2. registration
def test_registration():
    assert aero_env.ENV_ID == ENV_ID
    spec = gym.spec(ENV_ID)
    assert spec.max_episode_steps == 2000
    assert spec.entry_point == "aero_env.env:AeroQuarterCarEnv"
    assert spec.vector_entry_point == "aero_env.vector_env:AeroQuarterCarVectorEnv"
    env = make()
    assert isinstance(env.unwrapped, AeroQuarterCarEnv)
    assert env.spec.max_episode_steps == 2000


def test_make_vec_vector_entry_point():
    vec = make_vec(4)
    assert isinstance(vec.unwrapped, AeroQuarterCarVectorEnv)
    assert vec.num_envs == 4
    assert vec.observation_space.shape == (4, 8) and vec.observation_space.dtype == np.float32
    assert vec.action_space.shape == (4, 1) and vec.single_action_space.shape == (1,)
    obs, info = vec.reset(seed=0)
    assert obs.shape == (4, 8) and obs.dtype == np.float32 and obs in vec.observation_space
    # the four cars are seeded 0..3: different roads, different observations
    assert len({o.tobytes() for o in obs}) == 4
    obs, rew, term, trunc, info = vec.step(vec.action_space.sample())
    assert obs.shape == (4, 8) and rew.shape == (4,) and term.shape == trunc.shape == (4,)
    assert not term.any() and not trunc.any()
    assert np.all(np.isfinite(rew)) and np.all(rew <= 0)
    assert set(info["reward_terms"]) == {"road_holding"} and info["reward_terms"]["road_holding"].shape == (4,)
    vec.close()


# ---------------------------------------------------------------- 3. vector env == N single envs
def compare_vector_to_singles(kw: dict, n: int = 3, seed: int = 10, action_seed: int = 1234) -> dict:
    """Run a vector env of n cars and n single envs side by side over 2.5 episodes.

    Observations must agree bitwise (they are float32, rounded from float64 that agree to
    round-off), rewards to 1e-12 (the batched matrix products round differently from the
    single-car ones: measured differences ~1e-13), truncations exactly, metrics to 1e-12.
    """
    vec = make_vec(n, **kw)
    # like for like: the single envs use the vector env's metrics mode (its default is
    # "streaming", the single env's "welch")
    singles = [make(**{**kw, "metrics": vec.unwrapped.metrics}) for _ in range(n)]
    T = episode_steps(singles[0])
    assert vec.unwrapped.limit == T
    vobs, _ = vec.reset(seed=seed)
    sres = [e.reset(seed=seed + i) for i, e in enumerate(singles)]
    np.testing.assert_array_equal(vobs, np.stack([o for o, _ in sres]))
    conditions = [[info["condition"]] for _, info in sres]
    rng = np.random.default_rng(action_seed)
    ends = auto_resets = 0
    pending_reset = False
    rewards_bitwise = True
    for _ in range(int(2.5 * T) + 2):
        actions = rng.uniform(-1.5, 1.5, (n, 1)).astype(np.float32)
        vobs, vrew, vterm, vtrunc, vinfo = vec.step(actions)
        assert not vterm.any()
        if pending_reset:
            # NEXT_STEP auto-reset: the first obs of the new episode, reward 0, action ignored
            assert not vtrunc.any()
            np.testing.assert_array_equal(vrew, 0.0)
            for i, e in enumerate(singles):
                o, info = e.reset()
                conditions[i].append(info["condition"])
                np.testing.assert_array_equal(vobs[i], o)
            pending_reset = False
            auto_resets += 1
            continue
        res = [e.step(actions[i]) for i, e in enumerate(singles)]
        np.testing.assert_array_equal(vobs, np.stack([r[0] for r in res]))
        srew = np.array([r[1] for r in res])
        np.testing.assert_allclose(vrew, srew, rtol=1e-12, atol=1e-12)
        rewards_bitwise &= bool(np.array_equal(vrew, srew))
        strunc = np.array([r[3] for r in res])
        np.testing.assert_array_equal(vtrunc, strunc)
        assert not any(r[2] for r in res)
        for k, v in vinfo["reward_terms"].items():
            np.testing.assert_allclose(v, [r[4]["reward_terms"][k] for r in res], rtol=1e-12, atol=1e-12)
        if strunc.any():
            assert strunc.all()
            assert vinfo["_metrics"].all()
            for i, r in enumerate(res):
                m = r[4]["metrics"]
                for key in METRIC_KEYS:
                    if m[key] is None:
                        assert np.isnan(vinfo["metrics"][key][i]), key
                    else:
                        assert vinfo["metrics"][key][i] == pytest.approx(m[key], rel=1e-12, abs=1e-12), key
            ends += 1
            pending_reset = True
        else:
            assert "metrics" not in vinfo and all("metrics" not in r[4] for r in res)
    assert ends == 2 and auto_resets == 2
    vec.close()
    return {"conditions": conditions, "rewards_bitwise": rewards_bitwise}


@pytest.mark.parametrize("metrics", [None, "welch"])
def test_vector_env_equals_single_envs(metrics):
    kw = {"duration_s": 0.5} if metrics is None else {"duration_s": 0.5, "metrics": metrics}
    out = compare_vector_to_singles(kw)
    # fixed condition: every car and every episode is nominal
    assert all(c["speed_kmh"] == 200.0 and c["iri"] == 3.5 for cs in out["conditions"] for c in cs)


# ---------------------------------------------------------------- 4. determinism
def test_same_seed_gives_bit_identical_episodes():
    rng = np.random.default_rng(7)
    actions = rng.uniform(-1, 1, (1000, 1)).astype(np.float32)
    kw = {"duration_s": 0.5, "observation": "full_state"}
    o1, r1, i1 = run_episode(make(**kw), actions, seed=42)
    o2, r2, i2 = run_episode(make(**kw), actions, seed=42)
    assert len(r1) == 100
    assert o1.tobytes() == o2.tobytes()
    assert r1.tobytes() == r2.tobytes()
    assert i1["metrics"] == i2["metrics"]


def test_different_seed_gives_different_road():
    kw = {"duration_s": 0.5, "observation": "full_state"}
    actions = np.zeros((100, 1), np.float32)
    o1, _, i1 = run_episode(make(**kw), actions, seed=1)
    o2, _, i2 = run_episode(make(**kw), actions, seed=2)
    road = FULL_STATE_NAMES.index("road_height")
    assert not np.allclose(o1[:, road], o2[:, road])
    assert i1["metrics"]["road_height_rms_m"] != i2["metrics"]["road_height_rms_m"]


def test_unseeded_reset_continues_deterministically():
    kw = {"duration_s": 0.25}
    actions = np.random.default_rng(3).uniform(-1, 1, (50, 1)).astype(np.float32)
    a, b = make(**kw), make(**kw)
    oa1, ra1, _ = run_episode(a, actions, seed=5)
    ob1, rb1, _ = run_episode(b, actions, seed=5)
    oa2, ra2, ia2 = run_episode(a, actions, seed=None)
    ob2, rb2, ib2 = run_episode(b, actions, seed=None)
    assert oa1.tobytes() == ob1.tobytes() and ra1.tobytes() == rb1.tobytes()
    assert oa2.tobytes() == ob2.tobytes() and ra2.tobytes() == rb2.tobytes()
    assert ia2["metrics"] == ib2["metrics"]
    # the second episode is a new road, not a replay of the first
    assert not np.allclose(oa1, oa2)


# ---------------------------------------------------------------- 5. pickling
def test_pickle_round_trip_mid_episode():
    env = make(duration_s=0.5, observation="full_state").unwrapped
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(37):
        env.step(rng.uniform(-1, 1, 1).astype(np.float32))
    copy = pickle.loads(pickle.dumps(env))
    assert copy is not env
    np.testing.assert_array_equal(copy.core.x, env.core.x)
    finished = False
    for _ in range(100):
        a = rng.uniform(-1, 1, 1).astype(np.float32)
        o1, r1, t1, tr1, i1 = env.step(a)
        o2, r2, t2, tr2, i2 = copy.step(a)
        assert o1.tobytes() == o2.tobytes() and r1 == r2 and tr1 == tr2
        if tr1:
            assert i1["metrics"] == i2["metrics"]
            finished = True
            break
    assert finished
    # the next reset (unseeded) continues the same generator in both
    np.testing.assert_array_equal(env.reset()[0], copy.reset()[0])


# ---------------------------------------------------------------- 6. step contract
def test_step_returns_fresh_arrays():
    kw = {"duration_s": 0.5, "observation": "full_state"}
    env, twin = make(**kw), make(**kw)
    o, _ = env.reset(seed=11)
    t, _ = twin.reset(seed=11)
    o[:] = 1e6  # mutating the reset observation must not leak
    a = np.array([0.4], np.float32)
    for _ in range(5):
        o, r, *_ = env.step(a)
        t, rt, *_ = twin.step(a)
        assert o.tobytes() == t.tobytes() and r == rt
        np.testing.assert_array_equal(env.unwrapped.core.x, twin.unwrapped.core.x)
        keep = o.copy()
        o[:] = -1e6
        o2, *_ = env.step(a)
        t2, *_ = twin.step(a)
        assert o2.tobytes() == t2.tobytes()
        assert not np.shares_memory(o2, o)
        assert np.all(o2 != -1e6) and not np.array_equal(o2, keep)


def test_full_default_episode_contract():
    env = make()
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32
    assert set(info["condition"]) >= {"speed_kmh", "iri", "airfoil_area", "control_hz"}
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        steps += 1
        assert obs.dtype == np.float32 and obs.shape == (8,)
        assert type(reward) is float and math.isfinite(reward)
        assert terminated is False
        assert type(truncated) is bool
        if steps < 2000:
            assert not truncated and "metrics" not in info
        else:
            break
    assert truncated is True
    m = info["metrics"]
    missing = set(METRIC_KEYS) - set(m)
    assert not missing, missing
    for k in PERF_KEYS:
        assert isinstance(m[k], float) and math.isfinite(m[k]), k
    assert m["speed_kmh"] == 200.0 and m["iri"] == 3.5 and m["airfoil_area"] == 0.1 and m["control_hz"] == 200.0
    assert m["road_holding_improvement_pct"] == pytest.approx(100.0 * (1.0 - m["J_RH"]))
    assert m["comfort_improvement_pct"] == pytest.approx(100.0 * (1.0 - m["J_C"]))
    assert 0.0 <= m["alpha_saturation_fraction"] <= 1.0 and 0.0 <= m["wheel_liftoff_fraction"] <= 1.0
    assert m["power_rms_w"] > 0 and m["road_height_rms_m"] > 0


def test_env_truncates_by_itself_at_duration():
    env = make(duration_s=0.5, control_hz=100.0)
    env.reset(seed=0)
    n = 0
    while True:
        _, _, term, trunc, info = env.step(np.zeros(1, np.float32))
        n += 1
        assert not term
        if trunc:
            break
        assert n < 1000
    assert n == 50 and "metrics" in info and info["metrics"]["control_hz"] == 100.0
    assert math.isfinite(info["metrics"]["J_RH"])


def test_default_episode_matches_registered_time_limit_at_any_rate():
    """duration_s defaults to 2000 control steps, so gym.make's TimeLimit and the env agree."""
    env = gym.make("AeroQuarterCar-v0", control_hz=1000.0)
    _, rewards, info = run_episode(env, np.zeros((3000, 1), np.float32), seed=0)
    assert len(rewards) == 2000 and "metrics" in info
    assert env.unwrapped.config.task.duration_s == pytest.approx(2.0)


def test_mismatched_time_limit_warns_and_override_reports_metrics():
    with pytest.warns(UserWarning, match="max_episode_steps=2400"):
        gym.make("AeroQuarterCar-v0", duration_s=12.0)
    env = make(duration_s=12.0, max_episode_steps=2400)
    _, rewards, info = run_episode(env, np.zeros((3000, 1), np.float32), seed=0)
    assert len(rewards) == 2400 and "metrics" in info


def test_short_episode_without_metrics():
    env = make(duration_s=0.05, record_metrics=False)
    _, rewards, info = run_episode(env, np.zeros((100, 1), np.float32), seed=0)
    assert len(rewards) == 10
    assert "J_RH" not in info["metrics"] and info["metrics"]["speed_kmh"] == 200.0


@pytest.mark.parametrize("weights", [{}, {"comfort_weight": 0.5, "effort_weight": 0.2}])
def test_reward_terms_sum_to_reward(weights):
    env = make(duration_s=0.25, **weights)
    env.reset(seed=4)
    expected = {"road_holding"} | ({"comfort", "effort"} if weights else set())
    rng = np.random.default_rng(0)
    for _ in range(50):
        a = rng.uniform(-1, 1, 1).astype(np.float32)
        _, r, _, _, info = env.step(a)
        terms = info["reward_terms"]
        assert set(terms) == expected
        assert sum(terms.values()) == pytest.approx(r, rel=1e-12, abs=1e-15)
        if weights:
            assert terms["effort"] == pytest.approx(-0.2 * float(a[0]) ** 2, rel=1e-6)
            assert terms["comfort"] <= 0 and terms["comfort"] != 0


# ---------------------------------------------------------------- 7. actions
@pytest.mark.parametrize("big, edge", [(5.0, 1.0), (-7.5, -1.0)])
def test_out_of_range_actions_are_clipped(big, edge):
    kw = {"duration_s": 0.25, "observation": "full_state"}
    e1, e2 = make(**kw), make(**kw)
    e1.reset(seed=9)
    e2.reset(seed=9)
    for _ in range(10):
        o1, r1, *_, i1 = e1.step(np.array([big], np.float32))
        o2, r2, *_, i2 = e2.step(np.array([edge], np.float32))
        assert o1.tobytes() == o2.tobytes() and r1 == r2
        assert i1["alpha_command_rad"] == i2["alpha_command_rad"] == pytest.approx(edge * math.radians(15.0))
        np.testing.assert_array_equal(e1.unwrapped.core.x, e2.unwrapped.core.x)


def test_always_full_action_saturates_all_the_time():
    env = make(duration_s=0.5)
    _, _, info = run_episode(env, np.ones((1000, 1), np.float32), seed=0)
    assert info["metrics"]["alpha_saturation_fraction"] == 1.0
    _, _, info = run_episode(env, np.full((1000, 1), 0.5, np.float32), seed=0)
    assert info["metrics"]["alpha_saturation_fraction"] == 0.0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_actions_raise_and_leave_state_alone(bad):
    env, twin = make(duration_s=0.25), make(duration_s=0.25)
    env.reset(seed=1)
    twin.reset(seed=1)
    with pytest.raises(ValueError, match=r"(?i)nan|infinite"):
        env.step(np.array([bad], np.float32))
    a = np.array([0.3], np.float32)
    assert env.step(a)[0].tobytes() == twin.step(a)[0].tobytes()
    vec, vtwin = make_vec(2, duration_s=0.25), make_vec(2, duration_s=0.25)
    vec.reset(seed=0)
    vtwin.reset(seed=0)
    for dtype in (np.float32, np.float64):  # the compiled one-pass check, both action dtypes
        with pytest.raises(ValueError, match=r"(?i)nan|infinite"):
            vec.step(np.array([[0.0], [bad]], dtype))
    a2 = np.array([[0.3], [-0.2]], np.float32)
    assert vec.step(a2)[0].tobytes() == vtwin.step(a2)[0].tobytes()  # the refused steps left no trace


# ---------------------------------------------------------------- 8. bad input
_D = np.linspace(0.0, 2000.0, 20001)
_Z = 0.002 * np.sin(_D)
_Z_NAN = _Z.copy()
_Z_NAN[5] = np.nan
_D_UNSORTED = _D.copy()
_D_UNSORTED[[10, 11]] = _D_UNSORTED[[11, 10]]

BAD_INPUT = [
    ("unknown_kw", {"speeed_kmh": 200}, TypeError, r"speeed_kmh=200"),
    ("sprung_mass", {"car": {"sprung_mass": -1}}, ValueError, r"sprung_mass.*-1"),
    ("unsprung_mass", {"car": {"unsprung_mass": 0.0}}, ValueError, r"unsprung_mass.*0\.0"),
    ("tire_stiffness", {"car": {"tire_stiffness": -2e5}}, ValueError, r"tire_stiffness.*-200000"),
    ("spring_stiffness", {"car": {"spring_stiffness": 0}}, ValueError, r"spring_stiffness.*0"),
    ("car_unknown_field", {"car": {"sprung_mas": 300}}, TypeError, r"sprung_mas"),
    ("airfoil_area", {"airfoil_area": 0}, ValueError, r"airfoil_area.*0"),
    ("speed", {"speed_kmh": -5}, ValueError, r"speed_kmh.*-5"),
    ("speed_type", {"speed_kmh": "fast"}, TypeError, r"speed_kmh.*'fast'"),
    ("iri", {"iri": -1}, ValueError, r"iri.*-1"),
    ("road_model", {"road_model": "gravel"}, ValueError, r"road_model.*'gravel'"),
    ("iso_class", {"road_model": "iso8608", "iso_class": "Z"}, ValueError, r"iso_class.*'Z'"),
    ("observation", {"observation": "camera"}, ValueError, r"observation.*'camera'"),
    ("reward", {"reward": "speed"}, ValueError, r"reward.*'speed'"),
    ("profile_nan", {"road_model": "profile", "profile": (_D, _Z_NAN)}, ValueError,
     r"profile_elevation_m.*nan.*index 5"),
    ("profile_unsorted", {"road_model": "profile", "profile": (_D_UNSORTED, _Z)}, ValueError,
     r"profile_distance_m.*strictly increasing.*index 11"),
    ("profile_short", {"road_model": "profile", "profile": (_D[:100], _Z[:100])}, ValueError,
     r"profile_distance_m spans 9\.9 m.*555\.55"),
    ("profile_short_for_randomized_speed",
     {"road_model": "profile", "profile": (_D[:6001], _Z[:6001]), "randomize": {"speed_kmh": (150, 250)}},
     ValueError, r"profile_distance_m spans 600 m.*694\.4.*250 km/h"),
    ("profile_missing", {"road_model": "profile"}, ValueError, r"road_model='profile' needs profile"),
    ("physics_hz", {"physics_hz": 1100}, ValueError, r"physics_hz.*1100.*control_hz.*200"),
    ("control_hz", {"control_hz": 0}, ValueError, r"control_hz.*0"),
    ("duration_too_short_for_metrics", {"duration_s": 0.1}, ValueError, r"duration_s=0\.1.*20 steps.*Welch"),
    ("control_hz_too_slow_for_metrics", {"control_hz": 20, "duration_s": 2}, ValueError,
     r"control_hz=20.*20\.0"),
    ("sensor_noise", {"sensor_noise": -0.1}, ValueError, r"sensor_noise.*-0\.1"),
    ("comfort_weight", {"comfort_weight": -1}, ValueError, r"comfort_weight.*-1"),
    ("metric_convention", {"metric_convention": "H3"}, ValueError, r"metric_convention.*'H3'"),
    ("randomize_key", {"randomize": {"mass": (300, 320)}}, ValueError, r"randomize.*'mass'"),
    ("randomize_order", {"randomize": {"speed_kmh": (250, 150)}}, ValueError, r"speed_kmh.*250.*150"),
    ("randomize_not_pair", {"randomize": {"speed_kmh": 200}}, ValueError, r"speed_kmh.*200"),
    ("randomize_negative", {"randomize": {"airfoil_area": (-0.1, 0.1)}}, ValueError, r"airfoil_area.*-0\.1"),
]


@pytest.mark.parametrize("kw, exc, pattern", [c[1:] for c in BAD_INPUT], ids=[c[0] for c in BAD_INPUT])
def test_bad_input_raises_at_construction(kw, exc, pattern):
    with pytest.raises(exc, match=pattern):
        make(**kw)


def test_bad_input_raises_at_vector_construction():
    with pytest.raises(ValueError, match=r"speed_kmh.*-5"):
        make_vec(2, speed_kmh=-5)
    with pytest.raises(TypeError, match=r"speeed_kmh"):
        make_vec(2, speeed_kmh=1)


def test_missing_csv_profile_raises_at_construction(tmp_path):
    path = tmp_path / "no_such_profile.csv"
    with pytest.raises(FileNotFoundError, match="no_such_profile.csv"):
        make(road_model="profile", profile=str(path))


# ---------------------------------------------------------------- 9. road models
def _finite_metrics(m: dict) -> None:
    for k in PERF_KEYS:
        assert isinstance(m[k], float) and math.isfinite(m[k]), (k, m[k])


def test_iso8608_road_runs_a_full_episode():
    env = make(road_model="iso8608", iso_class="C", duration_s=1)
    _, rewards, info = run_episode(env, np.zeros((1000, 1), np.float32), seed=0)
    assert len(rewards) == 200 and np.all(np.isfinite(rewards))
    m = info["metrics"]
    _finite_metrics(m)
    assert m["road_model"] == "iso8608" and m["iri"] is None
    # the passive policy on the ISO road is the passive twin: J_RH = J_C = 1
    assert m["J_RH"] == pytest.approx(1.0, abs=1e-9) and m["J_C"] == pytest.approx(1.0, abs=1e-9)
    assert m["road_height_rms_m"] > 1e-4
    # a rougher class is rougher
    _, _, info_e = run_episode(make(road_model="iso8608", iso_class="E", duration_s=1),
                               np.zeros((1000, 1), np.float32), seed=0)
    assert info_e["metrics"]["tire_deflection_rms_m"] > 2 * m["tire_deflection_rms_m"]


@pytest.fixture(scope="module")
def measured_profile():
    rng = np.random.default_rng(2024)
    d = np.arange(0.0, 3000.0, 0.05) + 12.5  # does not start at 0
    z = np.cumsum(rng.normal(0.0, 2e-4, d.size))
    z -= np.linspace(z[0], z[-1], z.size)  # a random road without drift
    return d, z


def _recover_start(h: np.ndarray, v_step: float, d: np.ndarray, z: np.ndarray) -> tuple[float, float]:
    """The start distance s such that h[k] = interp(s + k v_step) best; (s, max error [m])."""
    h0 = h[0]
    j = np.flatnonzero((z[:-1] - h0) * (z[1:] - h0) <= 0)
    frac = np.where(z[j + 1] != z[j], (h0 - z[j]) / np.where(z[j + 1] != z[j], z[j + 1] - z[j], 1.0), 0.0)
    starts = d[j] + frac * (d[j + 1] - d[j])
    k = np.arange(h.size)
    err = np.array([np.max(np.abs(np.interp(s + k * v_step, d, z) - h)) for s in starts])
    best = int(np.argmin(err))
    return float(starts[best]), float(err[best])


def test_profile_road_follows_the_profile(measured_profile, tmp_path):
    d, z = measured_profile
    kw = {"road_model": "profile", "duration_s": 1, "observation": "full_state"}
    env = make(profile=(d, z), **kw)
    obs, rewards, info = run_episode(env, np.zeros((1000, 1), np.float32), seed=3)
    assert len(rewards) == 200
    _finite_metrics(info["metrics"])
    assert info["metrics"]["road_model"] == "profile"
    road = FULL_STATE_NAMES.index("road_height")
    h = obs[:, road].astype(np.float64) * observation_scales("full_state")[road]
    v_step = 200.0 / 3.6 / 200.0  # metres per control step
    start, err = _recover_start(h, v_step, d, z)
    length = v_step * 200
    assert d[0] <= start <= d[-1] - length + 1e-9
    assert err < 1e-7, err  # float32 observation round-off is ~1e-9 m
    # the recorded road height (metrics input) is the same profile
    rec = env.unwrapped.core.buf[4, 0, :200]
    np.testing.assert_allclose(rec, np.interp(start + v_step * np.arange(1, 201), d, z), rtol=0, atol=1e-7)
    # another seed starts elsewhere on the profile
    obs2, _, _ = run_episode(make(profile=(d, z), **kw), np.zeros((1000, 1), np.float32), seed=4)
    h2 = obs2[:, road].astype(np.float64) * observation_scales("full_state")[road]
    start2, err2 = _recover_start(h2, v_step, d, z)
    assert err2 < 1e-7 and abs(start2 - start) > 1.0

    # the same profile from a CSV file gives the same episode, bit for bit
    path = tmp_path / "profile.csv"
    np.savetxt(path, np.column_stack([d, z]), delimiter=",", header="distance_m,elevation_m", comments="")
    obs_csv, rewards_csv, info_csv = run_episode(make(profile=str(path), **kw), np.zeros((1000, 1), np.float32), seed=3)
    assert obs_csv.tobytes() == obs.tobytes() and rewards_csv.tobytes() == rewards.tobytes()
    assert info_csv["metrics"] == info["metrics"]
    # ... also as a pathlib.Path
    env_p = make(profile=path, **kw)
    assert env_p.reset(seed=3)[0].tobytes() == obs[0].tobytes()


def test_profile_road_passive_policy_is_the_twin(measured_profile):
    d, z = measured_profile
    env = make(road_model="profile", profile=(d, z), duration_s=1)
    _, rewards, info = run_episode(env, np.zeros((1000, 1), np.float32), seed=0)
    m = info["metrics"]
    assert m["J_RH"] == pytest.approx(1.0, abs=1e-9)
    assert m["tire_deflection_rms_m"] == pytest.approx(m["passive_tire_deflection_rms_m"], rel=1e-12)
    # the normaliser is the passive twin's mean square on this road: mean reward is -1
    assert np.mean(rewards) == pytest.approx(-1.0, rel=1e-9)


# ---------------------------------------------------------------- 10. domain randomisation
def test_iri_randomisation_varies_and_is_reproducible():
    kw = {"duration_s": 0.25, "randomize": {"iri": (2, 5)}}
    env = make(**kw)
    conds = [env.reset(seed=0)[1]["condition"]] + [env.reset()[1]["condition"] for _ in range(4)]
    iris = [c["iri"] for c in conds]
    assert len(set(iris)) == 5 and all(2 <= i <= 5 for i in iris)
    env2 = make(**kw)
    conds2 = [env2.reset(seed=0)[1]["condition"]] + [env2.reset()[1]["condition"] for _ in range(4)]
    assert conds2 == conds
    # the drawn IRI is the one the episode ran at, and sets the road roughness
    _, _, info = run_episode(env, np.zeros((50, 1), np.float32), seed=0)
    assert info["metrics"]["iri"] == iris[0]
    # the road's sigma follows the drawn IRI (the calibration is linear: IRI / sigma fixed)
    core = env.unwrapped.core
    ratios = []
    for _ in range(4):
        c = env.reset()[1]["condition"]
        assert core.iri[0] == c["iri"]
        ratios.append(core.sigma[0] / c["iri"])
    np.testing.assert_allclose(ratios, ratios[0], rtol=1e-9)


def test_vector_env_with_iri_randomisation_equals_single_envs():
    out = compare_vector_to_singles({"duration_s": 0.5, "randomize": {"iri": (2, 5)}})
    iris = {c["iri"] for cs in out["conditions"] for c in cs}
    assert len(iris) == 9  # 3 cars x 3 episodes, all different


def test_full_randomisation_varies_and_is_reproducible():
    kw = {"duration_s": 0.25, "randomize": FULL_RANDOMIZE}
    env = make(**kw)
    conds = [env.reset(seed=0)[1]["condition"]] + [env.reset()[1]["condition"] for _ in range(5)]
    for key, (lo, hi) in FULL_RANDOMIZE.items():
        values = [c[key] for c in conds]
        assert len(set(values)) > 1, key
        assert all(lo <= v <= hi for v in values), key
    env2 = make(**kw)
    conds2 = [env2.reset(seed=0)[1]["condition"]] + [env2.reset()[1]["condition"] for _ in range(5)]
    assert conds2 == conds


def test_vector_env_with_full_randomisation_equals_single_envs():
    compare_vector_to_singles({"duration_s": 0.5, "randomize": FULL_RANDOMIZE})


def test_vector_env_full_randomisation_varies_and_is_reproducible():
    """The vector env (N > 1) is not hit by the core bug: conditions show in the metrics."""
    kw = {"duration_s": 0.2, "randomize": FULL_RANDOMIZE}

    def conditions(seed):
        vec = make_vec(3, **kw)
        vec.reset(seed=seed)
        rows = []
        zeros = np.zeros((3, 1), np.float32)
        while len(rows) < 2:
            _, _, _, trunc, info = vec.step(zeros)
            if trunc.any():
                rows.append({k: tuple(info["metrics"][k]) for k in ("speed_kmh", "iri", "airfoil_area")})
                _, r, _, _, _ = vec.step(zeros)  # auto-reset step
                np.testing.assert_array_equal(r, 0.0)
        return rows

    a, b, c = conditions(0), conditions(0), conditions(1)
    assert a == b and a != c
    for key, (lo, hi) in FULL_RANDOMIZE.items():
        values = [v for row in a for v in row[key]]
        assert len(set(values)) == 6, key
        assert all(lo <= v <= hi for v in values), key


# ---------------------------------------------------------------- 11. render
def test_rgb_array_render():
    pytest.importorskip("pygame")
    env = make(render_mode="rgb_array", duration_s=0.5)
    env.reset(seed=0)
    f0 = env.render()
    assert isinstance(f0, np.ndarray) and f0.dtype == np.uint8 and f0.ndim == 3 and f0.shape[2] == 3
    frames = [f0]
    for _ in range(3):
        for _ in range(10):
            env.step(np.array([1.0], np.float32))
        frames.append(env.render())
    assert all(f.shape == f0.shape and f.dtype == np.uint8 for f in frames)
    for f_prev, f_next in zip(frames, frames[1:], strict=False):
        assert not np.array_equal(f_prev, f_next)
    env.close()


def test_record_video_writes_mp4(tmp_path):
    pytest.importorskip("pygame")
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    folder = tmp_path / "video"
    env = RecordVideo(make(render_mode="rgb_array", duration_s=0.5), str(folder),
                      episode_trigger=lambda ep: True, disable_logger=True)
    env.reset(seed=0)
    truncated, n = False, 0
    while not truncated:
        _, _, _, truncated, _ = env.step(env.action_space.sample())
        n += 1
    env.close()
    assert n == 100
    mp4 = [p for p in os.listdir(folder) if p.endswith(".mp4")]
    assert len(mp4) == 1 and (folder / mp4[0]).stat().st_size > 1000


def test_area_inside_airfoil_overrides_is_refused():
    with pytest.raises(ValueError, match="airfoil_area"):
        gym.make("AeroQuarterCar-v0", airfoil={"area": 0.2})


def test_reset_key_draws_are_full_range_integers():
    """reset draws its two noise keys as raw bit-generator words: the same numbers (and the
    same generator state after) as numpy's full-range uint64 ``integers``."""
    top = np.iinfo(np.uint64).max
    for seed in range(50):
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        ref = [a.integers(0, top, dtype=np.uint64, endpoint=True) for _ in range(2)]
        assert list(b.bit_generator.random_raw(2)) == ref
        assert a.standard_normal() == b.standard_normal()


def test_vector_env_metrics_default_is_streaming_except_where_only_welch_defines_them():
    from aero_env.vector_env import AeroQuarterCarVectorEnv

    assert make_vec(2).unwrapped.metrics == "streaming"
    assert AeroQuarterCarVectorEnv(2, metric_convention="psd_ratio_squared").metrics == "welch"
    assert AeroQuarterCarVectorEnv(2, metrics="welch").metrics == "welch"


def test_kernel_arrays_are_cache_line_aligned_also_after_pickling():
    """No vector load straddles two cache lines (the kernel's arrays start on 64 bytes and
    their rows are multiples of 8 float64); unpickled envs re-align their arrays."""
    import pickle

    vec = make_vec(5, duration_s=0.25, metrics="welch")
    vec.reset(seed=0)
    for core in (vec.unwrapped.core, pickle.loads(pickle.dumps(vec.unwrapped)).core):
        for a in (core._Fp, core._Ip, core._rec, core._W):
            assert a.ctypes.data % 64 == 0 and a.strides[-2] % 64 == 0 and a.flags.c_contiguous
