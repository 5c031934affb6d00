"""The discrete algebraic Riccati equation, solved where scipy's QZ reordering gives up.

``scipy.linalg.solve_discrete_are`` orders a generalised Schur form; on an ill-conditioned pencil the
reordering fails ("would be too far from generalized Schur form"), and whether it does depends on the BLAS
kernels: ``lqg-preview``'s filter at airfoil area 0.05 m^2 failed on OpenBLAS's Haswell kernels and solved on
SkylakeX's.  Every Riccati equation of the baselines goes through :func:`solve_dare` (``lqg``, ``lqg-fullcar``,
``lqg-preview``, the MPCs' terminal weight): scipy's solution wherever scipy solves, and otherwise the same
equation by the structure-preserving doubling algorithm
(Chu, Fan, Lin, Wang, "Structure-preserving algorithms for periodic discrete-time algebraic Riccati
equations", Int. J. Control 77(8), 2004), which needs no reordering and converges quadratically for a
stabilisable, detectable pair.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

#: Doubling stops when the iterate moves by less than this, relative to its norm.
DOUBLING_RTOL = 1e-13
#: At most this many doubling steps (each squares the closed loop's contraction: ~60 are far more than enough).
DOUBLING_MAX_STEPS = 200


def solve_dare(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """X with ``X = a^T X a - a^T X b (r + b^T X b)^-1 b^T X a + q`` (scipy's argument order).

    scipy's Schur method first; the doubling algorithm (:func:`dare_by_doubling`) when its reordering fails.
    """
    try:
        return scipy.linalg.solve_discrete_are(a, b, q, r)
    except (ValueError, np.linalg.LinAlgError):
        return dare_by_doubling(a, b, q, r)


def dare_by_doubling(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The stabilising solution of the DARE by structure-preserving doubling.

    Raises
    ------
    ValueError
        If it diverges or has not converged after :data:`DOUBLING_MAX_STEPS` steps (no stabilising solution).
    """
    A = np.array(a, dtype=float)
    G = b @ np.linalg.solve(r, b.T)
    H = np.array(q, dtype=float)
    eye = np.eye(A.shape[0])
    with np.errstate(over="ignore", invalid="ignore"):  # (a diverging iterate is reported below)
        for _ in range(DOUBLING_MAX_STEPS):
            W = eye + G @ H
            AW = A @ np.linalg.inv(W)  # A (I + G H)^-1
            G_next = G + AW @ G @ A.T
            H_next = H + A.T @ H @ np.linalg.solve(W, A)
            A = AW @ A
            G, H_prev, H = 0.5 * (G_next + G_next.T), H, 0.5 * (H_next + H_next.T)
            if not np.all(np.isfinite(H)):
                break
            if np.linalg.norm(H - H_prev) <= DOUBLING_RTOL * np.linalg.norm(H):
                if _is_stabilising(a, b, q, r, H):
                    return H
                break
    raise ValueError(f"the doubling algorithm did not converge (at most {DOUBLING_MAX_STEPS} steps) "
                     "(no stabilising Riccati solution)")


def _is_stabilising(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, X: np.ndarray) -> bool:
    """``X`` solves the DARE (residual below 1e-8 of its norm) and its gain makes ``a - b k`` stable."""
    if not np.all(np.isfinite(X)):
        return False
    k = np.linalg.solve(r + b.T @ X @ b, b.T @ X @ a)
    residual = np.linalg.norm(a.T @ X @ a - a.T @ X @ b @ k + q - X)
    return residual <= 1e-8 * np.linalg.norm(X) and max(abs(np.linalg.eigvals(a - b @ k))) < 1.0
