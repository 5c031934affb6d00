"""The vector env's compiled reset draws are the Python draws, bit for bit."""

import gymnasium as gym
import numpy as np
import pytest

import aero_env  # noqa: F401
from aero_env.kernels.backend import HAVE_NUMBA
from aero_env.kernels.draws import CarStreams, car_streams, draw_reset

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="the compiled draws need numba")


def test_compiled_draws_equal_the_python_draws_and_advance_the_same_state():
    n, width = 300, 6
    a = [np.random.default_rng(s) for s in range(n)]
    b = [np.random.default_rng(s) for s in range(n)]
    streams = CarStreams(b)
    idx = np.arange(0, n, 3)  # a subset, as a partial auto-reset draws
    for _ in range(40):  # 40 x 100 x 6 normals: the ziggurat's rare branches are taken too
        k1, z1 = np.empty((idx.size, 2), np.uint64), np.empty((idx.size, width))
        k2, z2 = np.empty_like(k1), np.empty_like(z1)
        draw_reset([a[i] for i in idx], idx, k1, z1)
        draw_reset([b[i] for i in idx], idx, k2, z2, streams)
        assert np.array_equal(k1, k2) and np.array_equal(z1, z2)
    assert all(x.bit_generator.state == y.bit_generator.state for x, y in zip(a, b, strict=True))


def test_streams_follow_the_generators():
    g = [np.random.default_rng(s) for s in range(4)]
    s = car_streams(g, "numba")
    assert car_streams(g, "numba", s) is s  # the same generators: kept
    g2 = list(g)
    g2[1] = np.random.default_rng(9)
    assert car_streams(g2, "numba", s) is not s  # one replaced (a reseed): rebuilt
    assert car_streams(g, "numpy") is None


def test_vector_env_resets_equal_single_envs_after_auto_reset():
    n = 5
    vec = gym.make_vec("AeroQuarterCar-v0", num_envs=n, vectorization_mode="vector_entry_point", duration_s=0.5)
    obs, _ = vec.reset(seed=11)
    singles = [gym.make("AeroQuarterCar-v0", duration_s=0.5) for _ in range(n)]
    want = [e.reset(seed=11 + i)[0] for i, e in enumerate(singles)]
    assert np.array_equal(obs, np.stack(want))
    a = np.zeros(n, dtype=np.float32)
    for _ in range(vec.unwrapped.core.max_steps + 1):  # to the end, then the next-step auto-reset
        obs, *_ = vec.step(a)
    want = [e.reset()[0] for e in singles]  # the second episode's start, from each car's generator
    assert np.array_equal(obs, np.stack(want))
