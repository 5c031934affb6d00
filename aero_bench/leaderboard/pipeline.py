"""The leaderboard run: resolve the policies, run the suite (with the cache), aggregate, write."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from aero_bench.leaderboard.aggregate import aggregate
from aero_bench.leaderboard.entries import resolve_policies
from aero_bench.leaderboard.markdown import render_markdown
from aero_bench.leaderboard.report import provenance_record, write_outputs
from aero_bench.leaderboard.runner import run_suite
from aero_bench.leaderboard.suite import Suite, load_suite

#: Default output directories, relative to the working directory (``--quick`` never overwrites the real one).
DEFAULT_OUT = Path("results") / "leaderboard"
DEFAULT_OUT_QUICK = Path("results") / "leaderboard-quick"


def default_out(quick: bool) -> Path:
    """``./results/leaderboard`` (``./results/leaderboard-quick`` with ``quick``)."""
    return DEFAULT_OUT_QUICK if quick else DEFAULT_OUT


def run_leaderboard(suite: str | os.PathLike | Suite | None = None, policies: Sequence[str] = (),
                    out: str | os.PathLike | None = None, quick: bool = False, trust_pickle: bool = False,
                    only: bool = False, use_cache: bool = True, include_shipped: bool = True,
                    log: Callable[[str], None] = print) -> dict[str, Any]:
    """Resolve, run (with the cache), aggregate and write everything; return a result dict.

    Parameters
    ----------
    suite : path, Suite or None
        The suite (default: the built-in ``suite_v1.yml``).
    policies : sequence of str
        Extra policies: known names, shipped agent names or weights-only agent files.
    out : path, optional
        Output directory (default :func:`default_out`, relative to the working directory).
    quick, trust_pickle, only, use_cache, include_shipped : bool
        See ``aero-bench leaderboard --help``.
    log : callable
        Receives every progress line.

    Returns
    -------
    dict
        ``summary``, ``records``, ``stats``, ``entries``, ``markdown``, ``out_dir``, ``suite``,
        ``wall_s``, ``notes``.
    """
    t0 = time.perf_counter()
    su = suite if isinstance(suite, Suite) else load_suite(suite)
    out_dir = Path(out) if out is not None else default_out(quick)
    notes: list[str] = []
    entries = resolve_policies(policies, trust_pickle=trust_pickle, only=only, include_shipped=include_shipped,
                               reference=su.reference_policy, notes=notes)
    seeds = su.seeds(quick)
    log(f"leaderboard: suite {su.name} v{su.version}{' (quick)' if quick else ''}: {len(entries)} policies x "
        f"{len(su.conditions)} conditions x {len(seeds)} seeds x {su.duration_s(quick):g} s -> {out_dir}")
    for n in notes:
        log(f"  note: {n}")
    records, stats = run_suite(su, entries, out_dir, quick=quick, use_cache=use_cache, log=log)
    for n in stats.recomputed:  # cache records that failed verification: said in the output
        log(f"  note: {n}")
    notes += stats.recomputed
    ok = [e for e in entries if e.name not in stats.failed]
    summary = aggregate(records, su, [e.name for e in ok], seeds, notes)
    for r in records:
        r.update({"suite_version": su.version, "suite_hash": su.content_hash, "quick": quick})
    wall = time.perf_counter() - t0
    md, printed = render_markdown(summary, su, {e.name: e for e in ok}, quick, notes, stats, wall)
    prov = provenance_record(su, entries, quick, stats, notes, wall)
    focus = [e.name for e in entries if e.kind in ("builtin", "shipped", "file")]
    written = write_outputs(out_dir, md, records, prov, summary, su, focus, log=log)
    log("")
    log(printed)
    log(f"\nwrote {out_dir}/{written[0]} (per-policy Tables V-VII), {', '.join(written[1:])}")
    return {"summary": summary, "records": records, "stats": stats, "entries": entries, "markdown": md,
            "out_dir": out_dir, "suite": su, "wall_s": wall, "notes": notes}
