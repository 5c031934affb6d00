"""The full car's numbers for a seed do not depend on the BLAS thread count (the machine's cores)."""

import os
import subprocess
import sys

import numpy as np

from aero_env.dynamics import covariance_factor

SCRIPT = """
import numpy as np, gymnasium as gym, aero_env
env = gym.make("AeroFullCar-v0", backend="numpy", speed_kmh=150.0)
obs, _ = env.reset(seed=3)
for _ in range(40):
    obs, r, *_ = env.step(np.zeros(4, np.float32))
print(repr(float(r)), repr(obs.tobytes().hex()[:64]))
"""


def _run(threads: int) -> str:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": str(threads), "OMP_NUM_THREADS": str(threads)}
    return subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, check=True,
                          timeout=300).stdout


def test_same_seed_same_numbers_with_one_or_two_blas_threads():
    # before the per-input canonical noise factor and the one-thread model build, the two runs drove the car
    # over different roads (a mirror pair of eigenvectors rotated with the thread count)
    assert _run(1) == _run(2)


def test_canonical_factor_does_not_depend_on_the_eigenvector_signs():
    rng = np.random.default_rng(0)
    G = rng.normal(size=(6, 3))
    Q = G @ G.T
    L = covariance_factor(Q)
    np.testing.assert_allclose(L @ L.T, Q, atol=1e-12)
    # the same covariance, its eigenvectors computed in another basis order: the same canonical factor
    P = np.eye(6)[[3, 1, 5, 0, 2, 4]]
    L2 = P.T @ covariance_factor(P @ Q @ P.T)  # canonical in the permuted basis: re-signed in this one
    L2 *= np.where(1.0 / np.sqrt(np.arange(6) + 2.0) @ L2 < 0.0, -1.0, 1.0)
    np.testing.assert_allclose(L2, L, atol=1e-12)
