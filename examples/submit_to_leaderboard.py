"""Submit an agent to the leaderboard.

A submission is a weights-only agent file: `agents.weights_only.export_sb3` writes `NAME.json` (the
manifest: architecture, observation set, environment, normalisation) and `NAME.safetensors` from a
stable-baselines3 model, checking that the file reproduces the model's actions.  `aero-bench leaderboard
--policy NAME.json` evaluates it on the fixed, versioned suite (the same held-out roads as every baseline; the
file's sha256 is part of its identity and of the results' provenance).  `--publish DIR` also writes the report,
figures and JSON that `aero-bench site` shows.  This script trains a small PPO agent for the purpose; use your
own model in its place.

    python examples/submit_to_leaderboard.py --timesteps 50000 --quick
"""

import argparse
from pathlib import Path

import torch
from stable_baselines3 import PPO

from aero_bench.cli import main as aero_bench
from aero_env.sb3 import AeroSB3VecEnv
from agents.weights_only import export_sb3


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--timesteps", type=int, default=50_000)
    p.add_argument("--out", default="results/submission")
    p.add_argument("--suite", default="v1", help="the suite: v1 (the official one), v2 or a suite file")
    p.add_argument("--quick", action="store_true", help="the suite's quick seeds and duration")
    p.add_argument("--publish", help="also publish the run's report, figures and JSON into this directory")
    args = p.parse_args(argv)
    out = Path(args.out)
    torch.set_num_threads(1)
    venv = AeroSB3VecEnv(num_envs=16)
    venv.seed(0)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=1024, seed=0, verbose=0).learn(args.timesteps)
    venv.close()
    agent = export_sb3(model, out / "my_agent.json", name="my-agent")
    print(f"exported {agent} and {agent.with_suffix('.safetensors').name}")
    cmd = ["leaderboard", "--suite", args.suite, "--only", "--policy", str(agent), "--no-shipped",
           "--out", str(out / "leaderboard")] + (["--quick"] if args.quick else [])
    cmd += ["--publish", args.publish] if args.publish else []
    code = aero_bench(cmd)
    print(f"aero-bench {' '.join(cmd)} -> exit code {code}; report: {out / 'leaderboard' / 'leaderboard.md'}")
    return code


if __name__ == "__main__":
    raise SystemExit(main())
