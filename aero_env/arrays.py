"""Cache-line-aligned arrays and a batch-size-independent product for the batch core; one BLAS thread
for model builds."""

from __future__ import annotations

import functools
import os

import numpy as np

#: Byte alignment of the kernel's arrays: a cache line (with rows of a multiple of 8 float64,
#: ``kernels.padded_columns``, every row and every chunk of a row then starts on one, and no
#: vector load straddles two lines: numpy's own large arrays start 16 bytes into a page).
ALIGN = 64


def aligned_zeros(shape, dtype=np.float64) -> np.ndarray:
    """``np.zeros(shape, dtype)`` whose data starts on an ``ALIGN``-byte boundary."""
    dt = np.dtype(dtype)
    n = int(np.prod(shape))
    buf = np.zeros(n * dt.itemsize + ALIGN, dtype=np.uint8)
    off = (-buf.ctypes.data) % ALIGN
    return buf[off:off + n * dt.itemsize].view(dt).reshape(shape)


def aligned_copy(a: np.ndarray) -> np.ndarray:
    """``a`` itself if aligned, else an aligned copy."""
    if a.ctypes.data % ALIGN == 0:
        return a
    out = aligned_zeros(a.shape, a.dtype)
    out[...] = a
    return out


def factor_times(P: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """``P @ Z`` summed column by column in a fixed order: the same bits for a car whatever
    else is in the batch (a BLAS product's rounding depends on the matrix sizes)."""
    out = P[:, :1] * Z[0]
    for j in range(1, P.shape[1]):
        out += P[:, j:j + 1] * Z[j]
    return out


def physical_memory_bytes() -> int:
    """The machine's physical memory [bytes] (a large number where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return 1 << 50


def one_blas_thread(fn):
    """``fn`` run with one BLAS thread (threadpoolctl): for model builds whose LAPACK results (eigenvectors,
    matrix exponentials) otherwise change at round-off with the BLAS thread count, i.e. with the machine's
    cores and with ``OPENBLAS_NUM_THREADS``, and with them the numbers a seed gives."""
    @functools.wraps(fn)
    def wrapped(*args, **kwargs):
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1, user_api="blas"):
            return fn(*args, **kwargs)
    return wrapped
