"""``aero-bench leaderboard --ray``: the (policy, condition) evaluations as Ray tasks.

The driver reads the cache exactly as the serial run does (:func:`aero_bench.leaderboard.runner.plan_condition`),
submits one task per (policy, condition) with missing seeds (all of them in one batch, as the serial
run computes them: a stochastic policy's draws depend on the batch), and writes each task's records
into the same cache file the moment it returns (:func:`~aero_bench.leaderboard.runner.store_condition`).
The records are those of :func:`~aero_bench.leaderboard.runner.compute_condition`, the serial run's
function, so a sharded run gives the serial run's records bit for bit (apart from ``computed_at``,
the wall-clock time), an interrupted one resumes from the cache, and either kind of run continues the
other's cache.

A worker refuses to compute when its code fingerprint (:func:`~aero_bench.leaderboard.fingerprint.code_fingerprint`)
differs from the driver's (a cluster node with other code or package versions would write records
the cache would then attribute to the driver's code); it evaluates under the driver's
``AERO_ENV_BACKEND`` so the backend choice is the driver's too.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType
from typing import Any

from aero_env.provenance import git_commit

from aero_bench.leaderboard.entries import Entry
from aero_bench.leaderboard.fingerprint import code_fingerprint
from aero_bench.leaderboard.runner import (
    Pending,
    RunStats,
    Stamp,
    compute_condition,
    condition_records,
    plan_condition,
    store_condition,
)
from aero_bench.leaderboard.suite import Condition, Suite

BACKEND_VAR = "AERO_ENV_BACKEND"


@contextmanager
def _backend(value: str | None):
    """``AERO_ENV_BACKEND`` set to ``value`` (unset for None) for the block (workers are reused)."""
    old = os.environ.get(BACKEND_VAR)
    if value is None:
        os.environ.pop(BACKEND_VAR, None)
    else:
        os.environ[BACKEND_VAR] = value
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(BACKEND_VAR, None)
        else:
            os.environ[BACKEND_VAR] = old


def evaluate_task(entry: Entry, cond: Condition, kw: dict[str, Any], missing: list[int], stamp: Stamp,
                  backend: str | None) -> dict[str, Any]:
    """The body of one Ray task: :func:`compute_condition` on a worker.

    Returns
    -------
    dict
        ``records`` (None on failure), ``error`` (``"Type: message"`` as the serial run reports a
        failing policy, or None), ``fatal`` (a fingerprint mismatch: the run must stop), ``seconds``
        (the evaluation's wall time on the worker), ``host`` and ``pid``.
    """
    out: dict[str, Any] = {"records": None, "error": None, "fatal": None, "host": socket.gethostname(),
                           "pid": os.getpid()}
    t0 = time.perf_counter()
    mine = code_fingerprint()
    if mine != stamp.fingerprint:
        out["fatal"] = (f"worker on host {out['host']!r} has code fingerprint {mine[:12]}, the driver "
                        f"{stamp.fingerprint[:12]}: install the same aero-env commit and packages on every node "
                        "(docs/scale.md)")
        return out
    try:
        with _backend(backend):
            out["records"] = compute_condition(entry, cond, kw, missing, stamp)
    except Exception as exc:  # noqa: BLE001  (reported as the serial run reports a failing policy)
        out["error"] = f"{type(exc).__name__}: {exc}"
    out["seconds"] = time.perf_counter() - t0
    return out


def _submit(ray: ModuleType, jobs: dict[tuple[int, int], Pending], entries: Sequence[Entry],
            stamp: Stamp) -> dict[Any, tuple[int, int]]:
    """Submit a task per job with missing seeds; the task references -> job keys."""
    remote = ray.remote(num_cpus=1)(evaluate_task)
    refs = {i: ray.put(e) for i, e in enumerate(entries)}  # one copy of each policy in the object store
    backend = os.environ.get(BACKEND_VAR)
    return {remote.remote(refs[key[0]], job.cond, job.kw, job.missing, stamp, backend): key
            for key, job in jobs.items() if job.missing}


def _gather(ray: ModuleType, futures: dict[Any, tuple[int, int]], jobs: dict[tuple[int, int], Pending],
            stats: RunStats, log: Callable[[str], None]) -> dict[tuple[int, int], dict[str, Any]]:
    """Wait for the tasks; store each result in the cache as it arrives; the results by job key."""
    results: dict[tuple[int, int], dict[str, Any]] = {}
    pending = list(futures)
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            key = futures[done[0]]
            res = ray.get(done[0])
            if res["fatal"]:
                raise ValueError(res["fatal"])
            job = jobs[key]
            if res["error"] is None:
                store_condition(job, res["records"])
            results[key] = res
            stats.tasks.append({"policy": job.entry.name, "condition": job.cond.id, "seeds": len(job.missing),
                                "seconds": res["seconds"], "host": res["host"], "pid": res["pid"],
                                "error": res["error"]})
            log(f"  [{len(results)}/{len(futures)}] {job.entry.name} on {job.cond.id}: "
                f"{'FAILED' if res['error'] else f'{len(job.missing)} seeds'} in {res['seconds']:.1f} s "
                f"({res['host']} pid {res['pid']})")
    except BaseException:  # interrupted or a fatal task: what returned is cached, the rest is cancelled
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    return results


def run_suite_ray(suite: Suite, entries: Sequence[Entry], out_dir: str | os.PathLike, quick: bool = False,
                  use_cache: bool = True, log: Callable[[str], None] = print,
                  ray: ModuleType | None = None) -> tuple[list[dict[str, Any]], RunStats]:
    """:func:`aero_bench.leaderboard.runner.run_suite` with the evaluations as Ray tasks (same records,
    same cache, same statistics; ``RunStats.tasks`` adds one row per task with its cost).

    Parameters
    ----------
    ray : module
        The ``ray`` module, connected (:func:`aero_bench.scale.cluster.ray_session`).
    """
    if ray is None:
        raise ValueError("run_suite_ray needs a connected ray module (aero_bench.scale.cluster.ray_session)")
    out_dir = Path(out_dir)
    seeds = suite.seeds(quick)
    stamp = Stamp(git_commit(), code_fingerprint())
    stats = RunStats()
    jobs = {(i, j): plan_condition(e, c, suite, out_dir, quick, use_cache, stats.recomputed)
            for i, e in enumerate(entries) for j, c in enumerate(suite.conditions)}
    futures = _submit(ray, jobs, entries, stamp)
    log(f"  ray: {len(futures)} (policy, condition) tasks, {len(jobs) - len(futures)} served from the cache, "
        f"on {int(ray.cluster_resources().get('CPU', 0))} CPUs")
    results = _gather(ray, futures, jobs, stats, log)
    records: list[dict[str, Any]] = []
    for i, entry in enumerate(entries):
        keys = [(i, j) for j in range(len(suite.conditions))]
        errors = [results[k]["error"] for k in keys if k in results and results[k]["error"]]
        if errors:  # as the serial run: the policy's first failing condition, the policy left out
            stats.failed[entry.name] = errors[0]
            log(f"  {entry.name}: FAILED ({errors[0]}); left out")
            continue
        for k in keys:
            job = jobs[k]
            if k not in results:
                store_condition(job, [])
            (stats.computed if k in results else stats.cached).append((entry.name, job.cond.id))
            records += condition_records(job, seeds)
        n_comp = sum(k in results for k in keys)
        stats.seconds[entry.name] = sum(results[k]["seconds"] for k in keys if k in results)
        log(f"  {entry.name}: {len(keys)} conditions x {len(seeds)} seeds ({n_comp} computed, "
            f"{len(keys) - n_comp} cached) {stats.seconds[entry.name]:.1f} s of task time")
    return records, stats
