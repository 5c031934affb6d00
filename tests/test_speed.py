"""The fast step (issue 4): backend selection, numba vs numpy, vector vs single bit for bit over
long runs with auto-reset, streaming metrics vs Welch, the hot-path contract, no leaks.

Speed itself is measured by ``benchmarks/`` (timings in tests are flaky on a shared machine).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tracemalloc

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import aero_env  # noqa: F401
from aero_env import kernels as kn
from aero_env.config import make_config
from aero_env.core import QuarterCarBatch
from aero_env.dynamics import OUT
from aero_env.rng import counter_normals, counter_normals_rows
from aero_env.vector_env import AeroQuarterCarVectorEnv

ENV_ID = "AeroQuarterCar-v0"
NUMBA = pytest.mark.skipif(not kn.HAVE_NUMBA, reason="numba is not installed")
PERF_KEYS = (
    "J_RH", "J_C", "road_holding_improvement_pct", "comfort_improvement_pct", "power_rms_w",
    "tire_deflection_rms_m", "passive_tire_deflection_rms_m", "chassis_accel_rms_mps2",
    "passive_chassis_accel_rms_mps2", "road_height_rms_m", "alpha_saturation_fraction",
    "wheel_liftoff_fraction",
)
CONFIGS = {
    "default": {},
    "full_state_noise_terms": {"observation": "full_state", "sensor_noise": 0.1, "comfort_weight": 1.0,
                               "effort_weight": 0.1},
    "randomised": {"randomize": {"speed_kmh": (150, 250), "airfoil_area": (0.05, 0.15), "iri": (2, 5)}},
    "iso8608": {"road_model": "iso8608", "duration_s": 2.0},
    "linear_variance": {"reward": "variance", "airfoil": {"lift_curve": "linear"}, "physics_hz": 2000.0},
}


# ---------------------------------------------------------------- backend selection
def test_backend_selection_is_explicit(monkeypatch):
    assert kn.select_backend("numpy") == "numpy"
    with pytest.raises(ValueError, match="backend must be one of"):
        kn.select_backend("cuda")
    monkeypatch.setenv("AERO_ENV_BACKEND", "numpy")
    assert kn.select_backend() == "numpy"
    assert QuarterCarBatch(make_config(duration_s=0.5), 2).backend == "numpy"
    monkeypatch.delenv("AERO_ENV_BACKEND")
    assert kn.select_backend() == ("numba" if kn.HAVE_NUMBA else "numpy")
    # without numba, "auto" falls back to numpy and "numba" is an error
    monkeypatch.setattr(kn.backend, "HAVE_NUMBA", False)
    assert kn.select_backend("auto") == "numpy"
    with pytest.raises(ImportError, match="needs numba"):
        kn.select_backend("numba")


def test_environment_runs_without_numba():
    """A fresh interpreter in which numba cannot be imported: the numpy backend is selected."""
    code = (
        "import sys; sys.modules['numba'] = None\n"
        "import gymnasium as gym, numpy as np, aero_env\n"
        "from aero_env import kernels as kn\n"
        "assert not kn.HAVE_NUMBA\n"
        "env = gym.make('AeroQuarterCar-v0', duration_s=0.5)\n"
        "assert env.unwrapped.core.backend == 'numpy'\n"
        "env.reset(seed=0)\n"
        "for _ in range(100): obs, r, te, tr, info = env.step(np.array([0.3], np.float32))\n"
        "assert tr and 'metrics' in info and type(r) is float\n"
        "vec = gym.make_vec('AeroQuarterCar-v0', num_envs=3, vectorization_mode='vector_entry_point', duration_s=0.5)\n"
        "vec.reset(seed=0); vec.step(np.zeros((3, 1), np.float32))\n"
        "print('ok')\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "AERO_ENV_BACKEND"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("ok")


def test_threads_selection(monkeypatch):
    assert kn.select_threads(1) == 1
    monkeypatch.setenv("AERO_ENV_THREADS", "1")
    assert kn.select_threads() == 1
    monkeypatch.delenv("AERO_ENV_THREADS")
    assert kn.select_threads() == ("auto" if kn.HAVE_NUMBA else 1)
    for bad in (-1, "many"):
        with pytest.raises(ValueError, match="threads must be"):
            kn.select_threads(bad)


# ---------------------------------------------------------------- numba == numpy
@NUMBA
def test_kernel_normals_match_counter_normals():
    keys = np.random.default_rng(0).integers(0, 2**63, 3000).astype(np.int64)
    keys[::7] = -keys[::7]  # high bit set: uint64 keys above 2**63
    t = np.random.default_rng(1).integers(0, 10**6, 3000).astype(np.int64)
    got = kn.normals_kernel(keys, t, 4)
    ref = counter_normals_rows(keys.view(np.uint64), t, 4)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14)
    np.testing.assert_allclose(kn.normals_kernel(keys[:5], np.full(5, 3), 8),
                               counter_normals(keys[:5].view(np.uint64), 3, 8), rtol=0, atol=1e-14)


def _run_core(backend: str, kw: dict, n: int, steps: int, metrics: str = "welch"):
    cfg = make_config(**kw)
    core = QuarterCarBatch(cfg, n, backend=backend, metrics=metrics)
    rngs = [np.random.default_rng(100 + i) for i in range(n)]
    core.reset_cars(np.arange(n), rngs)
    act = np.random.default_rng(5)
    xs, rewards, obs, mets = [], [], [], []
    for _ in range(steps):
        out = core.step(act.uniform(-1.5, 1.5, n))
        xs.append(core.x.copy())
        rewards.append(out["reward"])
        obs.append(out["obs"])
        if out["truncated"].all():
            mets.append(core.episode_metrics(np.arange(n)))
            core.reset_cars(np.arange(n), rngs)
    return np.array(xs), np.array(rewards), np.array(obs), mets


@NUMBA
@pytest.mark.parametrize("metrics", ["welch", "streaming"])
@pytest.mark.parametrize("name", list(CONFIGS))
def test_numba_and_numpy_backends_agree(name, metrics):
    """Two episodes (the default: 2 x 2000 steps) with auto-reset: states and rewards agree
    to round-off relative to their scale, observations to a float32 ulp, metrics to 1e-10."""
    kw = CONFIGS[name]
    steps = 2 * make_config(**kw).task.episode_steps
    a = _run_core("numba", kw, 3, steps, metrics)
    b = _run_core("numpy", kw, 3, steps, metrics)
    scale = np.abs(b[0]).max(axis=(0, 1)) + 1e-300
    assert (np.abs(a[0] - b[0]).max(axis=(0, 1)) / scale).max() < 1e-12
    assert np.abs(a[1] - b[1]).max() <= 1e-12 * np.abs(b[1]).max()
    np.testing.assert_allclose(a[2], b[2], rtol=2.0**-22, atol=1e-30)
    assert len(a[3]) == len(b[3]) == 2
    for ma, mb in zip(a[3], b[3], strict=True):
        for ca, cb in zip(ma, mb, strict=True):
            for k in PERF_KEYS:
                assert ca[k] == pytest.approx(cb[k], rel=1e-10, abs=1e-10), k


# ---------------------------------------------------------------- vector == singles, bit for bit
def _compare_long(kw: dict, n: int = 3, seed: int = 10, episodes: float = 2.5,
                  autoreset_mode=AutoresetMode.NEXT_STEP, metrics: str = "welch") -> int:
    """Vector env vs n single envs over ``episodes`` episodes: observations and rewards bit for
    bit (one compiled step for every N), metrics to 1e-12.  Returns the number of episode ends."""
    vec = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                       autoreset_mode=autoreset_mode, metrics=metrics, **kw)
    singles = [gym.make(ENV_ID, metrics=metrics, **kw) for _ in range(n)]
    T = singles[0].unwrapped.core.max_steps
    vobs, _ = vec.reset(seed=seed)
    sobs = np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)])
    assert vobs.tobytes() == sobs.tobytes()
    rng = np.random.default_rng(4321)
    pending = False
    ends = 0
    same_step = autoreset_mode == AutoresetMode.SAME_STEP
    for _ in range(int(episodes * T) + 3):
        actions = rng.uniform(-1.5, 1.5, (n, 1)).astype(np.float32)
        vobs, vrew, vterm, vtrunc, vinfo = vec.step(actions)
        if pending:
            assert not vtrunc.any() and (vrew == 0).all()
            sobs = np.stack([e.reset()[0] for e in singles])
            assert vobs.tobytes() == sobs.tobytes()
            pending = False
            continue
        res = [e.step(actions[i]) for i, e in enumerate(singles)]
        srew = np.array([r[1] for r in res])
        assert vrew.tobytes() == srew.tobytes()
        strunc = np.array([r[3] for r in res])
        assert (vtrunc == strunc).all() and not vterm.any()
        sobs = np.stack([r[0] for r in res])
        if strunc.any():
            ends += 1
            assert strunc.all() and vinfo["_metrics"].all()
            for i, r in enumerate(res):
                for k in PERF_KEYS:
                    assert vinfo["metrics"][k][i] == pytest.approx(r[4]["metrics"][k], rel=1e-12, abs=1e-12), k
            if same_step:
                final = np.stack(vinfo["final_obs"])
                assert final.tobytes() == sobs.tobytes() and vinfo["_final_obs"].all()
                sobs = np.stack([e.reset()[0] for e in singles])
            else:
                pending = True
        assert vobs.tobytes() == sobs.tobytes()
    vec.close()
    return ends


def test_vector_env_equals_single_envs_over_long_runs():
    """Full 10 s episodes (2000 steps), 2.5 of them: two auto-resets, every value bit for bit."""
    assert _compare_long({}) == 2


@pytest.mark.parametrize("kw", [{"randomize": {"speed_kmh": (150, 250), "airfoil_area": (0.05, 0.15), "iri": (2, 5)}},
                                {"observation": "full_state", "sensor_noise": 0.05, "comfort_weight": 0.5}],
                         ids=["randomised", "full_state_noise"])
def test_vector_env_equals_single_envs_other_configs(kw):
    assert _compare_long({**kw, "duration_s": 1.0}, n=4, episodes=3.5) == 3


def test_vector_env_same_step_autoreset_and_streaming_equal_single_envs():
    assert _compare_long({"duration_s": 1.0}, autoreset_mode=AutoresetMode.SAME_STEP, episodes=2.5) == 2
    assert _compare_long({"duration_s": 1.0}, metrics="streaming", episodes=2.5) == 2


@NUMBA
def test_parallel_kernel_equals_serial_kernel():
    n = kn.PARALLEL_MIN_CARS + 37
    outs = []
    for threads in (1, 2, "auto"):
        vec = AeroQuarterCarVectorEnv(n, duration_s=0.5, threads=threads)
        obs, _ = vec.reset(seed=0)
        rng = np.random.default_rng(0)
        acc = [obs]
        for _ in range(30):
            obs, r, *_ = vec.step(rng.uniform(-1, 1, (n, 1)))
            acc += [obs, r]
        outs.append(acc)
    for a, b, c in zip(*outs, strict=True):
        assert a.tobytes() == b.tobytes() == c.tobytes()


# ---------------------------------------------------------------- streaming metrics
def _episode_metrics(policy, metrics: str, n: int = 24, duration_s: float = 10.0, seed: int = 0):
    env = AeroQuarterCarVectorEnv(n, metrics=metrics, duration_s=duration_s)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(1)
    while True:
        obs, _, _, trunc, info = env.step(policy(obs, rng))
        if trunc.any():
            return info["metrics"]


POLICIES = {
    "random": lambda o, rng: rng.uniform(-1, 1, (o.shape[0], 1)),
    "tyre_feedback": lambda o, rng: np.clip(0.8 * o[:, :1], -1, 1),
    "bang_bang": lambda o, rng: np.sign(o[:, 2:3]),
}


@pytest.mark.parametrize("name", list(POLICIES))
def test_streaming_metrics_agree_with_welch(name):
    """Same trajectories (the extra filters never feed back); J_RH and J_C from the weighted
    signals vs the Welch ratio of PSD ratios.

    Both estimate the |H|^2 integral over 0-20 Hz with the same nominal (the twin on the same
    road), so the road's randomness cancels to first order in both.  What differs: the weight
    (s + alpha_r V) is the exact inverse of the eq. (6) road shaping, where Welch divides by a
    9-segment estimate of the road PSD; the band edge is a 4th-order Butterworth instead of a
    brick wall at 20 Hz; Welch's leakage.  Measured over 10 s episodes (24 seeds): per-episode
    differences have a spread of 1-1.5 % and a mean of at most 0.5 % (J_RH) and 1.3 % (J_C, the
    bang-bang policy, whose chassis motion above 20 Hz sits on the band edge).  Tolerances:
    5 % per episode (about 4 sigma) and 2.5 % on the mean.  Everything else is the same sum
    in a different order (1e-12).
    """
    w = _episode_metrics(POLICIES[name], "welch")
    s = _episode_metrics(POLICIES[name], "streaming")
    for key in ("J_RH", "J_C"):
        rel = s[key] / w[key] - 1.0
        assert np.abs(rel).max() < 0.05, (key, rel)
        assert abs(s[key].mean() / w[key].mean() - 1.0) < 0.025, key
    for key in PERF_KEYS[4:]:
        np.testing.assert_allclose(s[key], w[key], rtol=1e-12, atol=1e-300, err_msg=key)


def test_streaming_passive_policy_is_the_twin():
    """A passive car is its twin to round-off (as in the Welch mode: |J - 1| ~ 1e-16)."""
    s = _episode_metrics(lambda o, rng: np.zeros((o.shape[0], 1)), "streaming", n=6, duration_s=2.0)
    np.testing.assert_allclose(s["J_RH"], 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(s["J_C"], 1.0, rtol=0, atol=1e-12)


def test_streaming_twin_signals_are_the_passive_cars():
    """The twin's weighted signals (its own weight filters) under an active policy equal the
    active car's weighted signals when the policy is passive, on the same road."""
    cfg = make_config(duration_s=2.0)
    cores = []
    for active in (True, False):
        core = QuarterCarBatch(cfg, 2, metrics="streaming")
        core.reset_cars(np.arange(2), [np.random.default_rng(7), np.random.default_rng(8)])
        rng = np.random.default_rng(3)
        ys = []
        for _ in range(core.max_steps):
            a = rng.uniform(-1, 1, 2) if active else np.zeros(2)
            core.step(a)
            ys.append(core.F[core.S:core.S + core.P].T.copy())
        cores.append(np.array(ys))
    act, pas = cores
    for twin, car in ((kn.layout.Y_PRH, kn.layout.Y_RH), (kn.layout.Y_PCS, kn.layout.Y_CS)):
        scale = np.abs(pas[..., car]).max()
        assert np.abs(act[..., twin] - pas[..., car]).max() < 1e-12 * scale
    y_rh = kn.layout.Y_RH
    assert np.abs(act[..., y_rh] - pas[..., y_rh]).max() > 1e-3 * np.abs(pas[..., y_rh]).max()


