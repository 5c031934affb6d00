"""The reset's draws from each car's own generator, compiled for many-car resets.

A car's reset draws, from its generator and in this order, its road-noise and sensor-noise keys
(two raw 64-bit words of the bit generator) and the normals of its stationary initial state.
:func:`draw_reset` is that sequence; with a :class:`CarStreams` of the vector env's generators it
runs as one compiled pass over numba's port of numpy's ``Generator`` (the same bit generator state,
advanced in place, and the same ziggurat: the same numbers bit for bit, pinned by
``tests/test_env.py``), about 30x faster than a Python loop of two generator calls per car (at
N = 4096 the reset of every car took ~6 ms, a few per cent of an episode's steps).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from aero_env.kernels.backend import HAVE_NUMBA

if HAVE_NUMBA:
    from numba import njit
    from numba.typed import List as _TypedList

    @njit(cache=True)
    def _draw_reset_nb(gens, idx, keys, Z):
        for k in range(idx.size):
            g = gens[idx[k]]
            # a full-range endpoint draw is one raw word (numpy and numba: the unmasked path)
            keys[k, 0] = g.integers(0, 18446744073709551615, endpoint=True, dtype=np.uint64)
            keys[k, 1] = g.integers(0, 18446744073709551615, endpoint=True, dtype=np.uint64)
            for j in range(Z.shape[1]):
                Z[k, j] = g.standard_normal()


class CarStreams:
    """Every car's generator, in car order, as the compiled draws take them.

    Built once per reseed (about 9 us per car); :meth:`matches` tells whether it still holds
    exactly the given generators.
    """

    def __init__(self, rngs: Sequence[np.random.Generator]) -> None:
        self.rngs = list(rngs)
        self._typed = _TypedList(self.rngs)

    def matches(self, rngs: Sequence[np.random.Generator]) -> bool:
        """True if ``rngs`` are this object's generators, the same objects in the same order."""
        return len(rngs) == len(self.rngs) and all(a is b for a, b in zip(rngs, self.rngs, strict=True))


def car_streams(rngs: Sequence[np.random.Generator], backend: str,
                previous: CarStreams | None = None) -> CarStreams | None:
    """The :class:`CarStreams` of ``rngs`` for the numba backend (``previous`` if it still
    matches), None for the numpy backend or without numba (the Python draws)."""
    if backend != "numba" or not HAVE_NUMBA:
        return None
    if previous is not None and previous.matches(rngs):
        return previous
    return CarStreams(rngs)


def draw_reset(rngs: Sequence[np.random.Generator], idx: np.ndarray, keys: np.ndarray, Z: np.ndarray,
               streams: CarStreams | None = None) -> None:
    """The reset draws of cars ``idx``: ``keys[k]`` (2 uint64) and ``Z[k]`` (the state's normals)
    from car ``idx[k]``'s generator, ``rngs[k]`` (or ``streams``' generator of car ``idx[k]``,
    the same object, through the compiled pass)."""
    if streams is not None:
        _draw_reset_nb(streams._typed, np.ascontiguousarray(idx, dtype=np.int64), keys, Z)
        return
    for k, rng in enumerate(rngs[:len(idx)]):
        keys[k] = rng.bit_generator.random_raw(2)
        rng.standard_normal(out=Z[k])
