"""The clairvoyant ceiling's convergence in its window and re-solve interval (prints the numbers).

At the nominal condition on road seeds ``--first-seed ..`` (``--seeds`` roads x ``--duration-s`` s),
each (window W, re-solve every K) row is the clairvoyant's road-holding improvement (mean [95 %
Student-t half-width over roads]) and its paired difference to the chosen (W, K) of
:mod:`baselines.clairvoyant`: converged when longer windows and shorter intervals change it by less
than its interval.

    python benchmarks/clairvoyant_convergence.py
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from aero_env.evaluation import evaluate_policy
from aero_env.stats import t_halfwidth
from baselines.clairvoyant import RESOLVE_EVERY, WINDOW, ClairvoyantPolicy


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=1000)
    p.add_argument("--duration-s", type=float, default=20.0)
    p.add_argument("--rows", nargs="+", default=["25,5", "50,5", "100,1", "100,2", "100,10", "200,5"],
                   help="W,K pairs")
    a = p.parse_args(argv)
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    kw = {"duration_s": a.duration_s}

    def run(W: int, K: int):
        t0 = time.perf_counter()
        recs = evaluate_policy(ClairvoyantPolicy(window=W, resolve_every=K), seeds, kw)
        return np.array([r["road_holding_improvement_pct"] for r in recs]), recs, time.perf_counter() - t0

    ref, _, _ = run(WINDOW, RESOLVE_EVERY)
    print(f"nominal, seeds {seeds[0]}..{seeds[-1]} x {a.duration_s:g} s; chosen W = {WINDOW}, K = {RESOLVE_EVERY}: "
          f"RH {ref.mean():+.2f} ± {t_halfwidth(ref):.2f} %")
    print("| window W (steps) | re-solve every K | RH % | minus chosen (paired) | comfort % | saturation | wall s |")
    print("|---|---|---|---|---|---|---|")
    for row in a.rows:
        W, K = (int(v) for v in row.split(","))
        rh, recs, wall = run(W, K)
        d = rh - ref
        print(f"| {W} | {K} | {rh.mean():+.2f} ± {t_halfwidth(rh):.2f} | {d.mean():+.3f} ± {t_halfwidth(d):.3f} | "
              f"{np.mean([r['comfort_improvement_pct'] for r in recs]):+.2f} | "
              f"{np.mean([r['alpha_saturation_fraction'] for r in recs]):.3f} | {wall:.1f} |", flush=True)


if __name__ == "__main__":
    main()
