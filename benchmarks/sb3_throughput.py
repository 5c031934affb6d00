"""SB3 training throughput: the shipped training configs against their previous shapes, and the
native adapter against DummyVecEnv.

Usage::

    python benchmarks/sb3_throughput.py [--configs configs/ppo.yml configs/sac.yml] [--timesteps 200000]
                                        [--rounds 2]
    python benchmarks/sb3_throughput.py --adapter [--num-envs 8 64] [--timesteps 65536]

Configs (the default mode): each config file is trained as ``aero-bench train`` builds it
(``agents.envs.make_training_vec_env`` with the config's backend and reward baseline,
``VecNormalize``, the config's hyperparameters and policy, its torch threads) and, beside it,
the same file with the shape it had before (:data:`PREVIOUS`: for PPO the 8 ``DummyVecEnv`` envs x
2048 steps, batch 1024, 10 epochs and SB3's critic on the sensors; for SAC and TD3 the ``dummy`` backend).
``learn`` steps/s is the steps over the wall time of ``model.learn`` after a warm-up (collection and gradient steps, no
evaluations); ``collect`` is the rollout collection alone (PPO).  The variants alternate for
``--rounds`` rounds (new, old, new, old ...) so that a machine shared with other jobs loads
both alike; the table gives each round and the ratio of the medians.  Print ``uptime`` beside it.

Adapter (``--adapter``): PPO (MlpPolicy, SB3 defaults: n_steps 2048 / num_envs, batch 64, 10
epochs) through ``aero_env.sb3.AeroSB3VecEnv`` and through ``DummyVecEnv([gym.make(...)] * n)``,
both with ``metrics="streaming"`` (the two runs see the same transitions, tests/test_sb3_adapter.py).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402
import yaml  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

import aero_bench  # noqa: E402, F401  (registers the front ends of the configs: observer, residual base)
import aero_env  # noqa: E402, F401
from aero_env import kernels  # noqa: E402
from aero_env.sb3 import AeroSB3VecEnv  # noqa: E402

#: The previous shape of each shipped config (the overrides applied to the file's environment
#: section and its ``aero-bench`` section), by algorithm.
PREVIOUS = {
    "ppo": ({"n_envs": 8, "n_steps": 2048, "batch_size": 1024, "n_epochs": 10},
            {"backend": "dummy", "critic_observation": "sensors"}),
    "sac": ({}, {"backend": "dummy"}),
    "td3": ({}, {"backend": "dummy"}),
}


class CollectTimer(BaseCallback):
    """Wall time of the rollout collections (on-policy algorithms)."""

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


# ---------------------------------------------------------------------- configs
def algo_of(path: str) -> str:
    """The algorithm a config file is for, from its name (``ppo.yml``, ``sac_fast.yml`` ...)."""
    stem = Path(path).stem.lower()
    for algo in PREVIOUS:
        if stem.startswith(algo):
            return algo
    raise SystemExit(f"{path}: cannot tell the algorithm from the file name (ppo*, sac*, td3*)")


def previous_file(path: str, algo: str, tmp: Path) -> str:
    """A copy of ``path`` with :data:`PREVIOUS`'s overrides."""
    doc = yaml.safe_load(Path(path).read_text())
    env_over, run_over = PREVIOUS[algo]
    for key, sec in doc.items():
        if key == "aero-bench":
            sec.update(run_over)
        else:
            sec.update(env_over)
    doc.setdefault("aero-bench", {}).update(run_over)
    out = tmp / f"previous_{Path(path).name}"
    out.write_text(yaml.safe_dump(doc, sort_keys=False))
    return str(out)


