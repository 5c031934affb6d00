"""Running the suite: one :func:`aero_env.evaluation.evaluate_policy` call per (policy, condition)
with all of its missing seeds, unless the cache already holds them."""

from __future__ import annotations

import datetime as _dt
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aero_env.evaluation import evaluate_policy
from aero_env.provenance import git_commit

from aero_bench.leaderboard.cache import HASH_KEY, CacheRead, cache_path, read_cache, write_cache
from aero_bench.leaderboard.entries import Entry
from aero_bench.leaderboard.fingerprint import code_fingerprint
from aero_bench.leaderboard.suite import Condition, Suite


@dataclass
class RunStats:
    """What a run did: computed and cached (policy, condition) pairs, failures, seconds per policy."""

    computed: list[tuple[str, str]] = field(default_factory=list)  # (policy, condition) evaluated
    cached: list[tuple[str, str]] = field(default_factory=list)  # fully served from cache
    failed: dict[str, str] = field(default_factory=dict)  # policy -> error
    seconds: dict[str, float] = field(default_factory=dict)
    recomputed: list[str] = field(default_factory=list)  # cache records that failed verification, and why
    tasks: list[dict[str, Any]] = field(default_factory=list)  # sharded runs: one row per task (its cost)


#: BLAS threads of an evaluation.  The full car's model build depends on OpenBLAS's thread count (the
#: same road seed gives another realisation with 1 thread than with 2: ``AeroFullCar-v0``'s observations
#: differ from the first steps; the quarter car's do not), and that count is the machine's core count by
#: default but 1 in a Ray worker; one thread everywhere makes a leaderboard record the same on every
#: machine and in both the serial and the sharded run.
BLAS_THREADS = 1


@dataclass(frozen=True)
class Stamp:
    """Provenance added to every computed record."""

    commit: str | None
    fingerprint: str


