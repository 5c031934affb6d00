"""AeroQuarterCarDamper-v0 on the one batch core and the one vector env (issue 10, item 3)."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import aero_env  # noqa: F401
from aero_env import dynamics as dyn
from aero_env.env import AeroQuarterCarEnv
from aero_env.params import AirfoilParams, DamperParams, QuarterCarParams, ServoParams
from aero_env.semi_active import rest_action
from aero_env.vector_env import AeroQuarterCarVectorEnv

DAMPER = "AeroQuarterCarDamper-v0"


def _actions(steps: int, n: int) -> np.ndarray:
    return np.random.default_rng(5).uniform(-1.2, 1.2, (steps, n, 1)).astype(np.float32)


def test_the_damper_is_the_same_env_classes_and_check_env_is_clean():
    env = gym.make(DAMPER, duration_s=2.0, max_episode_steps=400)
    assert type(env.unwrapped) is AeroQuarterCarEnv
    vec = gym.make_vec(DAMPER, num_envs=2, vectorization_mode="vector_entry_point")
    assert type(vec) is AeroQuarterCarVectorEnv
    assert np.all(np.isfinite(env.observation_space.high)) and np.all(np.isfinite(vec.single_observation_space.low))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert not [w for w in caught if "XDG" not in str(w.message)], [str(w.message) for w in caught]


def test_reset_holds_the_passive_damper_and_reports_its_coefficient():
    env = gym.make(DAMPER, duration_s=2.0, max_episode_steps=400)
    obs, _ = env.reset(seed=0)
    a0 = rest_action(DamperParams(), QuarterCarParams().damping)
    assert obs[7] == np.float32(a0)  # previous_action: the passive car's c0
    assert obs[5] == 0.0 and obs[6] == 0.0  # the airfoil stays exactly at rest
    _, _, _, _, info = env.step(np.array([0.3], np.float32))
    assert info["damper_coefficient"] == pytest.approx(500.0 + 0.65 * 5500.0)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_env_equals_single_envs_with_autoreset(mode):
    """Car i of the vector env reproduces the single env seeded with seed + i, across an
    episode end, in both autoreset modes, and reports the episode metrics at truncation."""
    n, steps, T = 3, 230, 100
    acts = _actions(steps, n)
    vec = gym.make_vec(DAMPER, num_envs=n, vectorization_mode="vector_entry_point", duration_s=0.5,
                       autoreset_mode=mode, metrics="welch")
    vo, _ = vec.reset(seed=11)
    v_obs, v_rew, ends = [vo], [], []
    for t in range(steps):
        o, r, term, trunc, info = vec.step(acts[t])
        v_obs.append(o)
        v_rew.append(r)
        if trunc.any():
            ends.append((t, info["metrics"]["J_RH"].copy(), info.get("final_obs")))
    assert [e[0] for e in ends] == [T - 1, 2 * T - 1 + (mode == AutoresetMode.NEXT_STEP)]
    for i in range(n):
        env = gym.make(DAMPER, duration_s=0.5, max_episode_steps=T)
        o, _ = env.reset(seed=11 + i)
        j_rh = []
        k = 0
        for t in range(steps):
            if mode == AutoresetMode.NEXT_STEP and k == T:  # the vector env's reset step
                o, _ = env.reset()
                np.testing.assert_array_equal(v_obs[t + 1][i], o)
                assert v_rew[t][i] == 0.0
                k = 0
                continue
            o, r, _, trunc, info = env.step(acts[t][i])
            k += 1
            assert v_rew[t][i] == r
            if trunc:
                j_rh.append(info["metrics"]["J_RH"])
                if mode == AutoresetMode.SAME_STEP:
                    np.testing.assert_array_equal(ends[len(j_rh) - 1][2][i], o)
                    o, _ = env.reset()
                    k = 0
            np.testing.assert_array_equal(v_obs[t + 1][i], o)
        assert j_rh == [e[1][i] for e in ends]


def _lyapunov_j(c: float) -> tuple[float, float]:
    """Stationary J_RH, J_C (|H|^2 reading) of the linear car with damper c vs Table I's c0."""
    def norms(damping):
        m = dyn.build_discrete_model(QuarterCarParams(damping=damping), AirfoilParams(), ServoParams(), 200 / 3.6,
                                     0.15, 1 / 200, 5, False, 20.0)
        return np.array([m.rh_norm, m.comfort_norm])
    r = norms(c) / norms(QuarterCarParams().damping)
    return float(r[0]), float(r[1])


