"""SB3 PPO training throughput through the native adapter vs DummyVecEnv over single envs.

Usage: python benchmarks/sb3_throughput.py [--num-envs 8 64] [--timesteps 65536]

PPO (MlpPolicy, SB3 defaults: n_steps 2048 / num_envs rounded to a multiple of the batch,
batch 64, 10 epochs; CPU, torch threads as set by --torch-threads) learns ``--timesteps``
steps on ``AeroQuarterCar-v0`` through ``aero_env.sb3.AeroSB3VecEnv`` and through
``DummyVecEnv([gym.make(...)] * n)``; steps/s is timesteps over the wall time of ``learn``
(collection + training).  ``collect`` is the rollout collection alone (env + policy forward),
measured with a callback.  Both use ``metrics="streaming"`` (the adapter's default); the two
runs see the same transitions (tests/test_sb3_adapter.py).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

import aero_env  # noqa: E402, F401
from aero_env import kernels  # noqa: E402
from aero_env.sb3 import AeroSB3VecEnv  # noqa: E402


class CollectTimer(BaseCallback):
    def __init__(self):
        super().__init__()
        self.collect = 0.0
        self._t0 = 0.0

    def _on_rollout_start(self) -> None:
        self._t0 = time.perf_counter()

    def _on_rollout_end(self) -> None:
        self.collect += time.perf_counter() - self._t0

    def _on_step(self) -> bool:
        return True


def run(make_env, n: int, timesteps: int) -> tuple[float, float]:
    env = make_env(n)
    n_steps = max(64, 2048 // n)
    model = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=64, seed=0, device="cpu", verbose=0)
    model.learn(n * n_steps)  # warm-up: one rollout and update (torch, numba, scipy)
    cb = CollectTimer()
    t0 = time.perf_counter()
    model.learn(timesteps, callback=cb, reset_num_timesteps=True)
    dt = time.perf_counter() - t0
    env.close()
    return model.num_timesteps / dt, model.num_timesteps / cb.collect


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--num-envs", type=int, nargs="+", default=[8, 64])
    p.add_argument("--timesteps", type=int, default=65536)
    p.add_argument("--torch-threads", type=int, default=1)
    args = p.parse_args(argv)
    torch.set_num_threads(args.torch_threads)
    kernels.warm_up()
    makers = {
        # the same episode metrics on both sides (the adapter's default; single envs default to Welch)
        "AeroSB3VecEnv (native)": lambda n: AeroSB3VecEnv(n, metrics="streaming"),
        "DummyVecEnv (single envs)": lambda n: DummyVecEnv(
            [lambda: gym.make("AeroQuarterCar-v0", metrics="streaming") for _ in range(n)]),
    }
    print(f"PPO MlpPolicy, {args.timesteps:,} timesteps, torch threads {args.torch_threads}")
    print("| N | vec env | learn steps/s | collect-only steps/s |")
    print("|---|---|---|---|")
    for n in args.num_envs:
        for label, mk in makers.items():
            learn, collect = run(mk, n, args.timesteps)
            print(f"| {n} | {label} | {learn:,.0f} | {collect:,.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