def compute_condition(entry: Entry, cond: Condition, kw: dict[str, Any], missing: list[int],
                      stamp: Stamp) -> list[dict[str, Any]]:
    """Evaluate ``entry`` on ``cond`` for the ``missing`` seeds (building the policy and the environment with
    :data:`BLAS_THREADS` BLAS threads); records with their provenance."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=BLAS_THREADS, user_api="blas"):
        new = evaluate_policy(entry.build(kw), missing, kw, policy_name=entry.name)
    now = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    for r in new:
        r.update({"condition_id": cond.id, "policy_id": entry.policy_id, "policy_kind": entry.kind,
                  "policy_file_sha256": entry.file_sha256, "policy_path": entry.path,
                  "observation": entry.observation, "duration_s": kw["duration_s"],
                  "batch_seeds": f"{missing[0]}..{missing[-1]} ({len(missing)})",
                  "computed_commit": stamp.commit, "code_fingerprint": stamp.fingerprint, "computed_at": now})
    return new


@dataclass
class Pending:
    """One (policy, condition) of a run before its evaluation: what the cache holds and which seeds miss.

    Attributes
    ----------
    entry, cond : Entry, Condition
    kw : dict
        The environment keywords of the evaluation.
    path : Path
        Its cache file.
    have : dict
        Verified cached records by ``str(seed)`` (empty when a record failed verification).
    missing : list of int
        The suite's seeds to compute, in the suite's order (one batch).
    rewrite : bool
        Whether the cache file must be written even when nothing is missing (a record failed verification).
    """

    entry: Entry
    cond: Condition
    kw: dict[str, Any]
    path: Path
    have: dict[str, dict[str, Any]]
    missing: list[int]
    rewrite: bool


def plan_condition(entry: Entry, cond: Condition, suite: Suite, out_dir: Path, quick: bool, use_cache: bool,
                   problems: list[str]) -> Pending:
    """Read the cache of ``entry`` on ``cond``: the :class:`Pending` evaluation.

    When a cached record fails verification (:func:`read_cache`) every seed of the condition is
    recomputed, in one batch as in a clean run (a stochastic policy's draws depend on the batch),
    and why is appended to ``problems``.
    """
    kw = suite.env_kwargs(cond, quick, entry.observation)
    path = cache_path(out_dir, entry, cond, kw)
    got = read_cache(path, entry, cond, kw) if use_cache else CacheRead()
    problems += [f"{p}: recomputed (all seeds of {entry.name} on {cond.id})" for p in got.problems]
    have = {} if got.problems else got.records
    missing = [s for s in suite.seeds(quick) if str(s) not in have]
    return Pending(entry, cond, kw, path, have, missing, bool(got.problems))


def store_condition(job: Pending, new: list[dict[str, Any]]) -> None:
    """Merge the computed records ``new`` of ``job`` and write its cache file (when anything changed)."""
    for r in new:
        job.have[str(r["seed"])] = r
    if job.missing or job.rewrite:
        write_cache(job.path, job.entry, job.cond, job.kw, job.have)


def condition_records(job: Pending, seeds: Sequence[int]) -> list[dict[str, Any]]:
    """The records of every suite seed of a stored ``job`` (policy name, derived numbers, no hash)."""
    return [with_derived({**_without_hash(job.have[str(s)]), "policy": job.entry.name}) for s in seeds]


def _run_condition(entry: Entry, cond: Condition, suite: Suite, out_dir: Path, quick: bool, use_cache: bool,
                   stamp: Stamp, problems: list[str]) -> tuple[list[dict[str, Any]], bool]:
    """(records of every suite seed for ``entry`` on ``cond``, whether anything was computed)."""
    job = plan_condition(entry, cond, suite, out_dir, quick, use_cache, problems)
    store_condition(job, compute_condition(entry, cond, job.kw, job.missing, stamp) if job.missing else [])
    return condition_records(job, suite.seeds(quick)), bool(job.missing)


def _without_hash(record: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in record.items() if k != HASH_KEY}


#: The corners of a full-car record's prefixed metrics (``fl_road_holding_improvement_pct`` ...).
CORNERS = ("fl", "fr", "rl", "rr")
#: The derived key: the road-holding improvement averaged over the four corners (full car only).
CORNER_MEAN_RH = "corner_mean_road_holding_improvement_pct"


def with_derived(record: dict[str, Any]) -> dict[str, Any]:
    """``record`` with the reported numbers derived from its metrics (not cached: computed on reading):
    :data:`CORNER_MEAN_RH` when it holds every corner's road-holding improvement (the full car)."""
    vals = [record.get(f"{c}_road_holding_improvement_pct") for c in CORNERS]
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        record[CORNER_MEAN_RH] = float(sum(vals)) / len(vals)
    return record


def run_suite(suite: Suite, entries: Sequence[Entry], out_dir: str | os.PathLike, quick: bool = False,
              use_cache: bool = True, log: Callable[[str], None] = print) -> tuple[list[dict[str, Any]], RunStats]:
    """Evaluate every (policy, condition) not in the cache; return all per-episode records.

    A policy that fails (cannot be built, refuses the environment, raises) is reported in
    ``RunStats.failed`` and left out; the others go on.  Cached records that fail verification
    are recomputed and listed (with the reason) in ``RunStats.recomputed``.
    """
    out_dir = Path(out_dir)
    n_seeds = len(suite.seeds(quick))
    stamp = Stamp(git_commit(), code_fingerprint())
    records: list[dict[str, Any]] = []
    stats = RunStats()
    for entry in entries:
        t0 = time.perf_counter()
        mine: list[dict[str, Any]] = []
        n_comp = 0
        try:
            for cond in suite.conditions:
                recs, computed = _run_condition(entry, cond, suite, out_dir, quick, use_cache, stamp,
                                                stats.recomputed)
                (stats.computed if computed else stats.cached).append((entry.name, cond.id))
                n_comp += computed
                mine += recs
        except Exception as exc:  # noqa: BLE001  (one broken policy must not sink the leaderboard)
            stats.failed[entry.name] = f"{type(exc).__name__}: {exc}"
            log(f"  {entry.name}: FAILED ({type(exc).__name__}: {exc}); left out")
            continue
        dt = time.perf_counter() - t0
        stats.seconds[entry.name] = dt
        records += mine
        log(f"  {entry.name}: {len(suite.conditions)} conditions x {n_seeds} seeds "
            f"({n_comp} computed, {len(suite.conditions) - n_comp} cached) {dt:.1f} s")
    return records, stats
