"""``mpc`` against ``lqg`` at every quarter-car grid condition of suite v3 (prints the numbers).

On suite v3's held-out roads (``--seeds`` roads from ``--first-seed`` x ``--duration-s`` s; the
suite's 20 x 60 s by default) at each of its seven quarter-car conditions: the road-holding
improvement of ``lqg`` and of ``mpc`` (mean [95 % Student-t half-width over roads]), their paired
difference, mpc's comfort and command-saturation fraction, and its solve time per car and step
(median, 99th percentile; with rti the Hessian's update included) against the 5 ms control period.

    python benchmarks/mpc_conditions.py
    python benchmarks/mpc_conditions.py --seeds 5 --duration-s 20 --conditions nominal --rti 0
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from aero_env.evaluation import evaluate_policy
from aero_env.stats import t_halfwidth
from baselines.mpc import MPCPolicy
from baselines.policies import make_policy


def grid_conditions() -> dict[str, dict[str, float]]:
    """Suite v3's quarter-car conditions (aero_bench/suites/suite_v3.yml): id -> environment keywords."""
    from aero_bench.leaderboard.suite import load_suite

    vehicle = next(v for v, _ in load_suite("v3").views() if v.env_id == "AeroQuarterCar-v0")
    return {c.id: c.as_dict() for c in vehicle.conditions}


CONDITIONS = grid_conditions()


def _rh(records) -> np.ndarray:
    return np.array([r["road_holding_improvement_pct"] for r in records])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--first-seed", type=int, default=1000000)
    p.add_argument("--duration-s", type=float, default=60.0)
    p.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS))
    p.add_argument("--rti", type=int, choices=[0, 1], default=None, help="override mpc's default (baselines.mpc.RTI)")
    p.add_argument("--scheduled", type=int, choices=[0, 1], default=None,
                   help="override mpc's default (baselines.mpc.SCHEDULED); also prints lqg designed for the condition")
    a = p.parse_args(argv)
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    extra = {k: bool(v) for k, v in (("rti", a.rti), ("scheduled", a.scheduled)) if v is not None}
    probe = MPCPolicy(**extra)
    print(f"seeds {seeds[0]}..{seeds[-1]} x {a.duration_s:g} s; mpc horizon {probe.horizon}, "
          f"rho {probe.effort_weight:g}, rti {probe.rti}, scheduled {probe.scheduled}")
    print("| condition | lqg RH % | mpc RH % | mpc - lqg (paired) | mpc comfort % | mpc saturation | "
          "solve us median | p99 | mpc wall s | lqg for the condition RH % | mpc - it (paired) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for cond in a.conditions:
        kw = {"duration_s": a.duration_s, **CONDITIONS[cond]}
        lqg = _rh(evaluate_policy(make_policy("lqg"), seeds, kw))
        pol = MPCPolicy(timing=True, **extra)
        t0 = time.perf_counter()
        recs = evaluate_policy(pol, seeds, kw)
        wall = time.perf_counter() - t0
        rh, ts = _rh(recs), np.array(pol.solve_times) * 1e6
        d = rh - lqg
        own = ("", "")
        if probe.scheduled:  # lqg designed for the same speed and area (the nominal roughness), paired
            c = CONDITIONS[cond]
            lo = _rh(evaluate_policy(make_policy("lqg", speed_kmh=c["speed_kmh"], airfoil_area=c["airfoil_area"]),
                                     seeds, kw))
            own = (f"{lo.mean():+.2f} ± {t_halfwidth(lo):.2f}", f"{(rh - lo).mean():+.3f} ± {t_halfwidth(rh - lo):.3f}")
        print(f"| {cond} | {lqg.mean():+.2f} ± {t_halfwidth(lqg):.2f} | {rh.mean():+.2f} ± {t_halfwidth(rh):.2f} | "
              f"{d.mean():+.3f} ± {t_halfwidth(d):.3f} | "
              f"{np.mean([r['comfort_improvement_pct'] for r in recs]):+.2f} | "
              f"{np.mean([r['alpha_saturation_fraction'] for r in recs]):.3f} | {np.median(ts):.0f} | "
              f"{np.percentile(ts, 99):.0f} | {wall:.1f} | {own[0]} | {own[1]} |", flush=True)


if __name__ == "__main__":
    main()
