"""The leaderboard run: resolve the policies, run the suite (with the cache), aggregate, write.

A suite of several vehicles (suite v2) runs each vehicle on its own (:func:`_run_vehicle`: the
entries that run on it, :func:`entries.vehicle_entries`) and writes one report with a section per
vehicle (:func:`markdown.render_vehicles`, :func:`report.write_vehicle_outputs`)."""

from __future__ import annotations

import functools
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aero_bench.leaderboard.aggregate import aggregate
from aero_bench.leaderboard.entries import Entry, resolve_policies, vehicle_entries
from aero_bench.leaderboard.markdown import render_markdown, render_vehicles
from aero_bench.leaderboard.paper import tables_label
from aero_bench.leaderboard.publish import publish_outputs
from aero_bench.leaderboard.report import provenance_record, write_outputs, write_vehicle_outputs
from aero_bench.leaderboard.runner import RunStats, run_suite
from aero_bench.leaderboard.suite import Suite, Vehicle, load_suite

#: Default output directories, relative to the working directory (``--quick`` never overwrites the real one;
#: a registered suite of another version than 1 gets its own: ``results/leaderboard-v2``).
DEFAULT_OUT = Path("results") / "leaderboard"
DEFAULT_OUT_QUICK = Path("results") / "leaderboard-quick"


def default_out(quick: bool, suite: Suite | None = None) -> Path:
    """``./results/leaderboard`` (``./results/leaderboard-quick`` with ``quick``); for a registered suite
    of version N != 1, ``./results/leaderboard-vN`` (``-vN-quick``)."""
    if suite is not None and suite.registered and suite.version != 1:
        return Path("results") / f"leaderboard-v{suite.version}{'-quick' if quick else ''}"
    return DEFAULT_OUT_QUICK if quick else DEFAULT_OUT


@dataclass
class VehicleRun:
    """One vehicle's part of a run: its one-vehicle suite, entries, records, statistics and summary."""

    vehicle: Vehicle
    suite: Suite
    entries: dict[str, Entry]
    records: list[dict[str, Any]]
    stats: RunStats
    summary: dict[str, Any]
    notes: list[str]
    focus: list[str] = field(default_factory=list)


def _run_vehicle(vehicle: Vehicle, view: Suite, entries: Sequence[Entry], out_dir: Path, quick: bool,
                 use_cache: bool, notes: list[str], log: Callable[[str], None],
                 runner: Callable = run_suite) -> VehicleRun:
    """Run ``view`` (one vehicle) for the entries that run on it; its notes are appended to ``notes``.
    ``runner``: :func:`run_suite` (serial) or the sharded one (``--ray``), same signature."""
    ventries = vehicle_entries(entries, vehicle.env_id, notes)
    records, stats = runner(view, ventries, out_dir, quick=quick, use_cache=use_cache, log=log)
    for n in stats.recomputed:  # cache records that failed verification: said in the output
        log(f"  note: {n}")
    notes += stats.recomputed
    ok = [e for e in ventries if e.name not in stats.failed]
    summary = aggregate(records, view, [e.name for e in ok], view.seeds(quick), notes,
                        unrealisable=[e.name for e in ok if not e.realisable])
    for r in records:
        r.update({"suite_version": view.version, "suite_hash": view.content_hash, "quick": quick})
    focus = [e.name for e in ventries if e.env_id == vehicle.env_id]
    return VehicleRun(vehicle, view, {e.name: e for e in ok}, records, stats, summary, notes, focus)


def _merged(runs: Sequence[VehicleRun]) -> RunStats:
    """The run's statistics over all vehicles (a failure is named ``policy on vehicle``)."""
    out = RunStats()
    for r in runs:
        out.computed += [(f"{p} on {r.vehicle.id}", c) for p, c in r.stats.computed]
        out.cached += [(f"{p} on {r.vehicle.id}", c) for p, c in r.stats.cached]
        out.failed.update({f"{p} on {r.vehicle.id}": e for p, e in r.stats.failed.items()})
        out.seconds.update({f"{p} on {r.vehicle.id}": t for p, t in r.stats.seconds.items()})
        out.recomputed += r.stats.recomputed
        out.tasks += [{**t, "vehicle": r.vehicle.id} for t in r.stats.tasks]
    return out


