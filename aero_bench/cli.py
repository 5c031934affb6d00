"""``aero-bench``: the command-line entry point (``evaluate``, ``leaderboard``, ``train``, ``sweep``,
``synthesize``, ``figures``, ``site``).  ``main(argv)`` returns the exit code: 0, 2 for bad input (the
message names the option, field or file; outputs are checked for writability before any work
starts), 130 when interrupted (SIGINT: one line saying how to resume, no traceback)."""

from __future__ import annotations

import argparse
import math
import shlex
import sys
import time
from collections.abc import Sequence

from aero_bench.interrupts import interrupts_never_lost

#: ``aero-bench figures``' default output directory (relative to the working directory; never the tracked docs).
FIGURES_OUT = "results/figures"

#: The ``evaluate`` intervals: Student's t with n - 1 degrees of freedom (named in the output header).
CI_METHOD = "95 % Student-t interval of the mean over seeds (n - 1 dof)"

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


#: Columns shown with their interval half-width (``value ± ci95``).
CI_COLUMNS = ("road_holding_improvement_pct", "comfort_improvement_pct")


def _format_table(rows: list[tuple[str, dict]]) -> str:
    """The ``evaluate`` table: one Markdown row per policy, the columns of :data:`TABLE_COLUMNS`
    (:data:`CI_COLUMNS` with ``± half-width`` of the t interval when there are 2 or more seeds)."""
    from aero_bench.leaderboard.markdown import md_cell

    header = ["policy"] + [c[1] + (" ± 95 %" if c[0] in CI_COLUMNS else "") for c in TABLE_COLUMNS]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, summ in rows:
        cells = [md_cell(name)]
        for col in TABLE_COLUMNS:
            key, _, fmt = col[:3]
            scale = col[3] if len(col) > 3 else 1.0
            v, h = summ.get(key), summ.get(key + "_ci95")
            cell = "n/a" if v is None or not math.isfinite(v) else fmt.format(v * scale)
            if key in CI_COLUMNS and cell != "n/a" and h is not None and math.isfinite(h):
                cell += f" ± {h * scale:.2f}"
            cells.append(cell)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _t_summary(recs: list[dict]) -> dict:
    """``summarize(recs)`` with every ``*_ci95`` half-width from Student's t (n - 1 dof), not z = 1.96."""
    import numpy as np

    from aero_env.evaluation import SUMMARY_KEYS, add_corner_means, summarize_corners
    from aero_env.stats import t_halfwidth

    out = summarize_corners(add_corner_means(recs))  # (the corner keys only for the full car)
    for k in SUMMARY_KEYS:
        if k + "_ci95" in out:
            out[k + "_ci95"] = t_halfwidth(np.array([r[k] for r in recs if r.get(k) is not None], dtype=float))
    return out


def _format_corner_table(rows: list[tuple[str, dict]]) -> str:
    """The full car's second ``evaluate`` table: the mean over the corners of the road-holding and
    comfort improvements (per episode, then over seeds) and each corner's road-holding improvement."""
    from aero_env.evaluation import CORNERS

    from aero_bench.leaderboard.markdown import md_cell

    cols = [("corner_mean_road_holding_improvement_pct", "mean RH %"),
            ("corner_mean_comfort_improvement_pct", "mean comfort %"), ("corner_mean_J_RH", "mean J_RH")]
    cols += [(f"{c}_road_holding_improvement_pct", f"{c.upper()} RH %") for c in CORNERS]
    lines = ["| policy | " + " | ".join(f"{h} ± 95 %" if "J_RH" not in k else h for k, h in cols) + " |",
             "|" + "---|" * (len(cols) + 1)]
    for name, summ in rows:
        cells = [md_cell(name)]
        for key, _ in cols:
            v, h = summ.get(key), summ.get(key + "_ci95")
            if v is None or not math.isfinite(v):
                cells.append("n/a")
            elif key.endswith("J_RH"):
                cells.append(f"{v:.4f}")
            else:
                cells.append(f"{v:+.2f}" + (f" ± {h:.2f}" if h is not None and math.isfinite(h) else ""))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def default_physics_hz(control_hz: float) -> float:
    """The smallest whole multiple of ``control_hz`` that is at least 1000 Hz (``control_hz`` itself above)."""
    return control_hz * max(1, math.ceil(1000.0 / control_hz - 1e-9))


