"""Wall time of ``aero-bench leaderboard --quick`` serial and with ``--ray`` (a local instance), and the
per-task cost that predicts a larger node.

Usage: python benchmarks/leaderboard_ray.py [--suite v1] [--out DIR] [--cores 32]

Both runs start from an empty cache (``DIR/serial``, ``DIR/ray``; default a temporary directory) and
must give the same records (all keys but ``computed_at``; checked).  Printed: the serial wall time,
the sharded wall time and the speed-up; the Ray start-up time (``ray.init`` of the local instance);
the tasks' own evaluation times on the workers (sum, longest, the 5 longest); the overhead (the
sharded wall time minus the start-up and minus the ideal makespan of the measured tasks on this
machine's CPUs); and the prediction for ``--cores`` CPUs: start-up + overhead + the makespan of the
measured tasks scheduled longest-first on that many CPUs (a lower bound for Ray's submission-order
scheduling, reached when the longest tasks start first) and in submission order.
"""

from __future__ import annotations

import argparse
import heapq
import json
import os
import tempfile
import time
from pathlib import Path


def makespan(durations: list[float], cpus: int) -> float:
    """Finish time of ``durations`` run in the given order, each on the first free of ``cpus`` CPUs."""
    free = [0.0] * max(cpus, 1)
    for d in durations:
        t = heapq.heappop(free)
        heapq.heappush(free, t + d)
    return max(free)


def _strip(records: list[dict]) -> list[str]:
    return [json.dumps({k: v for k, v in r.items() if k != "computed_at"}, sort_keys=True) for r in records]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suite", default=None, help="suite name or file (default: v1)")
    ap.add_argument("--out", default=None, help="output directory (default: a temporary one)")
    ap.add_argument("--cores", type=int, default=32, help="CPUs of the node to predict")
    args = ap.parse_args()
    import ray

    from aero_bench.leaderboard import run_leaderboard
    from aero_bench.scale.cluster import local_init_kwargs

    out = Path(args.out or tempfile.mkdtemp(prefix="lb-ray-"))
    quiet = lambda *_: None  # noqa: E731
    t0 = time.perf_counter()
    serial = run_leaderboard(suite=args.suite, out=out / "serial", quick=True, log=quiet)
    t_serial = time.perf_counter() - t0

    t0 = time.perf_counter()
    ray.init(**local_init_kwargs())
    t_init = time.perf_counter() - t0
    try:
        cpus = int(ray.cluster_resources()["CPU"])
        t1 = time.perf_counter()
        sharded = run_leaderboard(suite=args.suite, out=out / "ray", quick=True, log=quiet, ray=True)
        t_run = time.perf_counter() - t1
    finally:
        ray.shutdown()
    t_ray = t_init + t_run
    same = _strip(serial["records"]) == _strip(sharded["records"])
    tasks = sharded["stats"].tasks
    secs = [t["seconds"] for t in tasks]
    total, longest = sum(secs), max(secs)
    ideal_here = makespan(sorted(secs, reverse=True), cpus)
    overhead = t_run - ideal_here
    lpt = makespan(sorted(secs, reverse=True), args.cores)
    fifo = makespan(secs, args.cores)  # the order the tasks returned here ~ the submission order
    print(f"leaderboard --quick ({serial['suite'].name} v{serial['suite'].version}): {len(serial['records'])} records, "
          f"{len(tasks)} (policy, condition) tasks; records equal: {same}")
    print(f"serial: {t_serial:.1f} s wall (this process, {os.cpu_count()} CPUs on the machine)")
    print(f"--ray : {t_ray:.1f} s wall on {cpus} CPUs = ray.init {t_init:.1f} s + run {t_run:.1f} s; "
          f"speed-up {t_serial / t_ray:.2f}x (excluding ray.init: {t_serial / t_run:.2f}x)")
    print(f"tasks : {total:.1f} s of evaluation in all, longest {longest:.1f} s, mean {total / len(secs):.2f} s; "
          "the 5 longest: " + ", ".join(f"{t['policy']} on {t['condition']} {t['seconds']:.1f} s"
                                        for t in sorted(tasks, key=lambda t: -t["seconds"])[:5]))
    print(f"overhead: {overhead:.1f} s (the run minus the ideal {ideal_here:.1f} s makespan of the tasks on {cpus} "
          "CPUs: worker start-up and imports, scheduling, the driver's cache and report)")
    print(f"predicted on {args.cores} CPUs: ray.init {t_init:.1f} s + overhead {overhead:.1f} s + makespan "
          f"{lpt:.1f} s (longest first; {fifo:.1f} s in this run's order) = {t_init + overhead + lpt:.1f} s "
          f"(serial {t_serial:.1f} s: {t_serial / (t_init + overhead + lpt):.1f}x)")
    print(f"outputs: {out}")


if __name__ == "__main__":
    main()
