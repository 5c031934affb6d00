"""``aero-bench leaderboard``: its options and its run (:func:`aero_bench.leaderboard.run_leaderboard`)."""

from __future__ import annotations

import argparse

from aero_bench.leaderboard.pipeline import DEFAULT_OUT, DEFAULT_OUT_QUICK, run_leaderboard


def _known_names() -> str:
    from aero_bench.registry import known_policies

    return ", ".join(known_policies())


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``leaderboard`` subcommand's options."""
    p.add_argument("--suite", help="suite YAML, or a built-in suite's name: v1 (the default: the quarter car, "
                                   "Tables V-VII), v2 (the quarter car and the full car, Tables V-VII and II-IV), "
                                   "v3 (v2 + the mpc, clairvoyant and hinf-comfort references, headroom captured)")
    p.add_argument("--policy", action="extend", nargs="+", default=[], metavar="NAME_OR_PATH",
                   help=f"extra policy (repeatable): a known name ({_known_names()}) or a weights-only agent "
                        "NAME.json / a directory with policy.json")
    p.add_argument("--out", help=f"output directory (default ./{DEFAULT_OUT}/, with --quick ./{DEFAULT_OUT_QUICK}/; "
                                 "suite v2: ./results/leaderboard-v2[-quick]/)")
    p.add_argument("--quick", action="store_true", help="the suite's quick seeds/duration (same grid)")
    p.add_argument("--trust-pickle", action="store_true",
                   help="also load SB3 .zip agents (UNPICKLES them: they can run code; only for files you trust)")
    p.add_argument("--only", action="store_true",
                   help="evaluate only the --policy ones (plus passive and the reference policy)")
    p.add_argument("--no-cache", action="store_true", help="recompute everything (and overwrite the cache)")
    p.add_argument("--no-shipped", action="store_true", help="leave out the shipped agents")
    p.add_argument("--publish", metavar="DIR",
                   help="also copy the report, figures and summary JSON into DIR as leaderboard_v<N>.* "
                        "(docs/results from the repository root: what `aero-bench site` reads)")
    p.add_argument("--ray", action="store_true",
                   help="run the (policy, condition) evaluations as Ray tasks: the same records and cache as the "
                        "serial run (needs the 'scale' extra; docs/scale.md)")
    p.add_argument("--address", metavar="ADDR",
                   help="with --ray: join the Ray cluster at ADDR ('auto', HOST:6379, ray://HOST:10001); "
                        "default: a local instance sized to this machine")


def run(args: argparse.Namespace) -> int:
    """Run the leaderboard for parsed ``args``; exit code 1 if some policy failed, else 0."""
    res = run_leaderboard(suite=args.suite, policies=args.policy or [], out=args.out, quick=args.quick,
                          trust_pickle=args.trust_pickle, only=args.only, use_cache=not args.no_cache,
                          include_shipped=not args.no_shipped, publish=args.publish, ray=args.ray,
                          address=args.address)
    return 1 if res["stats"].failed else 0
