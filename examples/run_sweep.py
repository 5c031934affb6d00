"""Run a hyperparameter sweep.

`aero-bench sweep` (issue 15: Ray Tune on a local instance sized to the machine, or a cluster with
`--address`) runs a sweep file, an rl-zoo3 config plus a search space and the seeds to repeat each
configuration over; each trial is an ordinary `aero-bench train` run directory, evaluated on held-out roads
by J_RH.  At the end it prints a table of the configurations (mean and 95 % interval of the best J_RH over
the seeds) and writes the best configuration as a ready config file.  On a checkout without the `sweep`
command yet, this script says so and exits without error.

    python examples/run_sweep.py --config configs/sweep_ppo.yml --num-samples 8
"""

import argparse
import sys
from pathlib import Path

from aero_bench.cli import build_parser
from aero_bench.cli import main as aero_bench


def sweep_available() -> bool:
    """Whether this checkout's `aero-bench` has the `sweep` command."""
    parser = build_parser()
    subcommands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return "sweep" in subcommands.choices


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", help="a sweep file (default: the first configs/*sweep*.yml)")
    p.add_argument("--num-samples", type=int, default=8)
    p.add_argument("--timesteps", type=int, default=None, help="steps per trial (default: the sweep file's)")
    p.add_argument("--out", default="results/sweep")
    args = p.parse_args(argv)
    if not sweep_available():
        print("skipped: this checkout's aero-bench has no 'sweep' command yet (issue 15)")
        return 0
    config = args.config or next(iter(sorted(Path("configs").glob("*sweep*.yml"))), None)
    if config is None:
        print("error: no sweep file: pass --config FILE", file=sys.stderr)
        return 2
    cmd = ["sweep", "--config", str(config), "--num-samples", str(args.num_samples), "--out", args.out]
    cmd += ["--timesteps", str(args.timesteps)] if args.timesteps else []
    code = aero_bench(cmd)
    print(f"aero-bench {' '.join(cmd)} -> exit code {code}")
    return code


if __name__ == "__main__":
    raise SystemExit(main())
