"""The vector env's step prologue and epilogue in one compiled pass each (numpy without numba).

:func:`load_actions` checks and copies the actions into the kernel's action row (:func:`load_corner_actions`:
the rows of C corners);
:func:`finish_step` copies the rewards out and sets the truncation flags.
"""

from __future__ import annotations

import math

import numpy as np

from aero_env.kernels.backend import HAVE_NUMBA

if HAVE_NUMBA:
    from numba import njit

_FMAX = float(np.finfo(np.float64).max)


def _load_actions_py(a, dst):
    if not (math.isfinite(a.max()) and math.isfinite(a.min())):  # max / min propagate NaN
        return False
    dst[:] = a
    return True


def _load_corner_actions_py(a, dst):
    if not (math.isfinite(a.max()) and math.isfinite(a.min())):
        return False
    dst[:] = a.reshape(dst.shape[1], dst.shape[0]).T
    return True


def _finish_step_py(src, t, limit, reward, truncated):
    reward[:] = src
    np.greater_equal(t, limit, out=truncated)
    return int(np.count_nonzero(truncated))


if HAVE_NUMBA:
    @njit(cache=True, error_model="numpy")
    def _load_actions_nb(a, dst):
        ok = True
        for i in range(a.size):  # an and-reduction (vectorised; no early exit)
            ok = ok & (abs(np.float64(a[i])) <= _FMAX)  # False for NaN and +-inf
        if ok:
            for i in range(a.size):
                dst[i] = a[i]
        return ok

    @njit(cache=True, error_model="numpy")
    def _load_corner_actions_nb(a, dst):
        C, n = dst.shape
        ok = True
        for i in range(a.size):
            ok = ok & (abs(np.float64(a[i])) <= _FMAX)
        if ok:
            for i in range(n):
                for c in range(C):
                    dst[c, i] = a[i * C + c]
        return ok

    @njit(cache=True, error_model="numpy")
    def _finish_step_nb(src, t, limit, reward, truncated):
        c = 0
        for i in range(src.size):
            reward[i] = src[i]
            e = t[i] >= limit
            truncated[i] = e
            c += np.int64(e)
        return c


def load_actions(a: np.ndarray, dst: np.ndarray, backend: str = "numba") -> bool:
    """Copy the actions ``a`` (1-D float32 or float64, one per car) into ``dst`` (the kernel's
    action row); False (nothing copied) if any is NaN or infinite.  One compiled pass instead of
    numpy's conversion, max, min and copy (the vector env's step prologue)."""
    if backend == "numba" and HAVE_NUMBA:
        return bool(_load_actions_nb(a, dst))
    return _load_actions_py(a, dst)


def load_corner_actions(a: np.ndarray, dst: np.ndarray, backend: str = "numba") -> bool:
    """Copy the actions ``a`` (1-D float32 or float64, car-major: car i's C corners at i C .. i C + C - 1) into
    ``dst`` (C, N) (the kernel's action rows); False (nothing copied) if any is NaN or infinite."""
    if backend == "numba" and HAVE_NUMBA:
        return bool(_load_corner_actions_nb(a, dst))
    return _load_corner_actions_py(a, dst)


def finish_step(src: np.ndarray, t: np.ndarray, limit: int, reward: np.ndarray, truncated: np.ndarray,
                backend: str = "numba") -> int:
    """Epilogue of a vector step: the rewards ``src`` into ``reward`` (fresh, (N,)), the
    truncation flags (step counters ``t`` >= ``limit``) into ``truncated``; returns how many
    cars end their episode."""
    if backend == "numba" and HAVE_NUMBA:
        return int(_finish_step_nb(src, t, limit, reward, truncated))
    return _finish_step_py(src, t, limit, reward, truncated)