def run_leaderboard(suite: str | os.PathLike | Suite | None = None, policies: Sequence[str] = (),
                    out: str | os.PathLike | None = None, quick: bool = False, trust_pickle: bool = False,
                    only: bool = False, use_cache: bool = True, include_shipped: bool = True,
                    publish: str | os.PathLike | None = None, log: Callable[[str], None] = print,
                    ray: bool = False, address: str | None = None) -> dict[str, Any]:
    """Resolve, run (with the cache), aggregate and write everything; return a result dict.

    Parameters
    ----------
    suite : path, name, Suite or None
        The suite (default: the built-in ``suite_v1.yml``; ``"v2"``: the built-in ``suite_v2.yml``).
    policies : sequence of str
        Extra policies: known names, shipped agent names or weights-only agent files.
    out : path, optional
        Output directory (default :func:`default_out`, relative to the working directory).
    quick, trust_pickle, only, use_cache, include_shipped : bool
        See ``aero-bench leaderboard --help``.
    publish : path, optional
        Also copy the report, the figures and the summary (JSON) there under versioned names
        (:mod:`.publish`; ``docs/results`` is where the site reads them).
    log : callable
        Receives every progress line.
    ray : bool
        Run the (policy, condition) evaluations as Ray tasks (:mod:`aero_bench.scale.shards`: the same
        records and cache); needs the ``scale`` extra.
    address : str, optional
        With ``ray``: the cluster to join (default: a local instance sized to this machine).

    Returns
    -------
    dict
        ``summary``, ``records``, ``stats``, ``entries``, ``markdown``, ``out_dir``, ``suite``,
        ``wall_s``, ``notes``; for a suite of several vehicles also ``vehicles`` (id ->
        :class:`VehicleRun`), with ``summary`` then ``{vehicle id: summary}`` and ``stats`` merged.
    """
    if address is not None and not ray:
        raise ValueError(f"--address {address!r} joins a Ray cluster: it needs --ray")
    if ray:
        from aero_bench.scale.cluster import require_ray

        require_ray("aero-bench leaderboard --ray")  # before any work
    t0 = time.perf_counter()
    su = suite if isinstance(suite, Suite) else load_suite(suite)
    out_dir = Path(out) if out is not None else default_out(quick, su)
    notes: list[str] = []
    from aero_bench.registry import known_policies

    # with --only, every vehicle's reference too (a vehicle may name its own)
    refs = [v.reference_policy for v in su.vehicles if only and v.reference_policy != su.reference_policy
            and v.reference_policy in known_policies()]
    entries = resolve_policies([*policies, *refs], trust_pickle=trust_pickle, only=only,
                               include_shipped=include_shipped, reference=su.reference_policy, notes=notes,
                               references=su.references)
    seeds = su.seeds(quick)
    n_cond = sum(len(v.conditions) for v in su.vehicles)
    what = f"{len(su.vehicles)} vehicles, " if su.multi_vehicle else ""
    log(f"leaderboard: suite {su.name} v{su.version}{' (quick)' if quick else ''}: {len(entries)} policies x "
        f"{what}{n_cond} conditions x {len(seeds)} seeds x {su.duration_s(quick):g} s -> {out_dir}")
    for n in notes:
        log(f"  note: {n}")
    if not ray:
        return _run_and_write(su, entries, out_dir, quick, use_cache, notes, log, t0, run_suite, publish)
    from aero_bench.scale.cluster import ray_session
    from aero_bench.scale.shards import run_suite_ray

    with ray_session(address, "aero-bench leaderboard --ray") as ray_mod:
        return _run_and_write(su, entries, out_dir, quick, use_cache, notes, log, t0,
                              functools.partial(run_suite_ray, ray=ray_mod), publish)


def _run_and_write(su: Suite, entries: Sequence[Entry], out_dir: Path, quick: bool, use_cache: bool,
                   notes: list[str], log: Callable[[str], None], t0: float, runner: Callable,
                   publish: str | os.PathLike | None = None) -> dict[str, Any]:
    """Run every vehicle of ``su`` with ``runner``, aggregate and write, and publish to ``publish`` if given
    (the result dict of :func:`run_leaderboard`)."""
    if not su.multi_vehicle:
        (vehicle, view), = su.views()
        r = _run_vehicle(vehicle, view, entries, out_dir, quick, use_cache, notes, log, runner)
        wall = time.perf_counter() - t0
        md, printed = render_markdown(r.summary, su, r.entries, quick, notes, r.stats, wall)
        prov = provenance_record(su, entries, quick, r.stats, notes, wall)
        written = write_outputs(out_dir, md, r.records, prov, r.summary, su, r.focus, log=log)
        log("")
        log(printed)
        log(f"\nwrote {out_dir}/{written[0]} (per-policy {_tables(su)}), {', '.join(written[1:])}")
        if publish is not None:
            publish_outputs(out_dir, written, su, quick, publish, log=log)
        return {"summary": r.summary, "records": r.records, "stats": r.stats, "entries": entries, "markdown": md,
                "out_dir": out_dir, "suite": su, "wall_s": wall, "notes": notes}
    runs = []
    for vehicle, view in su.views():
        log(f" {vehicle.id} ({vehicle.env_id}): {len(view.conditions)} conditions")
        runs.append(_run_vehicle(vehicle, view, entries, out_dir, quick, use_cache, [], log, runner))
    records = [{**rec, "vehicle": r.vehicle.id} for r in runs for rec in r.records]
    stats = _merged(runs)
    all_notes = notes + [f"{r.vehicle.id}: {n}" for r in runs for n in r.notes]
    wall = time.perf_counter() - t0
    md, printed = render_vehicles(runs, su, quick, notes, wall)
    prov = provenance_record(su, entries, quick, stats, all_notes, wall)
    written = write_vehicle_outputs(out_dir, md, records, prov, runs, log=log)
    log("")
    log(printed)
    log(f"\nwrote {out_dir}/{written[0]} (per-policy {', '.join(_tables(v) for _, v in su.views())}), "
        f"{', '.join(written[1:])}")
    if publish is not None:
        publish_outputs(out_dir, written, su, quick, publish, log=log)
    return {"summary": {r.vehicle.id: r.summary for r in runs}, "records": records, "stats": stats,
            "entries": entries, "markdown": md, "out_dir": out_dir, "suite": su, "wall_s": wall,
            "notes": all_notes, "vehicles": {r.vehicle.id: r for r in runs}}


def _tables(suite: Suite) -> str:
    """``"Tables V-VII"`` of a one-vehicle suite (its tables' paper tables)."""
    return tables_label([t.paper_table for t in suite.tables]) or "tables"
