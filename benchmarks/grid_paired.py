"""Road holding of policies at suite v3's 7 quarter-car conditions, paired on the same roads.

Usage: python benchmarks/grid_paired.py --policy A --policy B [--policy C ...] [--trust-pickle]
                                        [--first-seed 1000000] [--seeds 20] [--duration-s 60]
                                        [--conditions nominal v150 ...]

Prints one row per policy (road holding % at each condition, the mean over the six off-nominal ones) and, for
every policy after the first, the paired difference first - it over the roads (95 %, Student t), per condition
and for the off-nominal mean: what the generalist's bar (issue 14) compares.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
from scipy import stats

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from aero_bench.registry import make_policy  # noqa: E402
from aero_env.evaluation import evaluate_policy  # noqa: E402

CONDITIONS = {"nominal": {}, "v150": {"speed_kmh": 150.0}, "v250": {"speed_kmh": 250.0}, "iri2": {"iri": 2.0},
              "iri5": {"iri": 5.0}, "s005": {"airfoil_area": 0.05}, "s015": {"airfoil_area": 0.15}}
OFF = [c for c in CONDITIONS if c != "nominal"]


def half_width(d: np.ndarray) -> float:
    """95 % Student-t half-width of the mean of ``d``."""
    return float(stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d)))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--policy", action="append", required=True)
    p.add_argument("--trust-pickle", action="store_true")
    p.add_argument("--first-seed", type=int, default=1000000)
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--duration-s", type=float, default=60.0)
    p.add_argument("--conditions", nargs="+", choices=list(CONDITIONS), default=list(CONDITIONS),
                   help="a subset of the grid (default: all 7; the off-nominal mean needs all six off-nominal)")
    a = p.parse_args(argv)
    conditions = {c: CONDITIONS[c] for c in a.conditions}
    off = [c for c in OFF if c in conditions]
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    rh = {}
    for name in a.policy:
        pol = make_policy(name, trust_pickle=a.trust_pickle)
        rh[name] = {c: np.array([r["road_holding_improvement_pct"] for r in
                                 evaluate_policy(pol, seeds, {**kw, "duration_s": a.duration_s})])
                    for c, kw in conditions.items()}
        if off == OFF:
            rh[name]["off-nominal mean"] = np.mean([rh[name][c] for c in OFF], axis=0)
    cols = [*conditions] + (["off-nominal mean"] if off == OFF else [])
    print(f"road holding % (seeds {seeds[0]}..{seeds[-1]} x {a.duration_s:g} s)\n")
    print("| policy | " + " | ".join(cols) + " |\n|---|" + "---|" * len(cols))
    for name, v in rh.items():
        print(f"| {name} | " + " | ".join(f"{v[c].mean():+.2f}" for c in cols) + " |")
    first = a.policy[0]
    for other in a.policy[1:]:
        d = {c: rh[first][c] - rh[other][c] for c in cols}
        print(f"\npaired, {first} - {other}: " + ", ".join(f"{c} {d[c].mean():+.3f} ± {half_width(d[c]):.3f}"
                                                             for c in cols)
              + f"; roads better at every condition: {int(np.sum(np.all([d[c] > 0 for c in conditions], axis=0)))}"
              f" of {len(seeds)}")


if __name__ == "__main__":
    main()