def _evaluate(args: argparse.Namespace) -> int:
    """``aero-bench evaluate``: every ``--policy`` on one condition, the paper's metrics."""
    from aero_env.evaluation import evaluate_policy
    from aero_env.provenance import atomic_write_json, provenance

    from aero_bench.registry import for_env, make_policy

    names = args.policy or ["passive", "random"]
    # unknown names fail before any work; rate-specific controllers are built for --control-hz
    policies = [(n, for_env(make_policy(n, control_hz=args.control_hz, trust_pickle=args.trust_pickle), args.env, n))
                for n in names]
    env_kwargs = {
        "speed_kmh": args.speed_kmh, "iri": args.iri, "airfoil_area": args.airfoil_area,
        "control_hz": args.control_hz,
        "physics_hz": args.physics_hz if args.physics_hz is not None else default_physics_hz(args.control_hz),
        "duration_s": args.duration_s, "metric_convention": args.metric_convention,
    }
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    all_records, rows = [], []
    t0 = time.perf_counter()
    for name, policy in policies:
        recs = evaluate_policy(policy, seeds, env_kwargs, policy_name=name)
        all_records += recs
        rows.append((name, _t_summary(recs)))
    wall = time.perf_counter() - t0
    cond = ", ".join(f"{k}={v}" for k, v in env_kwargs.items())
    env_name = args.env or "AeroQuarterCar-v0"
    front_left = " (the front-left corner's metrics)" if env_name == "AeroFullCar-v0" else ""
    print(f"{env_name} evaluation{front_left}: {cond}; road seeds {seeds[0]}..{seeds[-1]} "
          f"(mean over {len(seeds)} episodes; ± = {CI_METHOD}; |F|^2 reading: {args.metric_convention}; "
          f"{wall:.1f} s wall)")
    print(_format_table(rows))
    if env_name == "AeroFullCar-v0":
        print(f"\nMean over the four corners, and each corner's road holding (± = {CI_METHOD}):")
        print(_format_corner_table(rows))
    if args.json:
        atomic_write_json(args.json, {
            "provenance": provenance(env_kwargs=env_kwargs, seeds=seeds),
            "ci95_method": CI_METHOD,
            "summary": {n: s for n, s in rows},
            "episodes": all_records,
        })
        print(f"wrote {args.json}")
    return 0


def _int(text: str, least: int) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if v < least:
        raise argparse.ArgumentTypeError(f"must be an integer >= {least}, got {text}")
    return v


def _positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _int(text, 1)


def _seed_int(text: str) -> int:
    """argparse type: a road seed, an integer >= 0 (numpy's generators refuse negative seeds)."""
    return _int(text, 0)


def _positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return v


def _design_name(text: str) -> str:
    """argparse type: a design of :mod:`baselines.hinf` (an unknown one is an error listing them)."""
    from baselines.hinf import known_designs

    if text not in known_designs():
        raise argparse.ArgumentTypeError(f"unknown design {text!r}; choose from {', '.join(known_designs())}")
    return text


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``(default: X)`` after every option's help, except for None / False / empty defaults."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.default in (None, False, [], argparse.SUPPRESS) or "default" in (action.help or ""):
            return action.help or ""
        return super()._get_help_string(action)


def _policy_help() -> str:
    """``--policy``'s help: the built-in names and the shipped agents."""
    try:
        from agents.zoo import SHIPPED_NAMES

        from aero_bench.registry import known_policies

        names, shipped = ", ".join(known_policies()), ", ".join(SHIPPED_NAMES)
    except ImportError:  # pragma: no cover - a broken install; the names are then listed by the error
        names, shipped = "see the error for an unknown name", "ppo, sac, td3"
    return (f"policy (repeatable): a built-in name ({names}), a shipped agent ({shipped}), or an agent path "
            "(weights-only: NAME.json or a directory with policy.json; SB3 .zip files and run directories "
            "with --trust-pickle); default: passive and random")


