"""The ``mpc`` baseline's compute: wall time of one OSQP solve per car and control step (prints the numbers).

Median and 99th percentile against the control period (5 ms at 200 Hz) of the wall time of update +
warm start + solve through OSQP's Python interface, the OSQP iterations, and the evaluation cost per
simulated second of one car (mpc, lqg, clairvoyant).  Nominal condition, ``--seeds`` roads x
``--duration-s`` s.

    python benchmarks/mpc_timing.py
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from aero_env.evaluation import evaluate_policy
from baselines.clairvoyant import ClairvoyantPolicy
from baselines.mpc import MPCPolicy
from baselines.policies import make_policy


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=1000)
    p.add_argument("--duration-s", type=float, default=20.0)
    a = p.parse_args(argv)
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    kw = {"duration_s": a.duration_s}
    sim_s = a.seeds * a.duration_s
    pol = MPCPolicy(timing=True)
    t0 = time.perf_counter()
    evaluate_policy(pol, seeds, kw)
    wall = time.perf_counter() - t0
    ts = np.array(pol.solve_times) * 1e3
    period_ms = 1e3 / pol.control_hz
    print(f"mpc (horizon {pol.horizon}, eps {pol.eps_abs:g}): {ts.size} solves; per solve median "
          f"{np.median(ts):.3f} ms, p99 {np.percentile(ts, 99):.3f} ms, max {ts.max():.3f} ms vs the "
          f"{period_ms:g} ms control period "
          f"(p99 / period = {np.percentile(ts, 99) / period_ms:.2f}); OSQP iterations median "
          f"{np.median(pol.iterations):.0f}, p99 {np.percentile(pol.iterations, 99):.0f}")
    for name, build in (("mpc", None), ("lqg", lambda: make_policy("lqg")), ("clairvoyant", ClairvoyantPolicy)):
        if build is not None:
            t0 = time.perf_counter()
            evaluate_policy(build(), seeds, kw)
            wall = time.perf_counter() - t0
        print(f"{name}: evaluation {wall:.1f} s for {a.seeds} roads x {a.duration_s:g} s "
              f"({wall / sim_s * 1e3:.1f} ms per simulated car-second)")


if __name__ == "__main__":
    main()
