"""The balanced Lyapunov solve, and model builds that do not depend on the BLAS thread count.

A CI machine whose OpenBLAS ran other kernels (Haswell on an AMD Zen 5, SkylakeX before) moved the quarter car's
passive normalisers by 2e-5 relative and its draws entirely (eigenvector signs): ``aero_env/lyapunov.py``.
"""

import numpy as np
import pytest
import scipy.linalg
from threadpoolctl import threadpool_limits

from aero_env import dynamics as dyn
from aero_env.dynamics import OUT
from aero_env.lyapunov import balancing, reduced_lyapunov
from aero_env.params import AirfoilParams, QuarterCarParams, ServoParams

V = 200.0 / 3.6
ALPHA_R = 0.15


def _plant():
    a_t = ALPHA_R * V
    return dyn.continuous_plant(QuarterCarParams(), AirfoilParams(), ServoParams(), V, a_t, a_t), 2.0 * ALPHA_R * V


def _kronecker_lyapunov(A: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """P with A P + P A^T + Q = 0 by the vectorised linear system (not Bartels-Stewart), balanced."""
    t = balancing(A)
    Ab, Qb = A / t[:, None] * t[None, :], Q / np.outer(t, t)
    n = A.shape[0]
    eye = np.eye(n)
    vec = np.linalg.solve(np.kron(eye, Ab) + np.kron(Ab, eye), -Qb.reshape(-1))
    return vec.reshape(n, n) * np.outer(t, t)


def test_quarter_car_normalisers_against_an_independent_solve():
    """The normalisers (passive E[y^2] of the weighted road-holding and comfort signals) by the balanced, reduced
    Bartels-Stewart solve equal the vectorised linear system's to 1e-9; the plain unbalanced solve does not
    (seen: 6e-6 to 2e-5 relative, by BLAS kernels)."""
    cp, intensity = _plant()
    rows = cp["C_out"][[OUT["road_holding_signal"], OUT["comfort_signal"]]]
    got = np.diag(reduced_lyapunov(cp["A"], cp["b_noise"][:, None], rows, intensity))
    P = _kronecker_lyapunov(cp["A"], intensity * np.outer(cp["b_noise"], cp["b_noise"]))
    want = np.einsum("ij,jk,ik->i", rows, P, rows)
    np.testing.assert_allclose(got, want, rtol=1e-9)
    m = dyn.build_discrete_model(QuarterCarParams(), AirfoilParams(), ServoParams(), V, ALPHA_R, 0.005, 5)
    np.testing.assert_allclose([m.rh_norm, m.comfort_norm], want, rtol=1e-9)


def test_stationary_covariance_against_an_independent_solve():
    sigma = 0.01
    P, _ = dyn.stationary_covariance(QuarterCarParams(), AirfoilParams(), ServoParams(), V, ALPHA_R, sigma)
    cp, intensity = _plant()
    want = _kronecker_lyapunov(cp["A"], intensity * sigma**2 * np.outer(cp["b_noise"], cp["b_noise"]))
    scale = np.sqrt(np.outer(np.diag(want), np.diag(want))) + 1e-300
    # (1e-6 of the correlation scale: the weight filters' states, variances ~1e-11 of the car's, are where the
    # two methods part, at 4e-7; the normalisers above, what the rewards use, agree to 1e-9)
    assert np.max(np.abs(P - want) / scale) < 1e-6
    # the states the noise does not reach (the airfoil chain at rest) have exactly zero covariance
    unreached = np.diag(want) == 0.0
    assert unreached.any() and np.all(P[unreached] == 0.0)


def _lqg_design():
    from baselines import lqg
    from baselines.policies import make_policy

    lqg.design_model.cache_clear()
    p = make_policy("lqg")  # the registry builds every baseline on one BLAS thread
    return p.K, p.M


@pytest.mark.parametrize("build", ["quarter_car_model", "stationary_factor", "lqg_design"])
def test_builds_do_not_depend_on_the_blas_thread_count(build):
    """Bit for bit with one BLAS thread and with two: the cached builds run on one thread (``one_blas_thread``),
    so a cache filled in a two-thread process equals a Ray worker's (one thread)."""
    from aero_env import models

    def run():
        if build == "quarter_car_model":
            models.cached_model.cache_clear()
            m = models.cached_model(QuarterCarParams(), AirfoilParams(), ServoParams(), V, ALPHA_R, 0.005, 5,
                                    False, 20.0)
            return m.Ad, m.noise_factor, np.array([m.rh_norm, m.comfort_norm])
        if build == "stationary_factor":
            models.stationary_factor.cache_clear()
            return (models.stationary_factor(QuarterCarParams(), AirfoilParams(), ServoParams(), V, ALPHA_R),)
        return _lqg_design()

    with threadpool_limits(limits=2, user_api="blas"):
        two = run()
    with threadpool_limits(limits=1, user_api="blas"):
        one = run()
    for a, b in zip(two, one, strict=True):
        np.testing.assert_array_equal(a, b)


def test_unbalanced_solve_is_what_lost_the_digits():
    """The reason for the module: on the unbalanced 21 states, Bartels-Stewart is off by more than 1e-7 relative
    (a regression guard that the test above measures something: if the plain solve became exact, the
    balanced path would be needless)."""
    cp, intensity = _plant()
    row = cp["C_out"][OUT["road_holding_signal"]]
    plain = row @ scipy.linalg.solve_continuous_lyapunov(cp["A"], -intensity * np.outer(cp["b_noise"],
                                                                                       cp["b_noise"])) @ row
    good = reduced_lyapunov(cp["A"], cp["b_noise"][:, None], row, intensity)[0, 0]
    assert abs(plain / good - 1.0) > 1e-7
