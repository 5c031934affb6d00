"""``baselines.riccati``: the doubling algorithm against scipy's Schur method, and the Riccati residual where
scipy's reordering fails (``lqg-preview``'s filter at area 0.05 m^2 on OpenBLAS's Haswell kernels)."""

import numpy as np
import pytest
import scipy.linalg

from baselines.riccati import dare_by_doubling, solve_dare


def _residual(a, b, q, r, X):
    k = np.linalg.solve(r + b.T @ X @ b, b.T @ X @ a)
    return np.linalg.norm(a.T @ X @ a - a.T @ X @ b @ k + q - X) / np.linalg.norm(X)


def test_doubling_equals_the_schur_method_on_a_random_system():
    rng = np.random.default_rng(3)
    n, m = 12, 3
    a = rng.normal(size=(n, n))
    a *= 1.2 / max(abs(np.linalg.eigvals(a)))  # open-loop unstable: the Riccati gain must stabilise
    b, c = rng.normal(size=(n, m)), rng.normal(size=(4, n))
    q, r = c.T @ c + 1e-3 * np.eye(n), np.diag([1.0, 2.0, 0.5])
    X = dare_by_doubling(a, b, q, r)
    np.testing.assert_allclose(X, scipy.linalg.solve_discrete_are(a, b, q, r), rtol=1e-9, atol=1e-9 * abs(X).max())
    assert _residual(a, b, q, r, X) < 1e-12
    closed = a - b @ np.linalg.solve(r + b.T @ X @ b, b.T @ X @ a)
    assert max(abs(np.linalg.eigvals(closed))) < 1.0


def test_no_stabilising_solution_is_an_error():
    a, b = np.diag([2.0, 0.5]), np.array([[0.0], [1.0]])  # the unstable mode is not reachable
    with pytest.raises(ValueError, match="did not converge"):
        dare_by_doubling(a, b, np.eye(2), np.eye(1))


def test_lqg_preview_filter_solves_at_every_grid_condition():
    """The filter's Riccati equation at the paper's 7 conditions: the solution (scipy's or the doubling's)
    satisfies the equation to 1e-9 and gives a stable filter."""
    import gymnasium as gym

    import aero_env  # noqa: F401
    from baselines.lqg_full_car import condition_key
    from baselines.lqg_preview import augmented_model

    for kw in ({}, {"speed_kmh": 150.0}, {"speed_kmh": 250.0}, {"iri": 2.0}, {"iri": 5.0},
               {"airfoil_area": 0.05}, {"airfoil_area": 0.15}):
        am = augmented_model(condition_key(gym.make("AeroFullCar-v0", preview=True, **kw).unwrapped.config))
        d = am["scale"]
        phi = am["Phi"] / d[:, None] * d[None, :]
        C = am["C_y"] * d[None, :]
        qw = am["Qw"] / np.outer(d, d) + 1e-12 * np.eye(d.size)
        rv = np.diag(1e-4 * am["y_var"])
        P = solve_dare(phi.T, C.T, qw, rv)
        assert _residual(phi.T, C.T, qw, rv, P) < 1e-9, kw
        M = np.linalg.solve(C @ P @ C.T + rv, C @ P).T
        assert max(abs(np.linalg.eigvals(phi - phi @ M @ C))) < 1.0, kw
