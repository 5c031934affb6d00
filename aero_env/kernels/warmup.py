"""Compile (or load from numba's cache) the kernels ahead of time: ``python -m aero_env.kernels``."""

from __future__ import annotations

import sys

import numpy as np

from aero_env.kernels.backend import HAVE_NUMBA
from aero_env.kernels.draws import car_streams
from aero_env.kernels.epilogue import finish_step, load_actions, load_corner_actions


def warm_up(parallel: bool = False) -> float:
    """Compile (or load from numba's on-disk cache) the kernels; returns the seconds it took."""
    import time

    t0 = time.perf_counter()
    if HAVE_NUMBA:
        from aero_env.config import make_config
        from aero_env.core import QuarterCarBatch

        core = QuarterCarBatch(make_config(duration_s=0.5), 2, backend="numba", threads=2 if parallel else 1)
        rngs = [np.random.default_rng(i) for i in range(2)]
        core.reset_cars(np.arange(2), rngs, car_streams(rngs, "numba"))  # (the compiled reset draws)
        core.step(np.zeros(2))
        # the block-sparse kernel (models with several corners: the full car)
        fc = QuarterCarBatch(make_config(vehicle="full_car", duration_s=0.5), 2, backend="numba",
                             threads=2 if parallel else 1)
        fc.reset_cars(np.arange(2), [np.random.default_rng(i) for i in range(2)])
        fc.step(np.zeros((2, fc.C)))
        for dt in (np.float32, np.float64):  # the vector env's prologue, for both action dtypes
            load_actions(np.zeros(2, dtype=dt), core.F[core.action_row])
            load_corner_actions(np.zeros(2 * fc.C, dtype=dt), fc.F[fc.action_rows])
        finish_step(core.F[core.reward_row], core.t, 1, np.empty(2), np.empty(2, dtype=bool))
    return time.perf_counter() - t0


_READY = False


def ensure_compiled() -> None:
    """Compile (or load) the kernels once per process, saying so first when a compile is coming
    (the first use on a machine, or after an edit of a source the kernel is built from)."""
    global _READY
    if _READY or not HAVE_NUMBA:
        return
    from aero_env.kernels import cache

    _READY = True  # (set first: the warm-up's own batch comes back here)
    if cache.compile_expected():
        print("aero-env: compiling the numba step kernels (first use of this version on this machine; 3-4 "
              "minutes, cached afterwards; AERO_ENV_BACKEND=numpy skips it)", file=sys.stderr, flush=True)
        warm_up()
        warm_up(parallel=True)
        cache.mark_compiled()
