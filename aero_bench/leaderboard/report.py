"""The output files: ``leaderboard.md``, ``episodes.csv``, ``episodes.json``, ``summary.json`` and the PNGs.

Every file is written atomically (:mod:`aero_env.provenance`): an interrupted run never leaves a
half-written file.
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from aero_env.provenance import atomic_write_json, atomic_write_text, git_commit, package_versions

from aero_bench.leaderboard.entries import Entry
from aero_bench.leaderboard.fingerprint import code_fingerprint
from aero_bench.leaderboard.figures import matplotlib_available, score_figure, tradeoff_figure
from aero_bench.leaderboard.runner import RunStats
from aero_bench.leaderboard.suite import Suite

CACHE_RULE = ("reuse a record iff policy id (name + code fingerprint [+ agent file sha256]) and the "
              "complete environment keywords and the seed match, and the record verifies (keys, finite "
              "numbers, the seed/condition/policy/environment it claims, its content hash); a condition "
              "with a failing record is recomputed, with a note")


def csv_text(records: list[dict[str, Any]]) -> str:
    """The records as CSV: the provenance columns first, then every other key in order of appearance."""
    first = ["suite_version", "suite_hash", "quick", "policy", "policy_id", "policy_kind", "policy_file_sha256",
             "condition_id", "seed", "speed_kmh", "iri", "airfoil_area", "control_hz", "duration_s",
             "metric_convention", "observation"]
    if any("vehicle" in r for r in records):  # a suite of several vehicles
        first.insert(first.index("policy"), "vehicle")
    keys = list(first)
    for r in records:
        for k in r:
            if k not in keys:
                keys.append(k)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in records:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in keys})
    return buf.getvalue()


def provenance_record(suite: Suite, entries: Sequence[Entry], quick: bool, stats: RunStats,
                      notes: Sequence[str], wall_s: float) -> dict[str, Any]:
    """The provenance of a run: suite, versions, commit, fingerprint, command, policies, notes."""
    return {
        "suite": {"path": suite.path, "name": suite.name, "version": suite.version,
                  "content_hash": suite.content_hash, "registered": suite.registered, "seeds": suite.seeds(quick),
                  "duration_s": suite.duration_s(quick), "env": suite.env, "quick": quick,
                  **({"vehicles": {v.id: v.env_id for v in suite.vehicles}} if suite.multi_vehicle else {})},
        "metric_convention": suite.env.get("metric_convention", "H2"),
        "versions": package_versions(), "commit": git_commit(), "code_fingerprint": code_fingerprint(),
        "argv": list(sys.argv),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"), "wall_s": wall_s,
        "policies": {e.name: {"policy_id": e.policy_id, "kind": e.kind, "file_sha256": e.file_sha256,
                              "path": e.path, "observation": e.observation} for e in entries},
        "failed": stats.failed, "notes": list(suite.grade_notes(quick)) + list(notes),
        "cache_rule": CACHE_RULE,
    }


def write_outputs(out_dir: Path, markdown: str, records: list[dict[str, Any]], prov: dict[str, Any],
                  summary: dict[str, Any], suite: Suite, focus: Sequence[str],
                  log: Callable[[str], None] = print) -> list[str]:
    """Write every output file into ``out_dir``; return the names written.

    The figures need matplotlib; without it they are skipped with a logged note.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_dir / "leaderboard.md", markdown)
    atomic_write_text(out_dir / "episodes.csv", csv_text(records))
    atomic_write_json(out_dir / "episodes.json", {"provenance": prov, "episodes": records})
    atomic_write_json(out_dir / "summary.json", {"provenance": prov, "summary": summary})
    written = ["leaderboard.md", "episodes.csv", "episodes.json", "summary.json"]
    if not summary["policies"]:
        return written
    if not matplotlib_available():
        log("  note: figures skipped: matplotlib is not installed (pip install 'aero-env[plot]')")
        return written
    tradeoff_figure(summary, suite, out_dir / "tradeoff.png", focus=focus)
    score_figure(summary, out_dir / "score.png")
    return written + ["tradeoff.png", "score.png"]


def write_vehicle_outputs(out_dir: Path, markdown: str, records: list[dict[str, Any]], prov: dict[str, Any],
                          runs: Sequence[Any], log: Callable[[str], None] = print) -> list[str]:
    """:func:`write_outputs` for a suite of several vehicles (``runs``: :class:`pipeline.VehicleRun`):
    one ``leaderboard.md``, ``episodes.*`` with every vehicle's records (their ``vehicle``),
    ``summary.json`` with ``vehicles: {id: {env_id, summary}}``, and each vehicle's figures
    ``tradeoff_<id>.png``, ``score_<id>.png``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_dir / "leaderboard.md", markdown)
    atomic_write_text(out_dir / "episodes.csv", csv_text(records))
    atomic_write_json(out_dir / "episodes.json", {"provenance": prov, "episodes": records})
    atomic_write_json(out_dir / "summary.json", {"provenance": prov, "vehicles": {
        r.vehicle.id: {"env_id": r.vehicle.env_id, "summary": r.summary} for r in runs}})
    written = ["leaderboard.md", "episodes.csv", "episodes.json", "summary.json"]
    if not any(r.summary["policies"] for r in runs):
        return written
    if not matplotlib_available():
        log("  note: figures skipped: matplotlib is not installed (pip install 'aero-env[plot]')")
        return written
    for r in runs:
        if not r.summary["policies"]:
            continue
        tradeoff_figure(r.summary, r.suite, out_dir / f"tradeoff_{r.vehicle.id}.png", focus=r.focus)
        score_figure(r.summary, out_dir / f"score_{r.vehicle.id}.png",
                     title=f"Leaderboard score on {r.vehicle.env_id}, mean [95 % bootstrap CI]")
        written += [f"tradeoff_{r.vehicle.id}.png", f"score_{r.vehicle.id}.png"]
    return written
