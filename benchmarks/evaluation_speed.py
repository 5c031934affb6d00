"""Wall time of evaluating every registered baseline over the paper's grid.

Usage: python benchmarks/evaluation_speed.py [--seeds 5] [--duration 60] [--mode both|per-condition|batched]

The grid: the 7 distinct conditions of Tables V-VII (speed 150 / 200 / 250 km/h at IRI 3.5 and
S = 0.1 m^2; IRI 2 and 5 at 200 km/h; S = 0.05 and 0.15 m^2 at 200 km/h), ``--seeds`` road seeds
each, ``--duration`` s per episode, every policy of ``baselines.policies.POLICIES`` (whatever it
holds when this runs), each built with ``policy_kwargs_for(name, control_hz)``.

``per-condition``: ``aero_env.evaluation.evaluate_policy`` once per condition (one vector env
of ``--seeds`` cars each).  ``batched``: all conditions of the grid in one vector env
(``conditions=``, per-car models: 7 x seeds cars), the same loop as ``evaluate_policy``; the
records are checked against the per-condition ones.  Policies on another environment (the
semi-active damper references, ``env_id``) are always evaluated per condition.

For each policy the time spent in its ``predict`` is measured too, to say when the controller
rather than the simulation is the bottleneck.  ``--jobs 2`` then runs the grid once more, spread
over 2 processes (airfoil policies batched, one task each; damper policies one task per
condition), and prints that wall time: the evaluation as a leaderboard run would do it.

The ``random`` policy draws its actions from one generator for the whole batch, so its batched
records differ from the per-condition ones (other actions); every other policy agrees.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from aero_env import ENV_ID, kernels  # noqa: E402
from aero_env.config import make_config  # noqa: E402
from aero_env.evaluation import evaluate_policy, run_episodes  # noqa: E402
from aero_env.policy import Policy, PolicyWrapper  # noqa: E402
from aero_env.vector_env import AeroQuarterCarVectorEnv  # noqa: E402

GRID = (
    {"speed_kmh": 150.0, "iri": 3.5, "airfoil_area": 0.1},
    {"speed_kmh": 200.0, "iri": 3.5, "airfoil_area": 0.1},
    {"speed_kmh": 250.0, "iri": 3.5, "airfoil_area": 0.1},
    {"speed_kmh": 200.0, "iri": 2.0, "airfoil_area": 0.1},
    {"speed_kmh": 200.0, "iri": 5.0, "airfoil_area": 0.1},
    {"speed_kmh": 200.0, "iri": 3.5, "airfoil_area": 0.05},
    {"speed_kmh": 200.0, "iri": 3.5, "airfoil_area": 0.15},
)


class TimedPolicy(PolicyWrapper):
    """Wraps a policy (same interface, delegated) and accumulates the wall time of its ``predict``."""

    def __init__(self, policy: Policy) -> None:
        super().__init__(policy)
        self.seconds = 0.0
        self.calls = 0

    def predict(self, *args, **kwargs):
        t0 = time.perf_counter()
        out = self.policy.predict(*args, **kwargs)
        self.seconds += time.perf_counter() - t0
        self.calls += 1
        return out


def build(name: str, control_hz: float):
    from baselines.policies import make_policy, policy_kwargs_for

    return make_policy(name, **policy_kwargs_for(name, control_hz))


def per_condition(name: str, seeds: list[int], duration: float) -> tuple[list[dict], TimedPolicy]:
    records = []
    timed = TimedPolicy(build(name, make_config().task.control_hz))
    for cond in GRID:
        records += evaluate_policy(timed, seeds, {**cond, "duration_s": duration}, policy_name=name)
    return records, timed


def batched(name: str, seeds: list[int], duration: float) -> tuple[list[dict], TimedPolicy]:
    """The grid in one vector env; records as evaluate_policy makes them."""
    policy = TimedPolicy(build(name, make_config().task.control_hz))
    config = make_config(duration_s=duration, observation=policy.observation_set)
    policy.check_config(config)
    conds = [c for c in GRID for _ in seeds]
    all_seeds = [s for _ in GRID for s in seeds]
    env = AeroQuarterCarVectorEnv(len(conds), config=config, conditions=conds, metrics="welch")
    metrics, total, steps = run_episodes(policy, env, all_seeds)
    records = []
    for i, seed in enumerate(all_seeds):
        rec = {"policy": name, "seed": seed}
        rec.update({k: float(v[i]) for k, v in metrics.items()})
        rec["mean_reward"] = float(total[i] / steps)
        records.append(rec)
    env.close()
    return records, policy


def _task(task: tuple) -> tuple[str, int]:
    """One unit of the parallel run: (name, condition index or -1 for the batched grid)."""
    name, ci, seeds, duration = task
    if ci < 0:
        return name, len(batched(name, seeds, duration)[0])
    timed = TimedPolicy(build(name, make_config().task.control_hz))
    return name, len(evaluate_policy(timed, seeds, {**GRID[ci], "duration_s": duration}, policy_name=name))


def parallel_run(names: list[str], seeds: list[int], duration: float, jobs: int) -> float:
    from baselines.policies import POLICIES

    tasks = []
    for name in names:
        if POLICIES[name].env_id == ENV_ID:
            tasks.append((name, -1, seeds, duration))
        else:
            tasks += [(name, ci, seeds, duration) for ci in range(len(GRID))]
    tasks.sort(key=lambda t: t[1] < 0)  # the long per-condition tasks first
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(jobs, initializer=kernels.warm_up) as pool:
        n_records = sum(n for _, n in pool.imap_unordered(_task, tasks))
    dt = time.perf_counter() - t0
    assert n_records == len(names) * len(GRID) * len(seeds), n_records
    return dt


def compare(a: list[dict], b: list[dict]) -> float:
    """Largest relative difference over the numeric entries the two record lists share."""
    worst = 0.0
    key = lambda r: (r["speed_kmh"], r["iri"], r["airfoil_area"], r["seed"])  # noqa: E731
    ib = {key(r): r for r in b}
    for r in a:
        s = ib[key(r)]
        for k, v in r.items():
            if isinstance(v, float) and isinstance(s.get(k), float) and np.isfinite(v):
                worst = max(worst, abs(v - s[k]) / max(abs(v), 1e-12))
    return worst


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--duration", type=float, default=60.0)
    p.add_argument("--mode", choices=["both", "per-condition", "batched"], default="both")
    p.add_argument("--policies", nargs="*", help="subset of POLICIES (default: all)")
    p.add_argument("--jobs", type=int, default=2, help="processes of the parallel run (0: skip it)")
    args = p.parse_args(argv)
    from baselines.policies import POLICIES

    kernels.warm_up()
    names = args.policies or list(POLICIES)
    seeds = list(range(args.seeds))
    print(f"grid: {len(GRID)} conditions x {len(seeds)} seeds x {args.duration:g} s; policies: {', '.join(names)}")
    print("| policy | env | per-condition wall [s] | of which predict [s] | batched wall [s] | of which predict [s] | "
          "max rel. diff |")
    print("|---|---|---|---|---|---|---|")
    totals = {"per-condition": 0.0, "batched": 0.0}
    t_all = time.perf_counter()
    for name in names:
        env_id = POLICIES[name].env_id
        row = [name, env_id]
        recs = {}
        for mode in ("per-condition", "batched"):
            if args.mode not in ("both", mode):
                row += ["-", "-"]
                continue
            fn = batched if (mode == "batched" and env_id == ENV_ID) else per_condition
            t0 = time.perf_counter()
            recs[mode], timed = fn(name, seeds, args.duration)
            dt = time.perf_counter() - t0
            totals[mode] += dt
            row += [f"{dt:.2f}", f"{timed.seconds:.2f}"]
        diff = compare(recs["per-condition"], recs["batched"]) if len(recs) == 2 else float("nan")
        row.append(f"{diff:.1e}")
        print("| " + " | ".join(row) + " |", flush=True)
    print(f"total: per-condition {totals['per-condition']:.1f} s, batched {totals['batched']:.1f} s "
          f"(wall of this script {time.perf_counter() - t_all:.1f} s)")
    if args.jobs > 0:
        dt = parallel_run(names, seeds, args.duration, args.jobs)
        print(f"parallel run ({args.jobs} processes, airfoil policies batched, damper policies per condition): "
              f"{dt:.1f} s wall, including process start-up")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
