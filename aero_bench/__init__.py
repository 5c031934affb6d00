"""aero-bench: the benchmark application on top of :mod:`aero_env`, :mod:`baselines` and :mod:`agents`.

* :mod:`aero_bench.cli` — the ``aero-bench`` command (``main(argv)``).
* :mod:`aero_bench.registry` — policy names: the classical baselines, the shipped agents and
  agent references (run directories, model files).
* :mod:`aero_bench.leaderboard` — every policy on one fixed, versioned suite (``docs/leaderboard.md``).

The library (:mod:`aero_env`) imports nothing from here.
"""

from aero_env import __version__
from agents.residual import register_base, register_observer


def _lqg_residual(scale: float):
    from baselines.residual import LQGResidual

    return LQGResidual(scale)


def _kalman_observer():
    from baselines.residual import KalmanObserver

    return KalmanObserver()


register_base("lqg", _lqg_residual)  # the residual base of ppo-residual (agents.residual; baselines.residual)
register_observer("kalman", _kalman_observer)  # the memory of ppo and ppo-generalist

__all__ = ["__version__"]