def test_streaming_mode_rejects_unknown_names():
    with pytest.raises(ValueError, match="metrics must be one of"):
        AeroQuarterCarVectorEnv(2, metrics="fft")


# ---------------------------------------------------------------- hot path contract
def test_single_env_accepts_every_action_form():
    ref = gym.make(ENV_ID, duration_s=0.5)
    ref.reset(seed=4)
    forms = [np.array([0.25], np.float32), np.array([[0.25]], np.float64), [0.25], 0.25, np.float32(0.25),
             (0.25,)]
    expected = ref.step(np.array([0.25], np.float32))
    for a in forms:
        env = gym.make(ENV_ID, duration_s=0.5)
        env.reset(seed=4)
        got = env.step(a)
        assert got[0].tobytes() == expected[0].tobytes() and got[1] == expected[1], a
        assert set(got[4]) == {"reward_terms", "tire_deflection_m", "alpha_command_rad"}
        assert type(got[1]) is float and type(got[3]) is bool
    env = gym.make(ENV_ID, duration_s=0.5)
    env.reset(seed=4)
    for bad in (np.array([np.nan], np.float32), [math.inf]):
        with pytest.raises(ValueError, match=r"(?i)nan|infinite"):
            env.step(bad)
    with pytest.raises(ValueError, match="1 value"):
        env.step(np.zeros(2, np.float32))


