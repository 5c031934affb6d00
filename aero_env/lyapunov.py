"""Stationary covariances of the augmented plants, well conditioned (continuous Lyapunov).

The augmented plants' matrices span ten decades (the weight filters' input gains ~1e9 beside
the servo's and the road's poles): solved as they are, ``scipy.linalg.solve_continuous_lyapunov``
loses up to 2e-5 relative on the quarter car's 21 states and 5e-4 on the full car's, and what it
loses depends on the BLAS kernels (OpenBLAS picks them by CPU) and their thread count, so the
passive normalisers and observation scales, and with them the rewards a seed gives, moved from one
machine to another.  :func:`reduced_lyapunov` solves on the states that the noise reaches and the
rows read, after an exact (powers-of-2) diagonal balancing: the quarter car's normalisers then agree
to 1e-11 between OpenBLAS's Haswell and SkylakeX kernels (``tests/test_lyapunov.py``).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg


def reachability(A: np.ndarray) -> np.ndarray:
    """R[i, j]: state i depends on state j through the graph of A (R[i, i] True)."""
    R = (A != 0.0) | np.eye(A.shape[0], dtype=bool)
    while True:
        nxt = (R.astype(np.int64) @ R.astype(np.int64)) > 0
        if (nxt == R).all():
            return R
        R = nxt


def balancing(A: np.ndarray) -> np.ndarray:
    """Diagonal t (powers of 2, so scaling by it is exact) with diag(t)^-1 A diag(t) balanced.

    The augmented plant's 1-norm is ~2.5e8 (the weight filters' input gains and the linear
    lift's), balanced ~2e3: the matrix exponential's error scales with the norm, so the
    discretisation and the Lyapunov solves run on the balanced matrices.
    """
    return np.diag(scipy.linalg.matrix_balance(A, permute=False, separate=False)[1]).copy()


def reduced_lyapunov(A: np.ndarray, B: np.ndarray, rows: np.ndarray, intensity: float) -> np.ndarray:
    """Covariance (k, k) of ``rows @ x`` for dx/dt = A x + B w, w white of ``intensity`` per column.

    Solved on the states that the noise reaches and the rows depend on, after diagonal
    balancing: any augmented plant (the quarter car's and the full car's).
    """
    rows = np.atleast_2d(rows)
    R = reachability(A)
    noisy = (R @ (B != 0)).any(axis=1)
    keep = np.flatnonzero(noisy & R[(rows != 0).any(axis=0)].any(axis=0))
    Ak, Bk = A[np.ix_(keep, keep)], B[keep]
    t = balancing(Ak)
    Ab = Ak / t[:, None] * t[None, :]
    Bb = Bk / t[:, None]
    P = scipy.linalg.solve_continuous_lyapunov(Ab, -intensity * Bb @ Bb.T)
    Cr = rows[:, keep] * t
    out = Cr @ P @ Cr.T
    return 0.5 * (out + out.T)
