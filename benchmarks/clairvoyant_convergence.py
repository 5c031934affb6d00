"""The clairvoyant ceiling's convergence in its window and re-solve interval (prints the numbers).

At each grid condition of ``--conditions`` (suite v3's conditions of ``--vehicle``, default all
seven) on road seeds ``--first-seed ..`` (``--seeds`` roads x ``--duration-s`` s), each (window W,
re-solve every K) row is the clairvoyant's road-holding improvement (mean [95 % Student-t
half-width over roads]; on the full car the mean of its four corners) and its paired difference
to the chosen (W, K) of :mod:`baselines.clairvoyant` (:mod:`baselines.clairvoyant_full_car`):
converged when longer windows and shorter intervals change it by less than its interval.
"solve ms" is the median wall time of one OSQP solve (one car), "iters" the median OSQP iterations.

    python benchmarks/clairvoyant_convergence.py
    python benchmarks/clairvoyant_convergence.py --conditions nominal --rows 25,5 50,5 100,5 200,5
    python benchmarks/clairvoyant_convergence.py --vehicle full_car --conditions nominal v250
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from aero_env.evaluation import add_corner_means, evaluate_policy
from aero_env.stats import t_halfwidth
from baselines import clairvoyant, clairvoyant_full_car

ENV_IDS = {"quarter_car": "AeroQuarterCar-v0", "full_car": "AeroFullCar-v0"}


def grid_conditions(vehicle: str = "quarter_car") -> dict[str, dict[str, float]]:
    """Suite v3's conditions of ``vehicle`` (aero_bench/suites/suite_v3.yml): id -> environment keywords."""
    from aero_bench.leaderboard.suite import load_suite

    view = next(v for v, _ in load_suite("v3").views() if v.env_id == ENV_IDS[vehicle])
    return {c.id: c.as_dict() for c in view.conditions}


CONDITIONS = grid_conditions()


class _TimedSolves:
    """Mixin: the clairvoyant with the OSQP iterations and wall time of every solve recorded."""

    def receive_road(self, preview) -> None:
        super().receive_road(preview)
        for s in self._solvers:
            s.solve = _timed(s, self)


class _Timed(_TimedSolves, clairvoyant.ClairvoyantPolicy):
    pass


class _TimedFullCar(_TimedSolves, clairvoyant_full_car.FullCarClairvoyantPolicy):
    pass


#: vehicle -> (timed policy class, its module's chosen (W, K), the road-holding key of a record)
VEHICLES = {"quarter_car": (_Timed, (clairvoyant.WINDOW, clairvoyant.RESOLVE_EVERY), "road_holding_improvement_pct"),
            "full_car": (_TimedFullCar, (clairvoyant_full_car.WINDOW, clairvoyant_full_car.RESOLVE_EVERY),
                         "corner_mean_road_holding_improvement_pct")}


def _timed(solver, owner):
    inner = solver.solve

    def solve(*args):
        t0 = time.perf_counter()
        out = inner(*args)
        owner.times.append(time.perf_counter() - t0)
        owner.iters.append(solver.last_iter)
        return out
    return solve


def run(kw: dict, seeds: list[int], W: int, K: int, vehicle: str = "quarter_car"):
    """(RH per road, records, wall s, median solve ms, median iterations) of one (W, K)."""
    cls, _, key = VEHICLES[vehicle]
    pol = cls(window=W, resolve_every=K)
    pol.times, pol.iters = [], []
    t0 = time.perf_counter()
    recs = add_corner_means(evaluate_policy(pol, seeds, kw))
    wall = time.perf_counter() - t0
    rh = np.array([r[key] for r in recs])
    return rh, recs, wall, 1e3 * float(np.median(pol.times)), float(np.median(pol.iters))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=1000)
    p.add_argument("--duration-s", type=float, default=20.0)
    p.add_argument("--vehicle", default="quarter_car", choices=list(VEHICLES))
    p.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS))
    p.add_argument("--rows", nargs="+", default=["25,10", "50,5", "50,20", "100,5", "100,10", "200,10"],
                   help="W,K pairs")
    a = p.parse_args(argv)
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    WINDOW, RESOLVE_EVERY = VEHICLES[a.vehicle][1]
    conditions = grid_conditions(a.vehicle)
    print(f"{a.vehicle}: seeds {seeds[0]}..{seeds[-1]} x {a.duration_s:g} s; chosen W = {WINDOW}, K = {RESOLVE_EVERY}")
    print("| condition | window W (steps) | re-solve every K | RH % | minus chosen (paired) | comfort % | saturation | "
          "solve ms (median) | OSQP iters (median) | wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for cond in a.conditions:
        kw = {"duration_s": a.duration_s, **conditions[cond]}
        ref = None
        for row in [f"{WINDOW},{RESOLVE_EVERY}", *a.rows]:
            W, K = (int(v) for v in row.split(","))
            if ref is not None and (W, K) == (WINDOW, RESOLVE_EVERY):
                continue
            rh, recs, wall, ms, it = run(kw, seeds, W, K, a.vehicle)
            ref = rh if ref is None else ref
            d = rh - ref
            print(f"| {cond} | {W} | {K} | {rh.mean():+.2f} ± {t_halfwidth(rh):.2f} | {d.mean():+.3f} ± "
                  f"{t_halfwidth(d):.3f} | {np.mean([r['comfort_improvement_pct'] for r in recs]):+.2f} | "
                  f"{np.mean([r['alpha_saturation_fraction'] for r in recs]):.3f} | {ms:.3f} | {it:.0f} | {wall:.1f} |",
                  flush=True)


if __name__ == "__main__":
    main()
