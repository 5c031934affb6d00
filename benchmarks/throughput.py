"""Steps per second of AeroQuarterCar-v0 (single env via gym.make, native vector env) beside CartPole.

Usage: python benchmarks/throughput.py [--steps N] [--num-envs 1 64 1024 4096]
Prints a Markdown table; numbers are machine-dependent (the README names the machine).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import aero_env  # noqa: F401  (registers the env)


def single_env_sps(env_id: str, steps: int, **kwargs) -> float:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    dt = time.perf_counter() - t0
    env.close()
    return steps / dt


def vector_env_sps(env_id: str, num_envs: int, steps: int, **kwargs) -> float:
    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(min(steps, 64))]
    t0 = time.perf_counter()
    for k in range(steps):
        env.step(actions[k % len(actions)])
    dt = time.perf_counter() - t0
    env.close()
    return num_envs * steps / dt


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--steps", type=int, default=20000, help="single-env steps")
    p.add_argument("--vector-steps", type=int, default=2000, help="vector steps per N")
    p.add_argument("--num-envs", type=int, nargs="+", default=[1, 64, 1024])
    args = p.parse_args(argv)
    rows = []
    aero = single_env_sps("AeroQuarterCar-v0", args.steps)
    cart = single_env_sps("CartPole-v1", args.steps)
    rows.append(("single env (gym.make)", 1, aero, cart))
    for n in args.num_envs:
        steps = max(50, args.vector_steps if n <= 1024 else args.vector_steps // 4)
        a = vector_env_sps("AeroQuarterCar-v0", n, steps)
        c = vector_env_sps("CartPole-v1", n, steps)
        rows.append(("vector env (vector_entry_point)", n, a, c))
    print("| mode | N | AeroQuarterCar env-steps/s | CartPole env-steps/s | ratio |")
    print("|---|---|---|---|---|")
    for mode, n, a, c in rows:
        print(f"| {mode} | {n} | {a:,.0f} | {c:,.0f} | {a / c:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