def learn_rate(config: str, algo: str, timesteps: int) -> tuple[float, float | None, str]:
    """(learn steps/s, collect steps/s or None, shape) of ``timesteps`` steps of ``config``."""
    import dataclasses

    from agents.config import load_config
    from agents.train import new_model, training_env

    cfg = load_config(config, algo)
    if algo in ("sac", "td3"):  # measure gradient steps from the first step
        cfg = dataclasses.replace(cfg, hyperparams={**cfg.hyperparams, "learning_starts": 0})
    torch.set_num_threads(cfg.run.torch_threads)
    model, venv = new_model(cfg, training_env(cfg, 0), 0)  # as aero-bench train builds them
    rollout = getattr(model, "n_steps", 1) * cfg.n_envs
    model.learn(max(rollout, 2000))  # warm-up: numba, torch, the first update
    cb = CollectTimer()
    t0 = time.perf_counter()
    model.learn(timesteps, callback=cb, reset_num_timesteps=True)
    dt = time.perf_counter() - t0
    venv.close()
    shape = f"{cfg.run.backend}, {cfg.n_envs} envs"
    if algo == "ppo":
        shape += f" x {model.n_steps} steps, batch {model.batch_size}, {model.n_epochs} epochs"
        return model.num_timesteps / dt, model.num_timesteps / cb.collect, shape
    return model.num_timesteps / dt, None, shape


def bench_configs(configs: list[str], timesteps: int, rounds: int) -> None:
    print(f"{timesteps:,} steps per measurement, {rounds} rounds (shipped and previous alternate); "
          f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    print("| config | variant | shape | learn steps/s (each round) | collect steps/s | median |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for config in configs:
            algo = algo_of(config)
            variants = {"shipped": config, "previous": previous_file(config, algo, Path(tmp))}
            res: dict[str, list[tuple[float, float | None, str]]] = {k: [] for k in variants}
            for _ in range(rounds):
                for k, path in variants.items():
                    res[k].append(learn_rate(path, algo, timesteps))
            med = {}
            for k, rows in res.items():
                med[k] = statistics.median(r[0] for r in rows)
                coll = [r[1] for r in rows if r[1] is not None]
                each = " / ".join(f"{r[0]:,.0f}" for r in rows)
                coll_s = f"{statistics.median(coll):,.0f}" if coll else "-"
                print(f"| {config} | {k} | {rows[0][2]} | {each} | {coll_s} | {med[k]:,.0f} |", flush=True)
            print(f"| {config} | ratio | shipped / previous | | | {med['shipped'] / med['previous']:.2f}x |")
    print(f"load after: {os.getloadavg()[0]:.2f}")


# ---------------------------------------------------------------------- adapter
def run_adapter(make_env, n: int, timesteps: int) -> tuple[float, float]:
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


def bench_adapter(num_envs: list[int], timesteps: int, threads: int) -> None:
    torch.set_num_threads(threads)
    makers = {
        # the same episode metrics on both sides (the adapter's default; single envs default to Welch)
        "AeroSB3VecEnv (native)": lambda n: AeroSB3VecEnv(n, metrics="streaming"),
        "DummyVecEnv (single envs)": lambda n: DummyVecEnv(
            [lambda: gym.make("AeroQuarterCar-v0", metrics="streaming") for _ in range(n)]),
    }
    print(f"PPO MlpPolicy, {timesteps:,} timesteps, torch threads {threads}")
    print("| N | vec env | learn steps/s | collect-only steps/s |")
    print("|---|---|---|---|")
    for n in num_envs:
        for label, mk in makers.items():
            learn, collect = run_adapter(mk, n, timesteps)
            print(f"| {n} | {label} | {learn:,.0f} | {collect:,.0f} |", flush=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--configs", nargs="+", default=["configs/ppo.yml"],
                   help="training configs to measure against their previous shapes (default configs/ppo.yml)")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--adapter", action="store_true", help="the adapter against DummyVecEnv instead")
    p.add_argument("--num-envs", type=int, nargs="+", default=[8, 64])
    p.add_argument("--timesteps", type=int, default=None,
                   help="steps per measurement (default 200000 for configs, 65536 for --adapter)")
    p.add_argument("--torch-threads", type=int, default=1, help="--adapter only (configs set their own)")
    args = p.parse_args(argv)
    kernels.warm_up()
    if args.adapter:
        bench_adapter(args.num_envs, args.timesteps or 65536, args.torch_threads)
    else:
        bench_configs(args.configs, args.timesteps or 200_000, args.rounds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
