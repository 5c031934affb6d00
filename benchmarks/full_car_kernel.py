"""The full car's block-sparse step kernel alone: serial and parallel wall time per step of N cars (prints numbers).

The vector env's default configuration (``metrics`` not passed: the streaming sums), its kernel called directly on the
core's arrays with random actions (``aero_env.kernels.sparse_step.sparse_serial`` / ``sparse_parallel``), the best of
``--repeats`` x ``--calls`` calls.  Run it beside another checkout in the same minutes to compare two commits: the
machine's speed moves from hour to hour.

    python benchmarks/full_car_kernel.py --num-envs 1024
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import aero_env  # noqa: F401  (registers the environments)
from aero_env.kernels import sparse_step


def kernel_times(n: int, repeats: int, calls: int) -> dict[str, float]:
    """Best wall time per call [us] of the serial and the parallel kernel for ``n`` cars."""
    env = gym.make_vec("AeroFullCar-v0", num_envs=n, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    core = env.unwrapped.core
    rng = np.random.default_rng(0)
    obs = np.empty((n, core.obs_dim), dtype=np.float32)
    args = list(core.kargs)
    args[-1] = np.zeros((sparse_step.n_blocks(n), args[-1].shape[1]))  # scratch for either kernel
    out = {}
    for name, fn in (("serial", sparse_step.sparse_serial), ("parallel", sparse_step.sparse_parallel)):
        best = np.inf
        for _ in range(repeats):
            core.set_actions(rng.uniform(-1.0, 1.0, (n, core.C)))
            t0 = time.perf_counter()
            for _ in range(calls):
                fn(*args, obs)
            best = min(best, (time.perf_counter() - t0) / calls)
        out[name] = best * 1e6
    env.close()
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--num-envs", type=int, default=1024, help="cars (default 1024)")
    p.add_argument("--repeats", type=int, default=7, help="timed repeats, the best kept (default 7)")
    p.add_argument("--calls", type=int, default=50, help="kernel calls per repeat (default 50)")
    a = p.parse_args(argv)
    t = kernel_times(a.num_envs, a.repeats, a.calls)
    print(f"AeroFullCar-v0 kernel, {a.num_envs} cars: serial {t['serial']:.0f} us, parallel {t['parallel']:.0f} us "
          f"per step")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
