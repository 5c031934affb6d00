"""Counter-based normal variates: the road and sensor noise of every step.

A car's noise at step t is a pure function of its key (drawn at reset from the env's
``np_random``) and the counter, so that a car's numbers do not depend on which other cars
share the batch, and the compiled kernel and numpy give the same stream.

SplitMix64 of ``key + golden * (2 h counter + i + 1)`` (h = ceil(r / 2)) gives 53-bit
uniforms; Box-Muller turns pairs of them into normals.  :func:`splitmix64`,
:func:`uniform53` and :func:`normal_pair` are the one definition (elementwise: the kernel
compiles them); the array functions below vectorise them over cars and counters.
"""

from __future__ import annotations

import numpy as np

from aero_env.elementwise import cossin_2pi, elementwise, log, sqrt, to_float

GOLDEN = 0x9E3779B97F4A7C15
_GOLDEN = np.uint64(GOLDEN)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TWO_M53 = 1.0 / 9007199254740992.0
_MASK64 = (1 << 64) - 1


@elementwise
def splitmix64(x):
    """SplitMix64's finaliser on uint64 (wrapping arithmetic)."""
    z = x ^ (x >> _S30)
    z = z * _M1
    z = z ^ (z >> _S27)
    z = z * _M2
    return z ^ (z >> _S31)


@elementwise
def uniform53(z):
    """A uniform in (0, 1] from the top 53 bits of ``z`` (the top value rounds to 1.0; never 0)."""
    return (to_float(z >> _S11) + 0.5) * _TWO_M53


@elementwise
def normal_pair(u1, u2):
    """Two independent standard normals from two uniforms (Box-Muller)."""
    rad = sqrt(-2.0 * log(u1))
    c, s = cossin_2pi(u2)
    return rad * c, rad * s


_OFFSETS: dict[int, np.ndarray] = {}


def _offsets(n: int) -> np.ndarray:
    """(i + 1) * golden mod 2**64 for i < n (cached)."""
    off = _OFFSETS.get(n)
    if off is None:
        off = np.array([((i + 1) * GOLDEN) & _MASK64 for i in range(n)], dtype=np.uint64)
        _OFFSETS[n] = off
    return off


def _normals_of_uniforms(u: np.ndarray, half: int) -> np.ndarray:
    """Normals (..., 2 half) from uniforms (..., 2 half): the first half pairs with the second."""
    c, s = normal_pair(u[..., :half], u[..., half:2 * half])
    return np.concatenate([c, s], axis=-1)


def counter_normals_block(keys: np.ndarray, counter: int, r: int, m: int) -> np.ndarray:
    """Normals of the ``m`` consecutive counters ``counter .. counter + m - 1``, (len(keys), m, r).

    Entry ``[:, j]`` equals ``counter_normals(keys, counter + j, r)`` bit for bit (the
    uniforms of consecutive counters are consecutive offsets of the same stream).
    """
    keys = np.asarray(keys, dtype=np.uint64)
    half = (r + 1) // 2
    base = np.uint64((2 * half * int(counter) * GOLDEN) & _MASK64)
    with np.errstate(over="ignore"):
        u = uniform53(splitmix64(keys[:, None] + (_offsets(2 * half * m) + base)))
    u = u.reshape(keys.shape[0], m, 2 * half)
    return _normals_of_uniforms(u, half)[:, :, :r]


def counter_normals(keys: np.ndarray, counter: int, r: int) -> np.ndarray:
    """Standard normal variates (len(keys), r), a pure function of (key, counter, index)."""
    return counter_normals_block(keys, counter, r, 1)[:, 0]


def counter_normals_rows(keys: np.ndarray, t: np.ndarray, r: int) -> np.ndarray:
    """:func:`counter_normals` with a per-car counter ``t``, (len(keys), r)."""
    keys = np.asarray(keys, dtype=np.uint64)
    out = np.empty((keys.size, r))
    for tv in np.unique(t):
        sel = t == tv
        out[sel] = counter_normals(keys[sel], int(tv), r)
    return out
