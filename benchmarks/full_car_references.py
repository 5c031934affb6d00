"""The full car's references on suite v3's roads (issue 13; prints the tables of ``docs/references.md``).

``clairvoyant``
    ``clairvoyant-fullcar`` (``clairvoyant`` on ``AeroFullCar-v0``), timed, beside ``lqr-fullcar`` and
    ``lqg-fullcar`` at each condition: front-left road holding (the leaderboard's), the mean of the four corners,
    FL comfort, saturation, the headroom FL RH / clairvoyant FL RH, and the paired differences (with the smallest
    over the roads).
``hinf``
    The comfort-weighted H-infinity synthesis (:func:`baselines.comfort_tradeoff.family_design`, the shipped
    family) at each comfort gain of ``--gains``, at every corner (:class:`aero_env.policy.PerCorner`): FL road
    holding / FL comfort at each condition (mean ± 95 % Student-t over the roads).  Needs slycot (except 1.8 and
    1.95, the stored designs).

    python benchmarks/full_car_references.py clairvoyant
    python benchmarks/full_car_references.py hinf --gains 1.8 1.85 1.9 1.95 2.0
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from aero_env.evaluation import add_corner_means, evaluate_policy
from aero_env.stats import t_halfwidth


def suite_roads(conditions: list[str] | None = None) -> tuple[list, list[int]]:
    """(suite v3's full-car conditions, its road seeds); ``conditions`` picks ids."""
    from aero_bench.leaderboard.suite import load_suite

    suite = load_suite("v3")
    view = next(v for v, _ in suite.views() if v.env_id == "AeroFullCar-v0")
    conds = [c for c in view.conditions if not conditions or c.id in conditions]
    return conds, suite.seeds()


def ci(x) -> str:
    x = np.asarray(x, dtype=float)
    return f"{x.mean():+.2f} ± {t_halfwidth(x):.2f}"


def clairvoyant_rows(cond, seeds: list[int], duration_s: float) -> list[str]:
    """The table rows of one condition."""
    from baselines.policies import make_policy

    kw = {**cond.as_dict(), "duration_s": duration_s}
    res = {}
    for name in ("clairvoyant-fullcar", "lqr-fullcar", "lqg-fullcar"):
        t0 = time.perf_counter()
        res[name] = (add_corner_means(evaluate_policy(make_policy(name), seeds, kw)), time.perf_counter() - t0)
    ceil = np.array([r["fl_road_holding_improvement_pct"] for r in res["clairvoyant-fullcar"][0]])
    rows = []
    for name, (recs, wall) in res.items():
        fl = np.array([r["fl_road_holding_improvement_pct"] for r in recs])
        mean = ci([r["corner_mean_road_holding_improvement_pct"] for r in recs])
        comfort = ci([r["fl_comfort_improvement_pct"] for r in recs])
        rows.append(f"| {cond.id} | {name} | {ci(fl)} | {mean} | {comfort} | "
                    f"{np.mean([r['alpha_saturation_fraction'] for r in recs]):.3f} | {fl.mean() / ceil.mean():.3f} | "
                    f"{wall:.1f} |")
        if name != "clairvoyant-fullcar":
            d = ceil - fl
            rows.append(f"|  | clairvoyant minus {name}, FL paired | {ci(d)} (smallest road {d.min():+.2f}) "
                        "| | | | | |")
    return rows


def hinf_row(gain: float, conds, seeds: list[int], duration_s: float) -> str:
    """One comfort gain's row: FL road holding / FL comfort at every condition."""
    from aero_env.policy import PerCorner
    from baselines import comfort_tradeoff as ct
    from baselines import hinf

    stored = {hinf.COMFORT_GAIN: "hinf-comfort", hinf.COMFORT_GAIN_FULL_CAR: "hinf-comfort-fullcar"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        K = (hinf.load_controller(stored[gain]) if gain in stored
             else hinf.synthesize(ct.family_design(ct.SHIPPED_FAMILY, gain)))
    cells = []
    for c in conds:
        recs = evaluate_policy(PerCorner(hinf.HinfComfortPolicy(controller=K)), seeds,
                               {**c.as_dict(), "duration_s": duration_s})
        rh = [r["fl_road_holding_improvement_pct"] for r in recs]
        cf = np.array([r["fl_comfort_improvement_pct"] for r in recs])
        cells.append(f"{ci(rh)} / {cf.mean():+.3f} ± {t_halfwidth(cf):.3f}")
    return f"| {gain:g} | " + " | ".join(cells) + " |"


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("what", choices=("clairvoyant", "hinf"))
    p.add_argument("--conditions", nargs="+", help="condition ids (default: all seven)")
    p.add_argument("--duration-s", type=float, default=60.0)
    p.add_argument("--gains", nargs="+", type=float, default=[1.8, 1.85, 1.9, 1.95, 2.0, 2.2, 2.5])
    a = p.parse_args(argv)
    conds, seeds = suite_roads(a.conditions)
    print(f"suite v3 full car: roads {seeds[0]}..{seeds[-1]} x {a.duration_s:g} s")
    if a.what == "clairvoyant":
        print("| condition | policy | FL RH % | corner mean RH % | FL comfort % | saturation "
              "| FL RH / clairvoyant FL RH | wall s |")
        print("|---|---|---|---|---|---|---|---|")
        for c in conds:
            print("\n".join(clairvoyant_rows(c, seeds, a.duration_s)), flush=True)
        return
    print("| comfort gain | " + " | ".join(c.id for c in conds) + " |")
    print("|---|" + "---|" * len(conds))
    for g in a.gains:
        print(hinf_row(g, conds, seeds, a.duration_s), flush=True)


if __name__ == "__main__":
    main()