def test_single_env_info_matches_outputs():
    env = gym.make(ENV_ID, duration_s=0.5, comfort_weight=0.5, effort_weight=0.1).unwrapped
    env.reset(seed=2)
    for a in (0.3, -0.7, 2.0):
        _, r, _, _, info = env.step(np.array([a], np.float32))
        y = env.core.outputs()[0]
        assert info["tire_deflection_m"] == y[OUT["tire_deflection"]]
        assert info["alpha_command_rad"] == pytest.approx(np.clip(a, -1, 1) * math.radians(15.0), rel=1e-7)
        assert sum(info["reward_terms"].values()) == pytest.approx(r, rel=1e-12, abs=1e-15)
        assert set(info["reward_terms"]) == {"road_holding", "comfort", "effort"}


def test_vector_env_rejects_bad_actions_before_stepping():
    vec = AeroQuarterCarVectorEnv(3, duration_s=0.5)
    vec.reset(seed=0)
    x0 = vec.core.x.copy()
    for bad in (np.array([[0.0], [np.nan], [0.0]]), np.array([[0.0], [1e308], [1e308]]) * 10):
        with pytest.raises(ValueError, match=r"(?i)nan|infinite"):
            vec.step(bad)
    with pytest.raises(ValueError, match="3 value"):
        vec.step(np.zeros((2, 1)))
    np.testing.assert_array_equal(vec.core.x, x0)
    # huge but finite actions are clipped, not rejected
    vec.step(np.full((3, 1), 1e308))


