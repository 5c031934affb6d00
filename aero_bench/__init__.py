"""aero-bench: the benchmark application on top of :mod:`aero_env`, :mod:`baselines` and :mod:`agents`.

* :mod:`aero_bench.cli` — the ``aero-bench`` command (``main(argv)``).
* :mod:`aero_bench.registry` — policy names: the classical baselines, the shipped agents and
  agent references (run directories, model files).
* :mod:`aero_bench.leaderboard` — every policy on one fixed, versioned suite (``docs/leaderboard.md``).

The library (:mod:`aero_env`) imports nothing from here.
"""

from aero_env import __version__
from agents.residual import register_front_end


def _lqg_residual(scale: float):
    from baselines.residual import LQGResidual

    return LQGResidual(scale)


def _kalman_observer():
    from baselines.residual import KalmanObserver

    return KalmanObserver()


# the residual base of ppo-residual and the memory of ppo / ppo-generalist (agents.residual; baselines.residual)
register_front_end("residual", "lqg", _lqg_residual)
register_front_end("observer", "kalman", _kalman_observer)

__all__ = ["__version__"]
