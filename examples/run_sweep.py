"""Run a hyperparameter sweep.

`aero-bench sweep` (Ray Tune on a local instance sized to the machine, or a cluster with `--address`)
runs a sweep file, an rl-zoo3 config plus a search space and the seeds to repeat each configuration over;
each trial is an ordinary `aero-bench train` run directory, evaluated on held-out roads by J_RH.  At the
end it prints a table of the configurations (mean and 95 % interval of the best J_RH over the seeds) and
writes the best configuration as a ready config file (docs/scale.md).

    python examples/run_sweep.py --config configs/sweeps/ppo_nominal.yml --timesteps 65536
"""

import argparse

from aero_bench.cli import main as aero_bench


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default="configs/sweeps/ppo_nominal.yml", help="a sweep file")
    p.add_argument("--num-samples", type=int, default=None, help="draws per grid point (default: the file's)")
    p.add_argument("--timesteps", type=int, default=None, help="steps per trial (default: the file's)")
    p.add_argument("--out", default="results/sweep")
    args = p.parse_args(argv)
    cmd = ["sweep", "--config", args.config, "--out", args.out]
    cmd += ["--num-samples", str(args.num_samples)] if args.num_samples else []
    cmd += ["--timesteps", str(args.timesteps)] if args.timesteps else []
    code = aero_bench(cmd)
    print(f"aero-bench {' '.join(cmd)} -> exit code {code}")
    return code


if __name__ == "__main__":
    raise SystemExit(main())
