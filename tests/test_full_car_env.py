"""AeroFullCar-v0: the full car as a model on the one core and the one vector env.

Each test asserts a number that could be wrong: passive indexes exactly 1 at every corner, the
mean reward against minus the mean corner J_RH, the vector env against single envs bit for bit,
the paper's decentralised H-infinity on the front-left corner against the quarter car's.
"""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import aero_env
from aero_env.evaluation import evaluate_policy, summarize
from aero_env.kernels.layout import AuxRows
from aero_env.observation import SENSOR_NAMES
from aero_env.policy import PerCorner

CORNERS = ("fl", "fr", "rl", "rr")


def _run(env, actions):
    obs, rew, info = [], [], {}
    for a in actions:
        o, r, _, _, info = env.step(a)
        obs.append(o)
        rew.append(r)
    return np.array(obs), np.array(rew), info


def test_registered_spaces_and_names():
    env = gym.make(aero_env.FULL_CAR_ENV_ID)
    assert env.spec.max_episode_steps == 2000 and env.spec.vector_entry_point
    assert env.action_space.shape == (4,) and env.action_space.low.min() == -1.0
    names = env.unwrapped.observation_names
    assert env.observation_space.shape == (len(names),) == (4 * len(SENSOR_NAMES) + 3,)
    assert names[:2] == ("fl_tire_deflection", "fl_suspension_deflection")
    assert names[-3:] == ("heave_accel", "pitch_rate", "roll_rate")
    assert env.observation_space.dtype == np.float32


def test_one_corner_layout_is_the_kernels():
    # the numba kernel's A_* rows are the one-corner case of the per-corner layout
    from aero_env.kernels import layout as kl

    aux = AuxRows(1)
    assert (aux.act, aux.prev, aux.cmd, aux.sigma, aux.rhn, aux.cn, aux.vn, aux.rew, aux.troad, aux.tcomf,
            aux.teff, aux.size) == (kl.A_ACT, kl.A_PREV, kl.A_CMD, kl.A_SIGMA, kl.A_RHN, kl.A_CN, kl.A_VN, kl.A_REW,
                                    kl.A_TROAD, kl.A_TCOMF, kl.A_TEFF, kl.N_AUX)
    assert AuxRows(4).size == 26


def test_check_env_clean():
    import warnings

    with warnings.catch_warnings(record=True) as log:
        warnings.simplefilter("always")
        check_env(gym.make(aero_env.FULL_CAR_ENV_ID, duration_s=1.0).unwrapped)
    assert not [str(w.message) for w in log]


def test_passive_car_indexes_are_one_at_every_corner():
    env = gym.make(aero_env.FULL_CAR_ENV_ID, duration_s=2.0, max_episode_steps=400)
    env.reset(seed=3)
    _, _, info = _run(env, np.zeros((400, 4), dtype=np.float32))
    m = info["metrics"]
    for c in CORNERS:
        assert abs(m[f"{c}_J_RH"] - 1.0) < 1e-12 and abs(m[f"{c}_J_C"] - 1.0) < 1e-12
        assert m[f"{c}_power_rms_w"] == 0.0
    assert m["J_RH"] == m["fl_J_RH"]  # the paper's tables: the front-left corner
    assert m["heave_accel_rms"] > 0 and m["pitch_accel_rms"] > 0 and m["roll_accel_rms"] > 0


def test_mean_reward_estimates_minus_the_mean_corner_j_rh():
    # passive car, stationary start: E[reward] = -mean_c E[y_c^2] / E_passive[y_c^2] = -1
    n, steps = 64, 2000
    env = gym.make_vec(aero_env.FULL_CAR_ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                       duration_s=10.0)
    env.reset(seed=11)
    total = np.zeros(n)
    for _ in range(steps):
        _, r, _, _, _ = env.step(np.zeros((n, 4), dtype=np.float32))
        total += r
    mean = total.mean() / steps
    sem = total.std(ddof=1) / steps / np.sqrt(n)
    assert abs(mean + 1.0) < 4 * sem + 0.01, (mean, sem)


BACKENDS = ["numpy"] + (["numba"] if aero_env.kernels.HAVE_NUMBA else [])


