"""Which step implementation runs, and on how many threads.

numba is the optional ``speed`` extra: without it (or with ``AERO_ENV_NO_NUMBA=1``) every
batch runs the numpy backend.
"""

from __future__ import annotations

import math
import os

try:  # numba is the optional "speed" extra
    if os.environ.get("AERO_ENV_NO_NUMBA"):
        raise ImportError("AERO_ENV_NO_NUMBA is set")
    import numba

    HAVE_NUMBA = True
except ImportError:
    numba = None
    HAVE_NUMBA = False

BACKENDS = ("auto", "numba", "numpy")


def select_backend(requested: str | None = None) -> str:
    """The backend to use: ``"numba"`` or ``"numpy"``.

    Parameters
    ----------
    requested : {"auto", "numba", "numpy"} or None
        None reads ``AERO_ENV_BACKEND`` (default ``"auto"``).  ``"auto"`` is numba when it
        imports (``AERO_ENV_NO_NUMBA=1`` hides it), else numpy; ``"numba"`` without numba
        raises ``ImportError``.
    """
    if requested is None:
        requested = os.environ.get("AERO_ENV_BACKEND", "auto") or "auto"
    if requested not in BACKENDS:
        raise ValueError(f"backend must be one of {list(BACKENDS)}, got {requested!r}")
    if requested == "auto":
        return "numba" if HAVE_NUMBA else "numpy"
    if requested == "numba" and not HAVE_NUMBA:
        raise ImportError("backend='numba' needs numba (pip install 'aero-env[speed]')")
    return requested


#: Below this many cars ``threads="auto"`` always runs the serial kernel.
PARALLEL_MIN_CARS = 1024


def select_threads(requested: int | str | None = None) -> int | str:
    """Threads of the numba kernel: ``requested``, else ``AERO_ENV_THREADS``, else ``"auto"``.

    An int k: k threads (0 = all of numba's); ``"auto"``: the serial kernel below
    ``PARALLEL_MIN_CARS`` cars, and above it whichever of the serial and the all-threads kernel
    is faster right now (:class:`AdaptiveStep`: on a shared machine, a parallel region whose
    second thread waits for a busy core costs more than it saves).  Results are the same bit
    for bit whatever the choice.
    """
    if requested is None:
        env = os.environ.get("AERO_ENV_THREADS", "").strip()
        requested = env if env else "auto"
    if requested == "auto":
        return "auto" if HAVE_NUMBA else 1
    try:
        k = int(requested)
    except (TypeError, ValueError):
        raise ValueError(f"threads must be 'auto' or an int >= 0, got {requested!r}") from None
    if k < 0:
        raise ValueError(f"threads must be 'auto' or an int >= 0, got {requested!r}")
    if not HAVE_NUMBA:
        return 1
    return numba.config.NUMBA_NUM_THREADS if k == 0 else min(k, numba.config.NUMBA_NUM_THREADS)


def threaded(fn, threads: int):
    """``fn`` run with numba's thread count set to ``threads`` (restored afterwards)."""

    def call(*args):
        prev = numba.get_num_threads()
        if prev != threads:
            numba.set_num_threads(threads)
            try:
                return fn(*args)
            finally:
                numba.set_num_threads(prev)
        return fn(*args)

    return call


class AdaptiveStep:
    """Run the step with the serial or the parallel kernel, whichever was faster lately.

    The other kernel is probed after ``probe`` calls: it runs ``PROBE_CALLS`` consecutive
    steps and its cost is the fastest of them but the first (a parallel region after a serial
    stretch first has to wake its sleeping threads, which would bias every probe against it).
    Each time it loses, the interval doubles (up to ``max_probe``), so that a parallel region
    that waits for a core busy with another process is rarely paid for.  The running kernel's
    cost is an exponential average of its wall time.  Both give the same result bit for bit.
    """

    PROBE_CALLS = 3

    def __init__(self, serial, parallel, probe: int = 50, max_probe: int = 1600) -> None:
        import time

        self._kernels = self.kernels = (serial, parallel)
        self._clock = time.perf_counter
        self.min_probe = probe
        self.max_probe = max_probe
        self.interval = probe
        self.countdown = 1
        self.mode = 1  # 0 serial, 1 parallel
        self.cost = [math.inf, math.inf]
        self._probe_left = 0
        self._probe_best = math.inf

    def __call__(self, *args):
        mode = self.mode
        if self._probe_left == 0:
            self.countdown -= 1
            if self.countdown <= 0 or self.cost[1 - mode] == math.inf:
                self._probe_left = self.PROBE_CALLS
                self._probe_best = math.inf
        probing = self._probe_left > 0
        if probing:
            mode = 1 - mode
        t0 = self._clock()
        out = self._kernels[mode](*args)
        dt = self._clock() - t0
        if not probing:
            c = self.cost[mode]
            self.cost[mode] = dt if c == math.inf else 0.8 * c + 0.2 * dt
            return out
        self._probe_left -= 1
        if self._probe_left < self.PROBE_CALLS - 1:  # the first call of a probe only warms up
            self._probe_best = min(self._probe_best, dt)
        if self._probe_left == 0:
            self.cost[mode] = self._probe_best
            if self._probe_best < self.cost[1 - mode]:
                self.mode = mode
                self.interval = self.min_probe
            else:
                self.interval = min(2 * self.interval, self.max_probe)
            self.countdown = self.interval
        return out