def test_stepping_does_not_leak_memory():
    """Steady state allocates nothing that survives a step (arrays are preallocated)."""
    vec = AeroQuarterCarVectorEnv(16, duration_s=0.5, metrics="streaming")
    vec.reset(seed=0)
    a = np.zeros((16, 1), np.float32)
    for _ in range(300):
        vec.step(a)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for _ in range(3000):
        vec.step(a)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    growth = sum(s.size_diff for s in after.compare_to(before, "filename"))
    assert growth < 64 * 1024, growth


def test_per_car_conditions_reproduce_single_envs():
    """One batch over several conditions: car i equals the single env built with its condition."""
    conds = [{"speed_kmh": 150.0}, {"iri": 5.0}, {"airfoil_area": 0.05}, {}, {"speed_kmh": 250.0, "iri": 2.0}]
    vec = AeroQuarterCarVectorEnv(len(conds), duration_s=0.5, conditions=conds)
    assert vec.metrics == "streaming"  # the vector env's default; the singles use it too
    singles = [gym.make(ENV_ID, duration_s=0.5, metrics="streaming", **c) for c in conds]
    vobs, _ = vec.reset(seed=3)
    sobs = np.stack([e.reset(seed=3 + i)[0] for i, e in enumerate(singles)])
    assert vobs.tobytes() == sobs.tobytes()
    rng = np.random.default_rng(0)
    for _ in range(100):
        a = rng.uniform(-1, 1, (len(conds), 1)).astype(np.float32)
        vobs, vrew, _, vtr, vinfo = vec.step(a)
        res = [e.step(a[i]) for i, e in enumerate(singles)]
        assert vobs.tobytes() == np.stack([r[0] for r in res]).tobytes()
        assert vrew.tobytes() == np.array([r[1] for r in res]).tobytes()
    assert vtr.all()
    for i, r in enumerate(res):
        m = r[4]["metrics"]
        for k in PERF_KEYS + ("speed_kmh", "iri", "airfoil_area"):
            # the power's k_v c arm is rounded once per condition: 1e-15 apart
            assert vinfo["metrics"][k][i] == pytest.approx(m[k], rel=1e-12, abs=1e-12), k
    with pytest.raises(ValueError, match="randomize"):
        AeroQuarterCarVectorEnv(2, conditions=[{}, {}], randomize={"iri": (2, 5)})
    with pytest.raises(ValueError, match="unknown key"):
        AeroQuarterCarVectorEnv(1, conditions=[{"mass": 3}])
    with pytest.raises(ValueError, match="entries"):
        AeroQuarterCarVectorEnv(2, conditions=[{}])


