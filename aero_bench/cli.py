"""``aero-bench``: the command-line entry point (``evaluate``, ``leaderboard``, ``train``,
``synthesize``, ``figures``).  ``main(argv)`` returns the exit code: 0, or 2 for bad input (the
message names the field or file)."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

TABLE_COLUMNS = (
    ("road_holding_improvement_pct", "RH %", "{:+.2f}"),
    ("comfort_improvement_pct", "Comfort %", "{:+.2f}"),
    ("J_RH", "J_RH", "{:.4f}"),
    ("J_C", "J_C", "{:.4f}"),
    ("power_rms_w", "Power RMS W", "{:.1f}"),
    ("tire_deflection_rms_m", "zdef RMS mm", "{:.3f}", 1e3),
    ("chassis_accel_rms_mps2", "acc RMS m/s2", "{:.3f}"),
    ("alpha_saturation_fraction", "sat frac", "{:.3f}"),
    ("wheel_liftoff_fraction", "lift-off", "{:.4f}"),
    ("mean_reward", "mean reward", "{:.4f}"),
)


def _format_table(rows: list[tuple[str, dict]]) -> str:
    """The ``evaluate`` table: one Markdown row per policy, the columns of :data:`TABLE_COLUMNS`."""
    header = ["policy"] + [c[1] for c in TABLE_COLUMNS]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, summ in rows:
        cells = [name]
        for col in TABLE_COLUMNS:
            key, _, fmt = col[:3]
            scale = col[3] if len(col) > 3 else 1.0
            v = summ.get(key)
            cells.append("n/a" if v is None else fmt.format(v * scale))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _evaluate(args: argparse.Namespace) -> int:
    """``aero-bench evaluate``: every ``--policy`` on one condition, the paper's metrics."""
    from aero_env.evaluation import evaluate_policy, summarize
    from aero_env.provenance import atomic_write_json, provenance

    from aero_bench.registry import make_policy

    names = args.policy or ["passive", "random"]
    # unknown names fail before any work; rate-specific controllers are built for --control-hz
    policies = [(n, make_policy(n, control_hz=args.control_hz, trust_pickle=args.trust_pickle)) for n in names]
    env_kwargs = {
        "speed_kmh": args.speed_kmh, "iri": args.iri, "airfoil_area": args.airfoil_area,
        "control_hz": args.control_hz, "duration_s": args.duration_s,
        "metric_convention": args.metric_convention,
    }
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    all_records, rows = [], []
    t0 = time.perf_counter()
    for name, policy in policies:
        recs = evaluate_policy(policy, seeds, env_kwargs, policy_name=name)
        all_records += recs
        rows.append((name, summarize(recs)))
    wall = time.perf_counter() - t0
    cond = ", ".join(f"{k}={v}" for k, v in env_kwargs.items())
    print(f"AeroQuarterCar-v0 evaluation: {cond}; road seeds {seeds[0]}..{seeds[-1]} "
          f"(mean over {len(seeds)} episodes; |F|^2 reading: {args.metric_convention}; {wall:.1f} s wall)")
    print(_format_table(rows))
    if args.json:
        atomic_write_json(args.json, {
            "provenance": provenance(env_kwargs=env_kwargs, seeds=seeds),
            "summary": {n: s for n, s in rows},
            "episodes": all_records,
        })
        print(f"wrote {args.json}")
    return 0


def _positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return v


def build_parser() -> argparse.ArgumentParser:
    """The ``aero-bench`` parser with every subcommand."""
    p = argparse.ArgumentParser(prog="aero-bench", description="AeroQuarterCar benchmark commands")
    sub = p.add_subparsers(dest="command", required=True)
    ev = sub.add_parser("evaluate", help="evaluate policies on road seeds and print the paper's metrics")
    ev.add_argument("--policy", action="append",
                    help="policy name, shipped agent or agent path (repeatable); default: passive and random")
    ev.add_argument("--speed-kmh", type=float, default=200.0)
    ev.add_argument("--iri", type=float, default=3.5, help="road roughness, m/km")
    ev.add_argument("--airfoil-area", type=float, default=0.1, help="m^2")
    ev.add_argument("--control-hz", type=float, default=200.0)
    ev.add_argument("--duration-s", type=float, default=60.0, help="episode length per seed, s")
    ev.add_argument("--seeds", type=_positive_int, default=5, help="number of road seeds")
    ev.add_argument("--first-seed", type=int, default=1000, help="first road seed")
    ev.add_argument("--metric-convention", choices=("H2", "psd_ratio_squared"), default="H2")
    ev.add_argument("--json", help="write per-episode records (with provenance) to this file")
    ev.add_argument("--trust-pickle", action="store_true",
                    help="also load SB3 .zip / vecnormalize.pkl agents (UNPICKLES them: they can run code; "
                         "only for files you trust); default: weights-only agents (NAME.json, a directory "
                         "with policy.json)")
    ev.set_defaults(func=_evaluate)
    _add_train(sub)
    _add_leaderboard(sub)
    _add_baselines(sub)
    return p


def _add_train(sub) -> None:
    """``aero-bench train``: options and work live in :mod:`agents.train` (SB3 is imported only when it runs)."""
    from agents.train import add_arguments, run_cli

    tr = sub.add_parser("train", help="train a PPO/SAC/TD3 agent from an rl_zoo3-format config (agents/train.py)")
    add_arguments(tr)
    tr.set_defaults(func=run_cli)


def _add_leaderboard(sub) -> None:
    """``aero-bench leaderboard``: options and work live in :mod:`aero_bench.leaderboard.command`."""
    from aero_bench.leaderboard.command import add_arguments, run

    lb = sub.add_parser("leaderboard",
                        help="every policy on the fixed suite: tables, CIs, figures (docs/leaderboard.md)")
    add_arguments(lb)
    lb.set_defaults(func=run)


def _add_baselines(sub) -> None:
    """``aero-bench synthesize`` and ``aero-bench figures`` (issue 3, :mod:`baselines`)."""
    sy = sub.add_parser("synthesize", help="re-synthesise the stored H-infinity controllers (needs slycot)")
    sy.add_argument("--design", action="append", help="design name (repeatable); default: all")
    sy.add_argument("--check", action="store_true", help="compare a fresh synthesis with the stored files")

    def run_synth(args: argparse.Namespace) -> int:
        from baselines.synthesize import run

        return run(args.design, args.check)

    sy.set_defaults(func=run_synth)
    fg = sub.add_parser("figures", help="the paper's analysis figures + docs/baselines.md (classical baselines)")
    fg.add_argument("--seeds", type=_positive_int, default=5, help="number of road seeds")
    fg.add_argument("--first-seed", type=int, default=1000, help="first road seed")
    fg.add_argument("--duration-s", type=float, default=60.0, help="episode length per seed, s")
    fg.add_argument("--out", default="docs", help="docs directory to write figures/ and baselines.md into "
                                                  "(default ./docs: run from the repository root)")

    def run_figs(args: argparse.Namespace) -> int:
        from baselines.figures import main as figures_main

        return figures_main(["--seeds", str(args.seeds), "--first-seed", str(args.first_seed),
                             "--duration-s", str(args.duration_s), "--out", args.out])

    fg.set_defaults(func=run_figs)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``aero-bench`` with ``argv`` (default ``sys.argv[1:]``); return the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, TypeError, KeyError, ImportError) as exc:  # bad input, or a missing optional package
        print(f"aero-bench: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
