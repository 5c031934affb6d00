"""AeroFullCar-v0's wheelbase preview (``preview=``, ``aero_env/preview.py``) and ``lqg-preview``.

Each test asserts a number that could be wrong: the preview entries against the front corners'
entries D steps earlier (bit for bit, sensor noise included), D against L / V, the road the rear
wheel meets against the front wheel's D steps earlier, the vector env against single envs across
an auto-reset with per-car delays, the refused keyword values, and ``lqg-preview``'s filter and road
holding against ``lqg``'s and the full-information bound.
"""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import aero_env
from aero_env.evaluation import add_corner_means, evaluate_policy
from aero_env.full_car.params import FullCarParams
from aero_env.observation import SENSOR_NAMES
from aero_env.preview import preview_names, preview_steps

FULL = aero_env.FULL_CAR_ENV_ID
D_SENSORS = 35  # the 35 sensor entries before the preview


def _episode(env, steps, seed, rng_seed=0):
    obs, _ = env.reset(seed=seed)
    acts = np.random.default_rng(rng_seed).uniform(-1, 1, (steps, 4)).astype(np.float32)
    out = [obs]
    for a in acts:
        out.append(env.step(a)[0])
    return np.array(out)


def test_preview_is_the_front_corners_reading_one_wheelbase_earlier():
    env = gym.make(FULL, preview=True, sensor_noise=0.05, duration_s=1.0)
    u = env.unwrapped
    assert u.observation_space.shape == (51,) and u.observation_space.dtype == np.float32
    assert np.isfinite(u.observation_space.high).all()
    assert u.observation_names[D_SENSORS:] == preview_names(SENSOR_NAMES)
    H = _episode(env, 40, seed=7)
    D = int(u.core.preview.steps[0])
    L, V, f = FullCarParams().wheelbase, 200.0 / 3.6, 200.0
    assert D == 9 and abs(D / f - L / V) <= 0.5 / f  # 45.0 ms for 46.8 ms: within half a control step
    # rear-left gets the front-left's eight entries of step t - D, rear-right the front-right's, exactly
    # (the same noisy readings), and 0 before D steps
    np.testing.assert_array_equal(H[D:, 35:43], H[:-D, 0:8])
    np.testing.assert_array_equal(H[D:, 43:51], H[:-D, 8:16])
    assert not H[:D, D_SENSORS:].any() and np.abs(H[D:, D_SENSORS:]).min(axis=0).max() > 0
    # the delay at other speeds and rates, nearest control step
    np.testing.assert_array_equal(preview_steps(L, [100, 150, 250], 200.0), [19, 12, 7])
    assert int(preview_steps(L, 200, 1000.0)) == 47


def test_the_rear_wheel_meets_the_road_of_the_preview():
    # the road under the rear-left wheel at step t is the front-left wheel's of step t - D (the Pade delay
    # of the model, aero_env/full_car/road.py): D maximises their cross-correlation, at 0.99 and more
    env = gym.make(FULL, preview=True, duration_s=10.0)
    u = env.unwrapped
    env.reset(seed=1)
    names = u.core.actuator.linear_part(u.core._nominal).output_names
    fl, rl = names.index("fl_road_height"), names.index("rl_road_height")
    y = []
    for _ in range(2000):
        env.step(np.zeros(4, dtype=np.float32))
        y.append(u.core.outputs()[0][[fl, rl]])
    y = np.array(y)
    d = y - y.mean(axis=0)
    m = d.shape[0]
    corr = np.array([np.corrcoef(d[:m - k, 0], d[k:, 1])[0, 1] for k in range(20)])
    D = int(u.core.preview.steps[0])
    # the peak at the nearest control step to L / V = 9.36 steps (the next, 10, is further)
    assert int(np.argmax(corr)) == D and corr[D] > 0.97 and corr[D] > corr[D + 1] > corr[D - 1] and corr[0] < 0.8