def test_adaptive_step_keeps_the_parallel_kernel_when_only_its_wake_up_is_slow(monkeypatch):
    """A parallel region after a serial stretch first wakes its threads: the probe discards
    that call, so a kernel that is faster in steady state is chosen (with a fake clock)."""
    clock = [0.0]
    last = {"mode": None}

    def fake(cost_steady, cost_first, mode):
        def fn(*args):
            clock[0] += cost_first if last["mode"] != mode else cost_steady
            last["mode"] = mode
            return mode
        return fn

    ad = kn.AdaptiveStep(fake(2.0, 2.0, 0), fake(1.0, 5.0, 1), probe=10, max_probe=40)
    ad._clock = lambda: clock[0]
    modes = [ad() for _ in range(500)]
    assert ad.mode == 1
    assert modes[-100:].count(1) >= 90  # parallel, but for the periodic serial probes


def test_the_first_compile_is_announced_and_then_recorded(tmp_path):
    """A compile is announced on stderr before the pause, once; the next process loads quietly."""
    import os

    if not kn.HAVE_NUMBA:
        pytest.skip("numba is not installed: nothing to compile")
    from aero_env.kernels import cache

    kn.ensure_compiled()
    assert not cache.compile_expected()  # (this process has the kernel; its digest is recorded)
    code = ("import gymnasium as gym, numpy as np, aero_env; e = gym.make('AeroQuarterCar-v0'); "
            "e.reset(seed=0); e.step(np.zeros(1, np.float32))")
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "compiling the numba step kernel" not in out.stderr
    digest = cache._digest_file()
    os.replace(digest, tmp_path / "saved")
    try:  # the digest gone: the process says a compile is coming (numba then loads its cache quickly)
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
        assert out.returncode == 0, out.stderr
        assert out.stderr.count("compiling the numba step kernel") == 1
    finally:
        if not os.path.exists(digest):
            os.replace(tmp_path / "saved", digest)
