"""Elementwise math of the task and physics functions, and the mark that makes them compilable.

The functions that define the simulation (lift curve, drag, hinge moment and actuator power
in :mod:`aero_env.airfoil`; the reward terms in :mod:`aero_env.reward`; the sensor
observation in :mod:`aero_env.observation`; the counter-based noise in :mod:`aero_env.rng`)
are written once, in plain arithmetic on these primitives, and marked :func:`elementwise`.
The numpy backend and the public helpers call them on arrays with the numpy primitives
below.  The numba kernel compiles the very same code objects with the primitives rebound to
its branch-free scalar versions (:mod:`aero_env.kernels.fmath`, :func:`aero_env.kernels.jit.compiled`),
so that editing a documented function changes both backends.

Rules for an elementwise function: arithmetic, comparisons through the primitives, calls of
other elementwise functions or primitives, and indexing of 1-D parameter arrays; no numpy
calls (they do not exist in the kernel's scalar world), no Python containers.
"""

from __future__ import annotations

import math

import numpy as np

_TWO_PI = 2.0 * math.pi

log = np.log
sqrt = np.sqrt
to_float = np.float64


def clip(x, lo, hi):
    """``min(max(x, lo), hi)`` (the kernel: two selects)."""
    return np.minimum(np.maximum(x, lo), hi)


def cossin(x):
    """``(cos x, sin x)``."""
    return np.cos(x), np.sin(x)


def cossin_2pi(u):
    """``(cos 2 pi u, sin 2 pi u)``."""
    a = u * _TWO_PI
    return np.cos(a), np.sin(a)


def to_index(x):
    """``x`` >= 0 truncated to an integer index."""
    return np.asarray(x).astype(np.int64)


def cell_index(u, n_cells):
    """``floor(u)`` as an index in ``[0, n_cells - 1]`` for ``u >= 0``."""
    return np.minimum(to_index(u), to_index(n_cells) - 1)


#: Names an elementwise function may use for primitives (rebound by the numba kernel).
PRIMITIVES = ("log", "sqrt", "to_float", "to_index", "clip", "cossin", "cossin_2pi", "cell_index")


def elementwise(fn):
    """Mark ``fn`` as an elementwise definition that the compiled kernel builds from."""
    fn.__aero_elementwise__ = True
    return fn
