"""``mpc`` on the full car: ``mpc-fullcar`` against ``lqg`` (``lqg-fullcar``), its sweep and compute (prints numbers).

On ``AeroFullCar-v0`` the name ``mpc`` is the MPC designed on the full car (``mpc-fullcar``,
:mod:`baselines.mpc_full_car`), as ``lqg`` there is ``lqg-fullcar``; the quarter car's mpc at every
corner is ``mpc-per-corner`` (as ``lqg-per-corner``).  Every comparison is paired on the same roads
(``--seeds`` roads from ``--first-seed`` x ``--duration-s`` s): the front-left corner's road-holding
improvement (the paper's Tables II-IV) and the corner mean, "minus lqg" the paired difference,
mean ± 95 % Student-t half-width over roads.  Solve time: the wall time of one car's OSQP solve
(update + warm start + solve) per control step, median and 99th percentile, against the control
period (5 ms at 200 Hz).

    python benchmarks/mpc_full_car.py --sweep                   # horizon x rho (x eps) at nominal, dev roads
    python benchmarks/mpc_full_car.py --conditions all --seeds 20 --first-seed 1000000 --duration-s 60
    python benchmarks/mpc_full_car.py --conditions all --seeds 20 --first-seed 1000000 --duration-s 60 --rti 0
    python benchmarks/mpc_full_car.py --per-corner              # also mpc-per-corner and lqg-per-corner
    python benchmarks/mpc_full_car.py --timing --seeds 3        # solve times one car at a time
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


def _fmt(x: np.ndarray, digits: int = 2) -> str:
    return f"{x.mean():+.{digits}f} ± {t_halfwidth(x):.{digits}f}"


def run(policy, seeds, kw) -> dict:
    """One evaluation: FL and corner-mean RH per road (%), FL comfort (%), wall time [s],
    and the solve times [us] / OSQP iterations when the policy records them."""
    t0 = time.perf_counter()
    recs = add_corner_means(evaluate_policy(policy, seeds, kw))
    wall = time.perf_counter() - t0
    ts = np.array(getattr(policy, "solve_times", None) or [np.nan]) * 1e6
    iters = getattr(policy, "iterations", None) or [np.nan]
    lin = np.array(getattr(policy, "linearise_times", None) or [np.nan]) * 1e6
    return {"fl": np.array([r["fl_road_holding_improvement_pct"] for r in recs]),
            "cm": np.array([r["corner_mean_road_holding_improvement_pct"] for r in recs]),
            "comfort": np.mean([r["fl_comfort_improvement_pct"] for r in recs]),
            "wall": wall, "med_us": np.median(ts), "p99_us": np.percentile(ts, 99), "iters": np.median(iters),
            "lin_med_us": np.median(lin), "lin_p99_us": np.percentile(lin, 99)}


def sweep(a, seeds) -> None:
    """Horizon x effort weight (x tolerances) of mpc-fullcar at nominal, paired against lqg."""
    from baselines.mpc_full_car import FullCarMPCPolicy

    kw = {"duration_s": a.duration_s}
    ref = run(registry.make_policy("lqg-fullcar"), seeds, kw)
    print(f"nominal, seeds {seeds[0]}..{seeds[-1]} x {a.duration_s:g} s; lqg FL {_fmt(ref['fl'])} %, corner mean "
          f"{_fmt(ref['cm'])} %")
    print("| rti | horizon | rho | eps | FL RH % | minus lqg, FL (paired) | corner mean RH % | minus lqg, corner mean "
          "(paired) | FL comfort % | OSQP iters (median) | solve us median | p99 | wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for rti in a.rti:
        for eps in a.eps:
            for rho in a.rho:
                for h in a.horizon:
                    pol = FullCarMPCPolicy(horizon=h, effort_weight=rho, eps_abs=eps, eps_rel=eps, rti=bool(rti),
                                           timing=True)
                    sweep_row(run(pol, seeds, kw), ref, rti, h, rho, eps)


def sweep_row(r: dict, ref: dict, rti: int, h: int, rho: float, eps: float) -> None:
    """One printed row of :func:`sweep`."""
    print(f"| {rti} | {h} | {rho:g} | {eps:g} | {_fmt(r['fl'])} | {_fmt(r['fl'] - ref['fl'], 3)} | "
          f"{_fmt(r['cm'])} | {_fmt(r['cm'] - ref['cm'], 3)} | {r['comfort']:+.2f} | {r['iters']:.0f} | "
          f"{r['med_us']:.0f} | {r['p99_us']:.0f} | {r['wall']:.1f} |", flush=True)


def conditions(a, seeds) -> None:
    """Per grid condition: lqg (lqg-fullcar), mpc (mpc-fullcar) and with ``--per-corner`` the per-corner
    policies, each paired against lqg; mpc's solve times."""
    from baselines.mpc_full_car import RTI, FullCarMPCPolicy

    rti = bool(a.rti[0]) if len(a.rti) == 1 else RTI  # one --rti value: that MPC; else the default
    conds = grid_conditions()
    names = ["lqg", "mpc"] + (["lqg-per-corner", "mpc-per-corner"] if a.per_corner else [])
    print(f"AeroFullCar-v0, seeds {seeds[0]}..{seeds[-1]} x {a.duration_s:g} s")
    print("| condition | policy | FL RH % | corner mean RH % | FL comfort % | minus lqg, FL (paired) | "
          "minus lqg, corner mean (paired) | solve us median | p99 | linearisation us per car, median | p99 | "
          "wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for cond in (list(conds) if a.conditions == ["all"] else a.conditions):
        kw = {"duration_s": a.duration_s, **conds[cond]}
        ref = None
        for name in names:
            pol = (FullCarMPCPolicy(rti=rti, timing=True) if name == "mpc"
                   else registry.for_env(registry.make_policy(name), FULL_CAR_ENV_ID, name))
            r = run(pol, seeds, kw)
            ref = ref or r
            timing = (f"{r['med_us']:.0f} | {r['p99_us']:.0f} | {r['lin_med_us']:.0f} | {r['lin_p99_us']:.0f}"
                      if name == "mpc" else "- | - | - | -")
            print(f"| {cond} | {name} ({pol.name}) | {_fmt(r['fl'])} | {_fmt(r['cm'])} | {r['comfort']:+.2f} | "
                  f"{_fmt(r['fl'] - ref['fl'], 3)} | {_fmt(r['cm'] - ref['cm'], 3)} | {timing} | {r['wall']:.1f} |",
                  flush=True)


def timing(a, seeds) -> None:
    """mpc-fullcar's compute, one car at a time (as on a car: no batch to share the linearisation over)."""
    from baselines.mpc_full_car import FullCarMPCPolicy

    pol = FullCarMPCPolicy(timing=True)
    for seed in seeds:
        evaluate_policy(pol, [seed], {"duration_s": a.duration_s})
    ts, lin = np.array(pol.solve_times) * 1e3, np.array(pol.linearise_times) * 1e3
    tot = ts + lin
    period_ms = 1e3 / pol.control_hz
    print(f"mpc-fullcar (horizon {pol.horizon}, rti {pol.rti}, eps {pol.eps_abs:g}), one car, {len(seeds)} roads x "
          f"{a.duration_s:g} s, {ts.size} steps, ms: solve (Hessian update + warm start + solve) median "
          f"{np.median(ts):.3f}, p99 {np.percentile(ts, 99):.3f}, max {ts.max():.3f}; linearisation median "
          f"{np.median(lin):.3f}, p99 {np.percentile(lin, 99):.3f}; both median {np.median(tot):.3f}, p99 "
          f"{np.percentile(tot, 99):.3f}, max {tot.max():.3f} against the {period_ms:g} ms control period; OSQP "
          f"iterations median {np.median(pol.iterations):.0f}, p99 {np.percentile(pol.iterations, 99):.0f}")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=1000)
    p.add_argument("--duration-s", type=float, default=20.0)
    p.add_argument("--conditions", nargs="+", default=["nominal"],
                   help="suite v3's full-car condition ids, or 'all'")
    p.add_argument("--per-corner", action="store_true", help="also lqg-per-corner and mpc-per-corner")
    p.add_argument("--sweep", action="store_true", help="the horizon x rho x eps sweep at nominal instead")
    p.add_argument("--timing", action="store_true", help="mpc-fullcar's solve times one car at a time instead")
    p.add_argument("--horizon", type=int, nargs="+", default=[5, 10, 20, 40])
    p.add_argument("--rho", type=float, nargs="+", default=[0.01, 0.02, 0.04])
    p.add_argument("--eps", type=float, nargs="+", default=[1e-4])
    p.add_argument("--rti", type=int, nargs="+", choices=[0, 1], default=[0, 1],
                   help="0: the linear-lift MPC, 1: the lift curve by real-time iteration (baselines.rti_full_car); "
                   "per condition a single value chooses the mpc row's (default: mpc-fullcar's own)")
    a = p.parse_args(argv)
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    if a.sweep:
        sweep(a, seeds)
    elif a.timing:
        timing(a, seeds)
    else:
        unknown = set(a.conditions) - set(grid_conditions()) - {"all"}
        if unknown:
            p.error(f"unknown conditions {sorted(unknown)}; suite v3's are {sorted(grid_conditions())}")
        conditions(a, seeds)


if __name__ == "__main__":
    main()