def test_preview_subset_and_check_env_clean():
    env = gym.make(FULL, preview=["tire_deflection", "wheel_accel"], duration_s=1.0)
    u = env.unwrapped
    assert u.observation_names[D_SENSORS:] == ("rl_preview_tire_deflection", "rl_preview_wheel_accel",
                                               "rr_preview_tire_deflection", "rr_preview_wheel_accel")
    H = _episode(env, 20, seed=2)
    np.testing.assert_array_equal(H[9:, 35:39], H[:-9][:, [0, 4, 8, 12]])
    with warnings.catch_warnings(record=True) as log:
        warnings.simplefilter("always")
        check_env(gym.make(FULL, preview=True, duration_s=1.0).unwrapped)
    assert not [str(w.message) for w in log]


def test_vector_env_equals_single_envs_across_autoreset_with_per_car_delays():
    # randomised speeds: each car its own delay (one ring buffer of the slowest car's length); the
    # second episode's preview starts from 0 again
    rand = {"speed_kmh": (120, 250)}
    n, steps = 3, 70  # 0.25 s episodes of 50 steps: one auto-reset (NEXT_STEP) inside
    venv = gym.make_vec(FULL, num_envs=n, vectorization_mode="vector_entry_point", duration_s=0.25, randomize=rand,
                        preview=True)
    acts = np.random.default_rng(5).uniform(-1, 1, (steps, n, 4)).astype(np.float32)
    vo = [venv.reset(seed=11)[0]]
    first = venv.unwrapped.core.preview.steps.copy()
    for t in range(steps):
        vo.append(venv.step(acts[t])[0])
    vo = np.array(vo)
    delays = venv.unwrapped.core.preview.steps  # (the second episode's)
    assert first.tolist() == [9, 13, 8]  # 198, 145, 225 km/h
    for i in range(n):
        env = gym.make(FULL, duration_s=0.25, randomize=rand, preview=True)
        so = [env.reset(seed=11 + i)[0]]
        for t in range(steps):
            if t == 50:  # the vector env's NEXT_STEP reset: the action is ignored
                so.append(env.reset()[0])
                continue
            so.append(env.step(acts[t, i])[0])
        np.testing.assert_array_equal(vo[:, i], np.array(so))
    D = int(delays[0])
    assert not vo[51:51 + D, 0, D_SENSORS:].any() and vo[51 + D, 0, D_SENSORS:].any()


@pytest.mark.parametrize("value, match", [
    ("yes", "preview must be True, False or a non-empty list"),
    (["tire_deflection", "tyre"], r"unknown: \['tyre'\]"),
    (["alpha", "alpha"], "repeated names"),
    ("tire_deflection", r"a list: \['tire_deflection'\]"),
    ([], "preview must be True, False or a non-empty list"),
    (1, "preview must be True, False or a non-empty list"),
])
def test_bad_preview_values_are_refused_naming_the_keyword(value, match):
    with pytest.raises(ValueError, match=match):
        gym.make(FULL, preview=value)


def test_preview_needs_the_full_car_and_the_sensors():
    with pytest.raises(ValueError, match="preview=True needs vehicle='full_car'"):
        gym.make(aero_env.ENV_ID, preview=True)
    with pytest.raises(ValueError, match="preview=True needs observation='sensors'"):
        gym.make(FULL, preview=True, observation="full_state")


# ------------------------------------------------------------------ lqg-preview

@pytest.fixture(scope="module")
def pols():
    from baselines.lqg_full_car import FullCarLQGPolicy
    from baselines.lqg_preview import FullCarPreviewLQGPolicy

    return FullCarLQGPolicy(), FullCarPreviewLQGPolicy()


def test_lqg_preview_is_registered_and_asks_for_the_preview(pols):
    from aero_bench.registry import for_env, make_policy

    pol = for_env(make_policy("lqg-preview", control_hz=200.0), FULL, "lqg-preview")
    assert type(pol) is type(pols[1]) and pol.env_kwargs() == {"preview": True} and pol.env_id == FULL
    from aero_env.config import make_config

    with pytest.raises(ValueError, match="needs preview=True"):
        pol.check_config(make_config(vehicle="full_car"))


