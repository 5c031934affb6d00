"""``aero-bench site``: its options and its run (:func:`aero_bench.site.build_site`)."""

from __future__ import annotations

import argparse

#: The default output directory, relative to the working directory.
DEFAULT_OUT = "results/site"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``site`` subcommand's options."""
    p.add_argument("--out", default=DEFAULT_OUT, help="output directory (open OUT/index.html)")
    p.add_argument("--repo", help="the repository checkout to build from (default: the working directory)")
    p.add_argument("--results", metavar="FILE",
                   help="a published leaderboard JSON (default: the latest docs/results/leaderboard_v<N>.json)")


def run(args: argparse.Namespace) -> int:
    """Build the site for parsed ``args``; 0 on success (a bad input raises ValueError: exit code 2)."""
    from aero_bench.site import build_site

    build_site(args.out, repo=args.repo, results=args.results)
    return 0