@pytest.mark.parametrize("action", [0.5, -0.8])
def test_constant_damper_streaming_metrics_match_the_lyapunov_variances(action):
    """With c held constant the damper car is the linear car with damper c: the streaming J_RH
    and J_C (ratios of mean squares against the twin) converge to the Lyapunov ratios.
    128 cars x 20 s; the tolerance covers the estimator's spread (~0.2 % / 0.7 %) and the
    implicit-midpoint sub-step scheme's error (1 kHz)."""
    n, T = 128, 4000
    vec = gym.make_vec(DAMPER, num_envs=n, vectorization_mode="vector_entry_point", metrics="streaming",
                       duration_s=20.0, max_episode_steps=T)
    vec.reset(seed=3)
    a = np.full((n, 1), action, np.float32)
    for _ in range(T):
        _, _, _, trunc, info = vec.step(a)
    assert trunc.all()
    m = info["metrics"]
    c = float(DamperParams().coefficient(float(np.float32(action))))  # (the action is float32)
    j_rh, j_c = _lyapunov_j(c)
    assert m["J_RH"].mean() == pytest.approx(j_rh, rel=0.01)
    assert m["J_C"].mean() == pytest.approx(j_c, rel=0.03)
    np.testing.assert_allclose(m["damper_coefficient_mean"], c, rtol=1e-12)


def test_both_metric_modes_report_the_damper_signals():
    """The extra task signals (mean dissipated power, mean coefficient) agree between the Welch
    records and the streaming sums (the same signal, summed or recorded), and the passive damper
    gives J = 1 in both modes."""
    out = {}
    acts = _actions(400, 4)
    for metrics in ("welch", "streaming"):
        vec = gym.make_vec(DAMPER, num_envs=4, vectorization_mode="vector_entry_point", metrics=metrics,
                           duration_s=2.0)
        vec.reset(seed=2)
        for t in range(400):
            _, _, _, _, info = vec.step(acts[t])
        out[metrics] = info["metrics"]
    for key in ("damper_power_mean_w", "damper_coefficient_mean"):
        np.testing.assert_allclose(out["welch"][key], out["streaming"][key], rtol=1e-12)
        assert np.all(out["welch"][key] > 0)
    assert np.all(out["welch"]["power_rms_w"] == 0.0)
    a0 = rest_action(DamperParams(), QuarterCarParams().damping)
    for metrics in ("welch", "streaming"):
        vec = gym.make_vec(DAMPER, num_envs=2, vectorization_mode="vector_entry_point", metrics=metrics,
                           duration_s=2.0)
        vec.reset(seed=2)
        for _ in range(400):
            _, _, _, _, info = vec.step(np.full((2, 1), a0))  # (float64: c0 itself)
        np.testing.assert_allclose(info["metrics"]["J_RH"], 1.0, rtol=1e-9)
        np.testing.assert_allclose(info["metrics"]["J_C"], 1.0, rtol=1e-9)


def test_per_car_conditions_equal_single_envs():
    conds = [{"speed_kmh": 150.0}, {"speed_kmh": 250.0, "iri": 5.0}, {"airfoil_area": 0.2}]
    acts = _actions(120, 3)
    vec = gym.make_vec(DAMPER, num_envs=3, vectorization_mode="vector_entry_point", duration_s=0.6,
                       conditions=conds, metrics="welch")
    vo, _ = vec.reset(seed=4)
    for i, c in enumerate(conds):
        kw = {k.replace("airfoil_area", "airfoil_area"): v for k, v in c.items()}
        env = gym.make(DAMPER, duration_s=0.6, max_episode_steps=120, **kw)
        o, _ = env.reset(seed=4 + i)
        np.testing.assert_array_equal(vo[i], o)
    for t in range(120):
        o, r, _, trunc, info = vec.step(acts[t])
    assert trunc.all()
    np.testing.assert_array_equal(info["metrics"]["speed_kmh"], [150.0, 250.0, 200.0])


def test_damper_refusals_name_the_field():
    with pytest.raises(ValueError, match="backend='numba'"):
        gym.make(DAMPER, backend="numba")
    with pytest.raises(ValueError, match="actuator='damper'"):
        gym.make("AeroQuarterCar-v0", damper={"c_min": 100.0})
    with pytest.raises(ValueError, match="road_model='shaped'"):
        gym.make(DAMPER, road_model="iso8608")
    with pytest.raises(TypeError, match="unknown field"):
        gym.make(DAMPER, damper={"c_mid": 100.0})
    with pytest.raises(ValueError, match="c_min < c_max"):
        gym.make(DAMPER, damper={"c_min": 7000.0})


def test_a_pickled_damper_env_continues_bit_for_bit():
    """The numpy step data are canonical (C-contiguous): an unpickled env sums in the same order."""
    import pickle

    env = gym.make(DAMPER, duration_s=1.0, max_episode_steps=200).unwrapped
    env.reset(seed=0)
    acts = _actions(60, 1)
    for t in range(10):
        env.step(acts[t][0])
    copy = pickle.loads(pickle.dumps(env))
    for t in range(10, 60):
        a, b = env.step(acts[t][0]), copy.step(acts[t][0])
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]