def _innovation_rms(pol):
    """RMS of the filter's preview innovation (over the preview's RMS) on an episode it drives."""
    env = gym.make(FULL, preview=True, duration_s=2.0)
    obs, _ = env.reset(seed=3)
    state, inn, prev = None, [], []
    for t in range(400):
        s = np.zeros((1, pol.n + 1)) if state is None else state
        y = obs[pol._index(obs.size)] * pol.obs_scale
        if t >= 9:
            inn.append(y[4:] - s[0, :pol.n] @ pol.C[4:].T)
            prev.append(y[4:])
        a, state = pol.predict(obs, state, episode_start=np.array([t == 0]))
        obs = env.step(a)[0]
    return np.sqrt(np.mean(np.square(inn))) / np.sqrt(np.mean(np.square(prev)))


def test_lqg_preview_filter_predicts_the_preview(pols):
    # the delay line of D steps predicts the preview the env delivers (the innovation is the filter's
    # 1 % measurement noise level); one step off, it would not
    pol = pols[1]
    D = pol.gains["D"]
    assert D == 9 and pol.n == 66 + 2 * D
    right = _innovation_rms(pol)
    pol.C = np.array(pol.C)
    C_wrong = pol.C.copy()
    n0 = pol.n - 2 * D
    C_wrong[4:, :] = 0.0
    C_wrong[4:, n0 + 2 * (D - 2):n0 + 2 * (D - 1)] = np.eye(2)  # z_(D-1): one step too recent
    C_right, pol.C = pol.C, C_wrong
    try:
        wrong = _innovation_rms(pol)
    finally:
        pol.C = C_right
    assert right < 0.02 and wrong > 0.2


def test_the_preview_adds_no_information_to_the_coupled_filter(pols):
    # the preview is the front tyre deflections of D steps ago, which the filter has already used: the
    # one-step prediction error variance of each corner's road-holding signal falls by < 0.1 % (the
    # filter counts the preview's 1 % noise as independent: its only "gain")
    lqg, prev = pols
    n = lqg.n
    C = lqg.gains["dm"]["C_rh"]
    v0 = np.diag(C @ lqg.gains["P"] @ C.T)
    v1 = np.diag(C @ prev.gains["P"][:n, :n] @ C.T)
    assert np.all(v1 <= v0) and np.all(v0 - v1 < 1e-3 * v0)
    # the steady filter without the preview rows on the augmented model is lqg's filter
    np.testing.assert_allclose(prev.gains["M0"][:n], lqg.M, rtol=0, atol=1e-9 * np.abs(lqg.M).max())


def test_lqg_preview_road_holding_equals_lqg_and_the_information_bound_is_close(pols):
    # 4 seeds x 15 s: lqg-preview = lqg on every corner to 0.01 points (paired); the full-information
    # state feedback (lqr-fullcar: the true road and delay chains, i.e. the rear road of the next
    # wheelbase) is within 1 point of lqg at the rear: there is little left for any preview to give
    from baselines.lqg_full_car import FullStateLQRPolicy

    seeds, kw = [1000, 1001, 1002, 1003], {"duration_s": 15.0}
    recs = {}
    for pol in (*pols, FullStateLQRPolicy()):
        recs[pol.name] = add_corner_means(evaluate_policy(pol, seeds, kw))
    for c in ("fl", "fr", "rl", "rr"):
        key = f"{c}_road_holding_improvement_pct"
        a = np.array([r[key] for r in recs["lqg-fullcar"]])
        b = np.array([r[key] for r in recs["lqg-preview"]])
        bound = np.array([r[key] for r in recs["lqr-fullcar"]])
        assert np.abs(b - a).max() < 0.01
        if c in ("rl", "rr"):
            assert a.mean() > 18.0 and -0.5 < (bound - a).mean() < 1.0