@pytest.mark.parametrize("backend", BACKENDS)
def test_vector_env_equals_single_envs_bit_for_bit(backend):
    # numba: 19 cars are a full chunk of the block-sparse kernel (SIMD over cars) and a part one; each
    # single env is a chunk of one car (SIMD over a block's rows): the same sums in the same order
    n, steps = (19 if backend == "numba" else 3), 120
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1.5, 1.5, (steps, n, 4)).astype(np.float32)
    venv = gym.make_vec(aero_env.FULL_CAR_ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                        duration_s=0.5, metrics="welch", backend=backend)  # (the single env's metrics)
    assert venv.unwrapped.core.table.kernel == ("sparse" if backend == "numba" else "none")
    vobs0, _ = venv.reset(seed=5)
    vobs, vrew, infos = [vobs0], [], []
    for t in range(steps):
        o, r, _, tr, info = venv.step(acts[t])
        vobs.append(o)
        vrew.append(r)
        infos.append(info)
    for i in range(n):
        env = gym.make(aero_env.FULL_CAR_ENV_ID, duration_s=0.5, backend=backend)
        o0, _ = env.reset(seed=5 + i)
        np.testing.assert_array_equal(o0, vobs[0][i])
        for t in range(100):  # the 100-step episode (NEXT_STEP autoreset follows)
            o, r, _, tr, info = env.step(acts[t, i])
            np.testing.assert_array_equal(o, vobs[t + 1][i])
            assert r == vrew[t][i]
        end = infos[99]["metrics"]
        for k in ("J_RH", "fr_J_RH", "rr_J_C", "rl_power_rms_w", "roll_accel_rms"):
            assert info["metrics"][k] == end[k][i]


@pytest.mark.parametrize("backend", BACKENDS)
def test_single_env_info_reports_every_corner(backend):
    from aero_env.dynamics import OUT

    env = gym.make(aero_env.FULL_CAR_ENV_ID, duration_s=0.5, backend=backend)
    env.reset(seed=1)
    core = env.unwrapped.core
    for a in (np.array([0.3, -0.5, 1.7, -2.0], np.float32), [0.1, 0.2, 0.3, 0.4], np.zeros((1, 4))):
        _, _, _, _, info = env.step(a)  # (the fast path, a list, another shape: the checked path)
        y = core.outputs()[0]
        td = [c * len(OUT) + OUT["tire_deflection"] for c in range(4)]
        np.testing.assert_array_equal(info["tire_deflection_m"], y[td])
        want = np.clip(np.asarray(a, dtype=float).reshape(-1), -1, 1) * core.alpha_max
        np.testing.assert_array_equal(info["alpha_command_rad"], want)
    for bad in (np.array([0.0, np.nan, 0.0, 0.0], np.float32), np.array([np.inf, 0, 0, 0], np.float32)):
        with pytest.raises(ValueError, match="finite"):
            env.step(bad)


def test_bad_configurations_are_refused_naming_the_keyword():
    with pytest.raises(ValueError, match="road_model='shaped' only"):
        gym.make(aero_env.FULL_CAR_ENV_ID, road_model="iso8608")
    with pytest.raises(ValueError, match="needs vehicle='full_car'"):
        gym.make(aero_env.ENV_ID, full_car={"wheelbase": 3.0})
    with pytest.raises(ValueError, match="wheelbase"):
        gym.make(aero_env.FULL_CAR_ENV_ID, full_car={"wheelbase": -1.0})
    with pytest.raises(ValueError, match="action must hold 4"):
        env = gym.make(aero_env.FULL_CAR_ENV_ID)
        env.reset(seed=0)
        env.step(np.zeros(1, dtype=np.float32))


def test_decentralised_hinf_front_left_matches_the_quarter_car():
    # the paper (Sec. IV): +7.36 % full car vs +7.41 % quarter car at nominal; within 1 point
    from baselines.policies import make_policy

    seeds = range(1000, 1006)
    qc = summarize(evaluate_policy(make_policy("hinf-wheelhop"), seeds, {"duration_s": 30.0}))
    fc = summarize(evaluate_policy(PerCorner(make_policy("hinf-wheelhop")), seeds, {"duration_s": 30.0}))
    assert fc["road_holding_improvement_pct"] > 5.0  # it works on the full car
    assert abs(fc["road_holding_improvement_pct"] - qc["road_holding_improvement_pct"]) < 1.0


def _hinf_episode(metrics: str, n: int = 6):
    from baselines.policies import make_policy

    env = gym.make_vec(aero_env.FULL_CAR_ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                       duration_s=10.0, metrics=metrics)
    obs, _ = env.reset(seed=100)
    pol, st = PerCorner(make_policy("hinf-wheelhop")), None
    for k in range(2000):
        a, st = pol.predict(obs, st, np.full(n, k == 0))
        obs, _, _, _, info = env.step(a)
    return info["metrics"]


