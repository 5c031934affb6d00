"""How far the streaming J_RH / J_C lie from the Welch indexes, per policy (docs/model.md, 3).

Usage: python benchmarks/streaming_vs_welch.py [--seeds 20] [--duration-s 10] [--policies hinf-wheelhop lqg random]

The same policies on the same roads (road seeds 1000..), once with the vector env's streaming metrics
and once with the paper's Welch estimate; prints the mean and the spread over episodes of
streaming / Welch - 1 for both indexes.
"""

from __future__ import annotations

import argparse

from aero_bench.registry import make_policy
from aero_env.config import make_config
from aero_env.evaluation import run_episodes
from aero_env.vector_env import AeroQuarterCarVectorEnv


def indexes(name: str, seeds: list[int], duration_s: float, mode: str):
    pol = make_policy(name)
    cfg = make_config(**{**pol.env_kwargs(), "observation": pol.observation_set, "duration_s": duration_s})
    env = AeroQuarterCarVectorEnv(num_envs=len(seeds), config=cfg, metrics=mode)
    m, _, _ = run_episodes(pol, env, seeds)
    return m["J_RH"], m["J_C"]


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--duration-s", type=float, default=10.0)
    p.add_argument("--policies", nargs="+", default=["hinf-wheelhop", "lqg", "random"])
    a = p.parse_args(argv)
    seeds = list(range(1000, 1000 + a.seeds))
    print(f"{a.seeds} road seeds x {a.duration_s:g} s, nominal condition: streaming / Welch - 1")
    print("| policy | J_RH mean | J_RH spread | J_C mean | J_C spread |\n|---|---|---|---|---|")
    for name in a.policies:
        w_rh, w_c = indexes(name, seeds, a.duration_s, "welch")
        s_rh, s_c = indexes(name, seeds, a.duration_s, "streaming")
        d_rh, d_c = s_rh / w_rh - 1, s_c / w_c - 1
        print(f"| {name} | {100 * d_rh.mean():+.2f} % | {100 * d_rh.std():.2f} % | {100 * d_c.mean():+.2f} % "
              f"| {100 * d_c.std():.2f} % |")


if __name__ == "__main__":
    main()
