"""What the wheelbase preview adds to the full car's LQG (docs/baselines.md, "Wheelbase preview").

Usage: python benchmarks/preview_information.py [--seeds 10] [--duration-s 60] [--noisy]

Prints, at the nominal condition:

1. the Kalman filter's one-step prediction error variance of each corner's road-holding signal,
   ``lqg`` (four tyre deflections) against ``lqg-preview`` (the same plus the front tyre deflections
   one wheelbase later), for the filter's measurement noise 1e-2 and 1e-1 of each sensor's RMS;
2. the road holding of ``lqg``, ``lqg-preview`` and the full-information bound ``lqr-fullcar``
   (``lqg``'s state feedback on the simulator's true design states, ``observation="full_state"``:
   the road, both tracks' delay chains, i.e. the rear road of the next wheelbase, known exactly),
   per corner, on road seeds 1000.. (paired differences against ``lqg``);
3. with ``--noisy``: the same comparison with sensor noise 0.1 (in units of each entry's scale) and
   the filters designed for it (``meas_noise_rel`` = 0.1).
"""

from __future__ import annotations

import argparse

import numpy as np

from aero_env.evaluation import add_corner_means, evaluate_policy
from aero_env.stats import t_halfwidth
from baselines import lqg_full_car as lfc
from baselines import lqg_preview as lqp

CORNERS = ("fl", "fr", "rl", "rr")


def kalman_table() -> None:
    key = lfc.condition_key(lfc._nominal_config())
    print("One-step prediction error variance of each corner's road-holding signal (sigma = 1 m road), "
          "nominal condition:")
    print("| meas_noise_rel | filter | FL | FR | RL | RR |\n|---|---|---|---|---|---|")
    for rel in (1e-2, 1e-1):
        g = lqp.preview_design(key, meas_noise_rel=rel)
        n, C = g["am"]["n"], g["am"]["dm"]["C_rh"]
        for label, P in (("lqg (4 tyre deflections)", lfc.design(key, meas_noise_rel=rel)["P"]),
                         ("lqg-preview (+ 2 preview entries)", g["P"][:n, :n])):
            v = np.diag(C @ P @ C.T)
            print(f"| {rel:g} | {label} | " + " | ".join(f"{x:.5f}" for x in v) + " |")


def evaluate(policies, seeds, kwargs) -> None:
    recs = {}
    for name, pol in policies:
        recs[name] = add_corner_means(evaluate_policy(pol, seeds, kwargs, policy_name=name))
    keys = [f"{c}_road_holding_improvement_pct" for c in CORNERS] + ["corner_mean_road_holding_improvement_pct"]
    print("| policy | FL RH % | FR RH % | RL RH % | RR RH % | corner mean RH % |\n|---|---|---|---|---|---|")
    for name in recs:
        cells = []
        for k in keys:
            v = np.array([r[k] for r in recs[name]])
            cells.append(f"{v.mean():+.2f} ± {t_halfwidth(v):.2f}")
        print(f"| {name} | " + " | ".join(cells) + " |")
    base = recs["lqg"]
    print("Paired differences against lqg (same roads), points:")
    for name in recs:
        if name == "lqg":
            continue
        cells = []
        for label, k in zip(("FL", "FR", "RL", "RR", "mean"), keys, strict=True):
            d = np.array([a[k] - b[k] for a, b in zip(recs[name], base, strict=True)])
            cells.append(f"{label} {d.mean():+.3f} ± {t_halfwidth(d):.3f}")
        print(f"  {name}: " + ", ".join(cells))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--duration-s", type=float, default=60.0)
    p.add_argument("--noisy", action="store_true", help="also with sensor noise 0.1 and filters designed for it")
    a = p.parse_args(argv)
    seeds = list(range(1000, 1000 + a.seeds))
    kalman_table()
    print(f"\nRoad holding, AeroFullCar-v0 nominal, road seeds {seeds[0]}..{seeds[-1]} x {a.duration_s:g} s "
          "(± = 95 % Student-t over seeds):")
    kw = {"duration_s": a.duration_s}
    evaluate([("lqg", lfc.FullCarLQGPolicy()), ("lqg-preview", lqp.FullCarPreviewLQGPolicy()),
              ("lqr-fullcar (full information)", lfc.FullStateLQRPolicy())], seeds, kw)
    if a.noisy:
        print("\nWith sensor_noise=0.1, filters designed with meas_noise_rel=0.1:")
        kw = {**kw, "sensor_noise": 0.1}
        evaluate([("lqg", lfc.FullCarLQGPolicy(meas_noise_rel=0.1)),
                  ("lqg-preview", lqp.FullCarPreviewLQGPolicy(meas_noise_rel=0.1))], seeds, kw)


if __name__ == "__main__":
    main()