def test_streaming_metrics_of_the_full_car():
    # the twin's weight filters per corner (full_car_streaming_model): passive exactly 1, and under a
    # controller within the streaming estimate's known bias of Welch (measured +1.2 % on J_RH here)
    env = gym.make_vec(aero_env.FULL_CAR_ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                       duration_s=1.0)
    env.reset(seed=1)
    for _ in range(200):
        _, _, _, _, info = env.step(np.zeros((2, 4), dtype=np.float32))
    for c in CORNERS:
        np.testing.assert_allclose(info["metrics"][f"{c}_J_RH"], 1.0, rtol=1e-12)
        np.testing.assert_allclose(info["metrics"][f"{c}_J_C"], 1.0, rtol=1e-12)
    stream, welch = _hinf_episode("streaming"), _hinf_episode("welch")
    for c in CORNERS:
        ratio = stream[f"{c}_J_RH"].mean() / welch[f"{c}_J_RH"].mean()
        assert 1.0 < ratio < 1.025, (c, ratio)
        assert stream[f"{c}_J_RH"].mean() < 0.96  # the controller works in both estimates
        np.testing.assert_allclose(stream[f"{c}_power_rms_w"], welch[f"{c}_power_rms_w"], rtol=1e-9)
    for k in ("heave_accel_rms", "pitch_accel_rms", "roll_accel_rms"):
        np.testing.assert_allclose(stream[k], welch[k], rtol=1e-9)


def test_randomised_and_per_car_conditions_share_one_state_layout():
    # the Pade order of the rear-wheel delay depends on the speed: a batch fixes it to its slowest car's
    rand = {"speed_kmh": (150, 250), "iri": (2, 5), "airfoil_area": (0.05, 0.15)}
    venv = gym.make_vec(aero_env.FULL_CAR_ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                        duration_s=0.25, randomize=rand, metrics="welch")
    venv.reset(seed=3)
    acts = np.random.default_rng(1).uniform(-1, 1, (50, 3, 4)).astype(np.float32)
    for t in range(50):
        _, vr, _, _, vinfo = venv.step(acts[t])
    speeds = vinfo["metrics"]["speed_kmh"]
    assert len(set(speeds)) == 3 and speeds.min() >= 150 and speeds.max() <= 250
    for i in range(3):  # the single env of the same keywords and seed draws the same car
        env = gym.make(aero_env.FULL_CAR_ENV_ID, duration_s=0.25, randomize=rand)
        env.reset(seed=3 + i)
        for t in range(50):
            _, r, _, _, info = env.step(acts[t, i])
        assert info["metrics"]["speed_kmh"] == speeds[i] and r == vr[i]
        assert info["metrics"]["rr_J_RH"] == vinfo["metrics"]["rr_J_RH"][i]
    conds = [{"speed_kmh": 150.0}, {"iri": 5.0}, {"airfoil_area": 0.15}]
    venv = gym.make_vec(aero_env.FULL_CAR_ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                        duration_s=0.5, conditions=conds)
    venv.reset(seed=0)
    for _ in range(100):
        _, _, _, _, info = venv.step(np.zeros((3, 4), dtype=np.float32))
    np.testing.assert_array_equal(info["metrics"]["speed_kmh"], [150.0, 200.0, 200.0])
    for c in CORNERS:  # passive cars: exactly their twins at every condition
        np.testing.assert_allclose(info["metrics"][f"{c}_J_RH"], 1.0, rtol=1e-12)


def test_full_state_observation():
    # the model's states (the batch's layout: a randomised speed range fixes the Pade order) and the actions,
    # each state over its passive stationary RMS at nominal: order-1 entries
    env = gym.make(aero_env.FULL_CAR_ENV_ID, observation="full_state", duration_s=4.0, max_episode_steps=800)
    names = env.unwrapped.observation_names
    n_x = env.unwrapped.core.n_x
    assert env.observation_space.shape == (n_x + 4,) and names[:3] == ("z", "theta", "phi")
    assert names[-4:] == tuple(f"{c}_previous_action" for c in CORNERS)
    obs = [env.reset(seed=2)[0]]
    for _ in range(800):
        obs.append(env.step(np.zeros(4, dtype=np.float32))[0])
    rms = np.sqrt(np.mean(np.square(obs), axis=0))
    car = [names.index(n) for n in ("z", "theta", "phi", "fl_z_t", "rr_z_t_dot")]
    assert np.all((rms[car] > 0.5) & (rms[car] < 2.0)), rms[car]
    check_env(gym.make(aero_env.FULL_CAR_ENV_ID, observation="full_state", duration_s=1.0).unwrapped)
    venv = gym.make_vec(aero_env.FULL_CAR_ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                        observation="full_state", duration_s=1.0, randomize={"speed_kmh": (150, 250)})
    o, _ = venv.reset(seed=0)
    assert o.shape == (2, venv.unwrapped.core.n_x + 4) and venv.unwrapped.core.n_x > n_x  # order 10 at 150 km/h
