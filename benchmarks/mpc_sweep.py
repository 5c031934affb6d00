"""The sweep that chose the ``mpc`` baseline's horizon, effort weight and OSQP tolerances (prints the numbers).

At the nominal condition (200 km/h, IRI 3.5 m/km, S = 0.1 m^2, 200 Hz) on road seeds
``--first-seed ..`` (``--seeds`` roads of ``--duration-s`` s), every row is evaluated by the one
evaluator on the same roads as ``lqg``; "vs lqg" is the paired difference of the road-holding
improvement (mean [95 % Student-t half-width over roads]).  Solve time: wall time of one OSQP
solve (update + warm start + solve) per car and step, median and 99th percentile, in us.

    python benchmarks/mpc_sweep.py                       # rho x horizon at eps 1e-4, then eps at the best
    python benchmarks/mpc_sweep.py --rho 0.01 --horizon 40 --eps 1e-3 1e-4 1e-5
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from aero_env.evaluation import evaluate_policy
from aero_env.stats import t_halfwidth
from baselines.mpc import MPCPolicy
from baselines.policies import make_policy


def _rh(records) -> np.ndarray:
    return np.array([r["road_holding_improvement_pct"] for r in records])


def run_row(kw, seeds, lqg_rh, horizon, rho, eps) -> dict:
    pol = MPCPolicy(horizon=horizon, effort_weight=rho, eps_abs=eps, eps_rel=eps, timing=True)
    t0 = time.perf_counter()
    recs = evaluate_policy(pol, seeds, kw)
    wall = time.perf_counter() - t0
    rh = _rh(recs)
    diff = rh - lqg_rh
    ts = np.array(pol.solve_times) * 1e6
    return {"horizon": horizon, "rho": rho, "eps": eps, "rh": rh.mean(), "rh_ci": t_halfwidth(rh),
            "comfort": np.mean([r["comfort_improvement_pct"] for r in recs]),
            "sat": np.mean([r["alpha_saturation_fraction"] for r in recs]),
            "diff": diff.mean(), "diff_ci": t_halfwidth(diff), "med_us": np.median(ts),
            "p99_us": np.percentile(ts, 99), "iters": np.median(pol.iterations), "wall": wall}


def print_row(r: dict) -> None:
    print(f"| {r['horizon']} | {r['rho']:g} | {r['eps']:g} | {r['rh']:+.2f} ± {r['rh_ci']:.2f} | "
          f"{r['diff']:+.3f} ± {r['diff_ci']:.3f} | {r['comfort']:+.2f} | {r['sat']:.3f} | {r['iters']:.0f} | "
          f"{r['med_us']:.0f} | {r['p99_us']:.0f} | {r['wall']:.1f} |", flush=True)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=1000)
    p.add_argument("--duration-s", type=float, default=20.0)
    p.add_argument("--rho", type=float, nargs="+", default=[0.003, 0.01, 0.02])
    p.add_argument("--horizon", type=int, nargs="+", default=[10, 20, 40, 80])
    p.add_argument("--eps", type=float, nargs="+", default=[1e-4])
    p.add_argument("--eps-sweep", type=float, nargs="*", default=[1e-2, 1e-3, 1e-5],
                   help="tolerances tried at the best (horizon, rho) after the grid")
    a = p.parse_args(argv)
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    kw = {"duration_s": a.duration_s}
    lqg_rh = _rh(evaluate_policy(make_policy("lqg"), seeds, kw))
    print(f"nominal, seeds {seeds[0]}..{seeds[-1]} x {a.duration_s:g} s; lqg RH {lqg_rh.mean():+.2f} ± "
          f"{t_halfwidth(lqg_rh):.2f} %")
    print("| horizon | rho | eps | RH % | vs lqg (paired) | comfort % | saturation | OSQP iters (median) | "
          "solve us median | p99 | wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    rows = []
    for rho in a.rho:
        for h in a.horizon:
            for eps in a.eps:
                rows.append(run_row(kw, seeds, lqg_rh, h, rho, eps))
                print_row(rows[-1])
    best = max(rows, key=lambda r: r["rh"])
    for eps in a.eps_sweep:
        print_row(run_row(kw, seeds, lqg_rh, best["horizon"], best["rho"], eps))
    print(f"best RH: horizon {best['horizon']}, rho {best['rho']:g}")


if __name__ == "__main__":
    main()
