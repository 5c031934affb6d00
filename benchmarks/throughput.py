"""Steps per second of AeroQuarterCar-v0 or AeroFullCar-v0 (single env via gym.make, native vector env) beside
CartPole.

Usage: python benchmarks/throughput.py [--steps N] [--vector-steps N] [--num-envs 1 64 1024 4096]

Both environments are measured in the same run, side by side, with random actions (sampled
before timing).  Each one is warmed up first (one full episode for AeroQuarterCar, the same
number of steps for CartPole: numba's cached kernel is loaded, records are paged in, scipy's
Welch code is imported); the timed window then includes episode ends, with the episode-end
metrics and the auto-resets, in proportion (a multiple of the episode length is timed for
the vector env).  The kernel load / compile time is printed first.

Vector rows: ``streaming`` is the vector env's default (``metrics`` not passed: no records, the
streaming J_RH / J_C, see docs/model.md), ``welch`` is ``metrics="welch"`` (8 float64 records per
car and step, the paper's Welch indexes at episode end: the evaluator's mode).  ``threads`` is the
kernel's setting (default ``"auto"``).  The single-env row and each vector row alternate CartPole and AeroQuarterCar
``--repeats`` times and keep the best of each (the machine may be shared: the best run is the
one least disturbed).  Prints a Markdown table; numbers are machine-dependent (the README names
the machine).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import gymnasium as gym

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

t_import = time.perf_counter()
import aero_env  # noqa: E402, F401  (registers the env)
from aero_env import kernels  # noqa: E402

t_import = time.perf_counter() - t_import


def single_env_sps(env_id: str, steps: int, warmup: int, **kwargs) -> float:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    for a in actions[:warmup]:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    dt = time.perf_counter() - t0
    env.close()
    return steps / dt


def vector_env_sps(env_id: str, num_envs: int, steps: int, warmup: int, **kwargs) -> float:
    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(64)]
    for k in range(warmup):
        env.step(actions[k % len(actions)])
    t0 = time.perf_counter()
    for k in range(steps):
        env.step(actions[k % len(actions)])
    dt = time.perf_counter() - t0
    env.close()
    return num_envs * steps / dt


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=20000, help="timed single-env steps (after a 2000-step warm-up)")
    p.add_argument("--vector-steps", type=int, default=2001,
                   help="timed vector steps per N (default: one 10 s episode with its auto-reset and end)")
    p.add_argument("--num-envs", type=int, nargs="+", default=[1, 64, 1024, 4096])
    p.add_argument("--metrics", nargs="+", default=["streaming", "welch"], choices=["welch", "streaming"],
                   help="vector rows: 'streaming' = the default (no metrics keyword), 'welch' = metrics='welch'")
    p.add_argument("--repeats", type=int, default=3, help="alternating runs per row (best kept)")
    p.add_argument("--threads", default=None, help="kernel threads ('auto' default, 1, 2, ...)")
    p.add_argument("--env", default="AeroQuarterCar-v0", choices=["AeroQuarterCar-v0", "AeroFullCar-v0"],
                   help="the environment measured beside CartPole (AeroFullCar-v0: four corners per car, "
                        "the block-sparse numba kernel generated from the model's sparsity; try --steps 20000 "
                        "--num-envs 1024)")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    kernels.warm_up(parallel=True)
    t_warm = time.perf_counter() - t0
    print(f"import aero_env: {t_import:.2f} s; kernel load (numba cache; compiles on a cache miss): {t_warm:.2f} s; "
          f"backend {kernels.select_backend()}, threads {kernels.select_threads(args.threads)}")
    episode = 2000
    rows = []
    aero = cart = 0.0
    for _ in range(max(1, args.repeats)):  # alternating, the best of each kept (as the vector rows)
        aero = max(aero, single_env_sps(args.env, args.steps, min(episode, args.steps)))
        cart = max(cart, single_env_sps("CartPole-v1", args.steps, min(episode, args.steps)))
    rows.append(("single env (gym.make)", "-", 1, aero, cart))
    vkw = {} if args.threads is None else {"threads": args.threads if args.threads == "auto" else int(args.threads)}
    for n in args.num_envs:
        steps = args.vector_steps
        for m in args.metrics:
            mkw = {} if m == "streaming" else {"metrics": m}  # streaming: the default, not passed
            c = a = 0.0
            for _ in range(max(1, args.repeats)):
                c = max(c, vector_env_sps("CartPole-v1", n, steps, min(steps, 200)))
                a = max(a, vector_env_sps(args.env, n, steps, episode, **mkw, **vkw))
            rows.append(("vector env (vector_entry_point)", m + (" (default)" if m == "streaming" else ""), n, a, c))
    print(f"| mode | metrics | N | {args.env} env-steps/s | CartPole env-steps/s | ratio |")
    print("|---|---|---|---|---|---|")
    for mode, m, n, a, c in rows:
        print(f"| {mode} | {m} | {n} | {a:,.0f} | {c:,.0f} | {a / c:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
