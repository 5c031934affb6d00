"""``mpc`` on the full car: the quarter car's mpc at every corner vs ``lqg-per-corner`` and ``lqg`` (prints numbers).

On ``AeroFullCar-v0`` the name ``mpc`` runs the quarter car's :class:`baselines.mpc.MPCPolicy` at every
corner on that corner's tyre deflection (:func:`aero_bench.registry.for_env`,
:class:`aero_env.policy.PerCorner`), as ``lqg-per-corner`` runs ``lqg``; ``lqg`` there is the LQG
designed on the full car (``lqg-fullcar``).  At each condition of ``--conditions`` (suite v3's grid),
``--seeds`` roads from ``--first-seed`` x ``--duration-s`` s: the front-left corner's road-holding
improvement (the paper's Tables II-IV), the corner mean, and mpc minus lqg-per-corner paired.

    python benchmarks/mpc_full_car.py
    python benchmarks/mpc_full_car.py --seeds 20 --first-seed 1000000 --duration-s 60
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from aero_bench import registry
from aero_env import FULL_CAR_ENV_ID
from aero_env.evaluation import add_corner_means, evaluate_policy
from aero_env.stats import t_halfwidth


def grid_conditions() -> dict[str, dict[str, float]]:
    """Suite v3's full-car conditions (aero_bench/suites/suite_v3.yml): id -> environment keywords."""
    from aero_bench.leaderboard.suite import load_suite

    vehicle = next(v for v, _ in load_suite("v3").views() if v.env_id == FULL_CAR_ENV_ID)
    return {c.id: c.as_dict() for c in vehicle.conditions}


def _fmt(x: np.ndarray) -> str:
    return f"{x.mean():+.2f} ± {t_halfwidth(x):.2f}"


def main(argv=None) -> None:
    conds = grid_conditions()
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=1000)
    p.add_argument("--duration-s", type=float, default=20.0)
    p.add_argument("--conditions", nargs="+", default=["nominal"], choices=list(conds))
    a = p.parse_args(argv)
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    print(f"AeroFullCar-v0, seeds {seeds[0]}..{seeds[-1]} x {a.duration_s:g} s")
    print("| condition | policy | FL RH % | corner mean RH % | FL comfort % | minus lqg-per-corner, FL (paired) | "
          "corner mean (paired) | wall s |")
    print("|---|---|---|---|---|---|---|---|")
    for cond in a.conditions:
        kw = {"duration_s": a.duration_s, **conds[cond]}
        res = {}
        for name in ("lqg-per-corner", "lqg", "mpc"):
            pol = registry.for_env(registry.make_policy(name), FULL_CAR_ENV_ID, name)
            t0 = time.perf_counter()
            recs = add_corner_means(evaluate_policy(pol, seeds, kw))
            wall = time.perf_counter() - t0
            fl = np.array([r["fl_road_holding_improvement_pct"] for r in recs])
            cm = np.array([r["corner_mean_road_holding_improvement_pct"] for r in recs])
            res[name] = (fl, cm)
            ref_fl, ref_cm = res["lqg-per-corner"]
            print(f"| {cond} | {name} | {_fmt(fl)} | {_fmt(cm)} | "
                  f"{np.mean([r['fl_comfort_improvement_pct'] for r in recs]):+.2f} | "
                  f"{(fl - ref_fl).mean():+.3f} ± {t_halfwidth(fl - ref_fl):.3f} | "
                  f"{(cm - ref_cm).mean():+.3f} ± {t_halfwidth(cm - ref_cm):.3f} | {wall:.1f} |", flush=True)


if __name__ == "__main__":
    main()