def build_parser() -> argparse.ArgumentParser:
    """The ``aero-bench`` parser with every subcommand."""
    p = argparse.ArgumentParser(prog="aero-bench", description="AeroQuarterCar benchmark commands",
                                formatter_class=_HelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    ev = sub.add_parser("evaluate", help="evaluate policies on road seeds and print the paper's metrics",
                        formatter_class=_HelpFormatter)
    ev.add_argument("--policy", action="append", help=_policy_help())
    ev.add_argument("--env", choices=("AeroQuarterCar-v0", "AeroFullCar-v0"), default=None,
                    help="the environment (default: each policy's own; a quarter-car airfoil policy on "
                         "AeroFullCar-v0 runs at every corner on that corner's sensors)")
    ev.add_argument("--speed-kmh", type=float, default=200.0, help="vehicle speed, km/h")
    ev.add_argument("--iri", type=float, default=3.5, help="road roughness, m/km")
    ev.add_argument("--airfoil-area", type=float, default=0.1, help="m^2")
    ev.add_argument("--control-hz", type=_positive_float, default=200.0, help="control (policy) rate, Hz")
    ev.add_argument("--physics-hz", type=_positive_float, default=None,
                    help="physics (integration) rate, Hz: a whole multiple of --control-hz "
                         "(default: the smallest multiple >= 1000 Hz, e.g. 1000 for 200 Hz, 1200 for 300 Hz)")
    ev.add_argument("--duration-s", type=float, default=60.0, help="episode length per seed, s")
    ev.add_argument("--seeds", type=_positive_int, default=5, help="number of road seeds")
    ev.add_argument("--first-seed", type=_seed_int, default=1000, help="first road seed, >= 0")
    ev.add_argument("--metric-convention", choices=("H2", "psd_ratio_squared"), default="H2",
                    help="reading of |F|^2 in the paper's metrics")
    ev.add_argument("--json", metavar="FILE",
                    help="write per-episode records (with provenance) to this file (strict JSON: NaN -> null); "
                         "checked for writability before the evaluation")
    ev.add_argument("--trust-pickle", action="store_true",
                    help="also load SB3 .zip / vecnormalize.pkl agents (UNPICKLES them: they can run code; "
                         "only for files you trust); default: weights-only agents (NAME.json, a directory "
                         "with policy.json)")
    ev.set_defaults(func=_evaluate)
    _add_train(sub)
    _add_sweep(sub)
    _add_leaderboard(sub)
    _add_baselines(sub)
    _add_site(sub)
    return p


def _add_site(sub) -> None:
    """``aero-bench site``: options and work live in :mod:`aero_bench.site.command`."""
    from aero_bench.site.command import add_arguments, run

    st = sub.add_parser("site", help="build the static site (docs, reference, leaderboard, examples) into --out",
                        formatter_class=_HelpFormatter)
    add_arguments(st)
    st.set_defaults(func=run)


def _add_train(sub) -> None:
    """``aero-bench train``: options and work live in :mod:`agents.train` (SB3 is imported only when it runs)."""
    from agents.train import add_arguments, run_cli

    tr = sub.add_parser("train", help="train a PPO/SAC/TD3 agent from an rl_zoo3-format config (agents/train.py)",
                        formatter_class=_HelpFormatter)
    add_arguments(tr)
    tr.set_defaults(func=run_cli)


def _add_sweep(sub) -> None:
    """``aero-bench sweep``: options and work live in :mod:`aero_bench.scale.sweep` (Ray is imported when it runs)."""
    from aero_bench.scale.sweep import add_arguments, run_cli

    sw = sub.add_parser("sweep", help="a hyperparameter sweep on Ray Tune: every trial an aero-bench train run "
                                      "(needs the 'scale' extra; docs/scale.md)", formatter_class=_HelpFormatter)
    add_arguments(sw)
    sw.set_defaults(func=run_cli)


def _add_leaderboard(sub) -> None:
    """``aero-bench leaderboard``: options and work live in :mod:`aero_bench.leaderboard.command`."""
    from aero_bench.leaderboard.command import add_arguments, run

    lb = sub.add_parser("leaderboard",
                        help="every policy on the fixed suite: tables, CIs, figures (docs/leaderboard.md)",
                        formatter_class=_HelpFormatter)
    add_arguments(lb)
    lb.set_defaults(func=run)


def _add_baselines(sub) -> None:
    """``aero-bench synthesize`` and ``aero-bench figures`` (issue 3, :mod:`baselines`)."""
    sy = sub.add_parser("synthesize", help="re-synthesise the stored H-infinity controllers (needs slycot)",
                        formatter_class=_HelpFormatter)
    sy.add_argument("--design", action="append", type=_design_name,
                    help="design name of baselines.hinf, e.g. hinf-paper (repeatable); default: all")
    sy.add_argument("--check", action="store_true", help="compare a fresh synthesis with the stored files")

    def run_synth(args: argparse.Namespace) -> int:
        from baselines.synthesize import run

        return run(args.design, args.check)

    sy.set_defaults(func=run_synth)
    fg = sub.add_parser("figures", help="the paper's analysis figures + docs/baselines.md (classical baselines)",
                        formatter_class=_HelpFormatter)
    fg.add_argument("--seeds", type=_positive_int, default=5, help="number of road seeds")
    fg.add_argument("--first-seed", type=_seed_int, default=1000, help="first road seed, >= 0")
    fg.add_argument("--duration-s", type=float, default=60.0, help="episode length per seed, s")
    fg.add_argument("--out", default=FIGURES_OUT,
                    help=f"directory to write figures/ and baselines.md into (default ./{FIGURES_OUT}, under the "
                         "working directory; --out docs from the repository root refreshes the tracked docs)")

    def run_figs(args: argparse.Namespace) -> int:
        from baselines.figures import main as figures_main

        return figures_main(["--seeds", str(args.seeds), "--first-seed", str(args.first_seed),
                             "--duration-s", str(args.duration_s), "--out", args.out])

    fg.set_defaults(func=run_figs)


def check_outputs(args: argparse.Namespace) -> None:
    """Refuse (ValueError naming the option and path) an output that cannot be written, before any work."""
    from aero_env.provenance import check_writable_dir, check_writable_file

    cmd = getattr(args, "command", None)
    if cmd == "evaluate" and args.json:
        check_writable_file(args.json, "--json")
    elif cmd == "leaderboard":
        from aero_bench.leaderboard.pipeline import default_out

        check_writable_dir(args.out if args.out is not None else default_out(args.quick),
                           "--out" if args.out is not None else "output directory (default of --out)")
        if args.publish is not None:
            check_writable_dir(args.publish, "--publish")
    elif cmd in ("figures", "site"):
        check_writable_dir(args.out, "--out")
    elif cmd == "train" and (args.run_dir or args.resume):
        check_writable_dir(args.resume or args.run_dir, "--resume" if args.resume else "--run-dir")
    elif cmd == "sweep":
        from aero_bench.scale.sweep import default_out as sweep_out

        check_writable_dir(args.out if args.out is not None else sweep_out(args.config),
                           "--out" if args.out is not None else "output directory (default of --out)")


def interrupted_message(args: argparse.Namespace | None, exc: KeyboardInterrupt, argv: Sequence[str]) -> str:
    """The one line printed on SIGINT: what happened to the outputs and how to resume."""
    cmd = getattr(args, "command", None)
    if cmd is None:
        return "aero-bench: interrupted before any work started"
    if exc.args and isinstance(exc.args[0], str) and "resume" in exc.args[0]:
        return f"aero-bench {cmd}: interrupted; {exc.args[0]}"
    again = shlex.join(["aero-bench", *argv])
    if cmd == "leaderboard":
        return (f"aero-bench leaderboard: interrupted; finished (policy, condition) evaluations are cached: "
                f"resume with the same command ({again})")
    if cmd == "sweep":
        again = again if "--resume" in argv else f"{again} --resume"
        return (f"aero-bench sweep: interrupted; finished trials are kept and the others continue from their "
                f"checkpoints: resume with {again}")
    if cmd == "train":
        return ("aero-bench train: interrupted; resume with aero-bench train --resume RUN_DIR "
                "(the run directory printed at the start)")
    return f"aero-bench {cmd}: interrupted; nothing was written; run it again ({again})"


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``aero-bench`` with ``argv`` (default ``sys.argv[1:]``); return the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = None
    try:
        with interrupts_never_lost():  # a Ctrl-C while numba compiles is not dropped
            args = build_parser().parse_args(argv)
            args.argv = argv
            check_outputs(args)
            return args.func(args)
    except KeyboardInterrupt as exc:  # SIGINT: one line, no traceback
        print(interrupted_message(args, exc, argv), file=sys.stderr)
        return 130
    except (ValueError, TypeError, KeyError, ImportError) as exc:  # bad input, or a missing optional package
        print(f"aero-bench: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
