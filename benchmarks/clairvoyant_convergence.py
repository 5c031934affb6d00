"""The clairvoyant ceiling's convergence in its window and re-solve interval (prints the numbers).

At each grid condition of ``--conditions`` (suite v3's quarter-car conditions, default all seven)
on road seeds ``--first-seed ..`` (``--seeds`` roads x ``--duration-s`` s), each (window W,
re-solve every K) row is the clairvoyant's road-holding improvement (mean [95 % Student-t
half-width over roads]) and its paired difference to the chosen (W, K) of
:mod:`baselines.clairvoyant`: converged when longer windows and shorter intervals change it by
less than its interval.  "solve ms" is the median wall time of one OSQP solve (one car), "iters"
the median OSQP iterations.

    python benchmarks/clairvoyant_convergence.py
    python benchmarks/clairvoyant_convergence.py --conditions nominal --rows 25,5 50,5 100,5 200,5
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from aero_env.evaluation import evaluate_policy
from aero_env.stats import t_halfwidth
from baselines.clairvoyant import RESOLVE_EVERY, WINDOW, ClairvoyantPolicy


def grid_conditions() -> dict[str, dict[str, float]]:
    """Suite v3's quarter-car conditions (aero_bench/suites/suite_v3.yml): id -> environment keywords."""
    from aero_bench.leaderboard.suite import load_suite

    vehicle = next(v for v, _ in load_suite("v3").views() if v.env_id == "AeroQuarterCar-v0")
    return {c.id: c.as_dict() for c in vehicle.conditions}


CONDITIONS = grid_conditions()


class _Timed(ClairvoyantPolicy):
    """The clairvoyant with the OSQP iterations and wall time of every solve recorded."""

    def receive_road(self, preview) -> None:
        super().receive_road(preview)
        for s in self._solvers:
            s.solve = _timed(s, self)


def _timed(solver, owner):
    inner = solver.solve

    def solve(*args):
        t0 = time.perf_counter()
        out = inner(*args)
        owner.times.append(time.perf_counter() - t0)
        owner.iters.append(solver.last_iter)
        return out
    return solve


def run(kw: dict, seeds: list[int], W: int, K: int):
    """(RH per road, records, wall s, median solve ms, median iterations) of one (W, K)."""
    pol = _Timed(window=W, resolve_every=K)
    pol.times, pol.iters = [], []
    t0 = time.perf_counter()
    recs = evaluate_policy(pol, seeds, kw)
    wall = time.perf_counter() - t0
    rh = np.array([r["road_holding_improvement_pct"] for r in recs])
    return rh, recs, wall, 1e3 * float(np.median(pol.times)), float(np.median(pol.iters))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=1000)
    p.add_argument("--duration-s", type=float, default=20.0)
    p.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS))
    p.add_argument("--rows", nargs="+", default=["25,10", "50,5", "50,20", "100,5", "100,10", "200,10"],
                   help="W,K pairs")
    a = p.parse_args(argv)
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    print(f"seeds {seeds[0]}..{seeds[-1]} x {a.duration_s:g} s; chosen W = {WINDOW}, K = {RESOLVE_EVERY}")
    print("| condition | window W (steps) | re-solve every K | RH % | minus chosen (paired) | comfort % | saturation | "
          "solve ms (median) | OSQP iters (median) | wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for cond in a.conditions:
        kw = {"duration_s": a.duration_s, **CONDITIONS[cond]}
        ref = None
        for row in [f"{WINDOW},{RESOLVE_EVERY}", *a.rows]:
            W, K = (int(v) for v in row.split(","))
            if ref is not None and (W, K) == (WINDOW, RESOLVE_EVERY):
                continue
            rh, recs, wall, ms, it = run(kw, seeds, W, K)
            ref = rh if ref is None else ref
            d = rh - ref
            print(f"| {cond} | {W} | {K} | {rh.mean():+.2f} ± {t_halfwidth(rh):.2f} | {d.mean():+.3f} ± "
                  f"{t_halfwidth(d):.3f} | {np.mean([r['comfort_improvement_pct'] for r in recs]):+.2f} | "
                  f"{np.mean([r['alpha_saturation_fraction'] for r in recs]):.3f} | {ms:.3f} | {it:.0f} | {wall:.1f} |",
                  flush=True)


if __name__ == "__main__":
    main()
