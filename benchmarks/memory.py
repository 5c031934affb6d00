"""Resident memory of the native vector env: per car, what it is made of, and no growth over a long run.

Usage: python benchmarks/memory.py [--num-envs 1 64 1024 4096] [--long-steps 1000000] [--long-n 8]

RSS is read from /proc/self/statm (no psutil).  For each N and metrics mode the env is built,
reset and stepped through one full episode (so that every page of its arrays has been touched),
and the RSS increase over the process before it is divided by N.  The per-car *state* is what
the kernel keeps between steps (the ``F`` and ``I`` columns of a car: state, per-car constants,
action, reward, streaming sums, step counter and keys); the Welch *records* are the 8 float64
signals of the episode (8 x T x 8 bytes per car); the rest of the per-car RSS is Python objects
(one numpy Generator per car for its resets) and the reset-time arrays.
The long run steps a small vector env ``--long-steps`` times (auto-resets included) and
prints the RSS every tenth of the run.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from aero_env import kernels  # noqa: E402
from aero_env.vector_env import AeroQuarterCarVectorEnv  # noqa: E402

PAGE = os.sysconf("SC_PAGE_SIZE")


def rss() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE


def per_car(n: int, metrics: str) -> dict:
    gc.collect()
    base = rss()
    env = AeroQuarterCarVectorEnv(n, metrics=metrics)
    env.reset(seed=0)
    a = np.zeros((n, 1), np.float32)
    T = env.core.max_steps
    for _ in range(T + 1):  # one full episode: every record page touched, one auto-reset
        env.step(a)
    gc.collect()
    total = rss() - base
    core = env.core
    state = core.F.shape[0] * 8 + core.I.shape[0] * 8
    records = core._rec.nbytes / core._rec.shape[2] if core._rec.shape[2] > 1 else 0.0
    shared = core.table.mtab.nbytes + core._W.nbytes + core.table.meta.nbytes
    env.close()
    del env, core
    gc.collect()
    return {"n": n, "metrics": metrics, "rss_per_car": total / n, "state_per_car": state,
            "records_per_car": records, "shared_bytes": shared}


def long_run(n: int, steps: int, metrics: str) -> list[tuple[int, float]]:
    env = AeroQuarterCarVectorEnv(n, metrics=metrics)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (64, n, 1)).astype(np.float32)
    marks = []
    for _ in range(2 * env.core.max_steps + 2):  # settle: two episodes with their auto-resets
        env.step(actions[0])
    gc.collect()
    marks.append((0, rss() / 2**20))
    every = max(1, steps // 10)
    t0 = time.perf_counter()
    for k in range(1, steps + 1):
        env.step(actions[k % 64])
        if k % every == 0:
            marks.append((k, rss() / 2**20))
    dt = time.perf_counter() - t0
    print(f"  ({steps:,} vector steps of {n} cars in {dt:.1f} s, {steps // env.core.max_steps} episodes)")
    return marks


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--num-envs", type=int, nargs="+", default=[1, 64, 1024, 4096])
    p.add_argument("--metrics", nargs="+", default=["streaming", "welch"], choices=["streaming", "welch"])
    p.add_argument("--long-steps", type=int, default=1_000_000)
    p.add_argument("--long-n", type=int, default=8)
    p.add_argument("--one", nargs=2, metavar=("N", "METRICS"), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    kernels.warm_up()
    if args.one:  # child process: one measurement on a fresh heap
        print(json.dumps(per_car(int(args.one[0]), args.one[1])))
        return 0
    print(f"process RSS after import and kernel load: {rss() / 2**20:.1f} MiB")
    print("| metrics | N | RSS increase [MiB] | per car [B] | state per car [B] | Welch records per car [B] | "
          "shared (model table, scratch) [B] |")
    print("|---|---|---|---|---|---|---|")
    for m in args.metrics:
        for n in args.num_envs:
            out = subprocess.run([sys.executable, os.path.abspath(__file__), "--one", str(n), m],
                                 capture_output=True, text=True, check=True)
            r = json.loads(out.stdout.strip().splitlines()[-1])
            print(f"| {m} | {n} | {r['rss_per_car'] * n / 2**20:,.2f} | {r['rss_per_car']:,.0f} | "
                  f"{r['state_per_car']:,} | {r['records_per_car']:,.0f} | {r['shared_bytes']:,} |")
    for m in args.metrics:
        print(f"long run, metrics={m}, N={args.long_n}: RSS [MiB] at vector step")
        marks = long_run(args.long_n, args.long_steps, m)
        print("  " + "  ".join(f"{k:,}: {v:.2f}" for k, v in marks))
        print(f"  growth after settling: {marks[-1][1] - marks[0][1]:+.2f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
