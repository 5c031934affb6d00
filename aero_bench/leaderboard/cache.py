"""The per-(policy, condition) cache of per-seed records, verified on every read.

One JSON per (policy id, condition key) under ``OUT/cache/<policy id>/``: the *condition key*
is the condition id + a hash of the complete environment keywords.  A file is used only when
its format, policy id, condition and environment keywords match, and each of its records only
when it passes :func:`record_problem` (see ``docs/leaderboard.md``): the keys of a record, finite
numbers, the seed, condition, policy and environment it claims equal to the request, and its
content hash (``record_sha256``, written with the record).  Whatever fails is recomputed and
said so (:attr:`CacheRead.problems` become notes of the leaderboard).  The hash detects edited,
truncated or corrupted records; it is not a signature (anyone who can write the cache can
recompute it).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aero_env.provenance import atomic_write_json

from aero_bench.leaderboard.entries import Entry
from aero_bench.leaderboard.suite import Condition

#: 2: every record carries its content hash ``record_sha256``; 3: ``power_rms_w`` over every physics
#: sample (not the control instants); 4: evaluations with one BLAS thread (``runner.BLAS_THREADS``: the
#: full car's numbers depended on the thread count).  Files of an older format are recomputed.
CACHE_FORMAT = 4
HASH_KEY = "record_sha256"
#: Numbers every record must hold, finite (what the leaderboard aggregates and reports).
REQUIRED_NUMBERS = ("J_RH", "J_C", "road_holding_improvement_pct", "comfort_improvement_pct", "power_rms_w",
                    "alpha_saturation_fraction", "mean_reward")
#: Environment keywords a record states and that must equal the request's.
ENV_FIELDS = ("speed_kmh", "iri", "airfoil_area", "control_hz", "duration_s", "metric_convention")


@dataclass
class CacheRead:
    """The verified records of a cache file by seed (``str(seed)``) and what was wrong with the rest."""

    records: dict[str, dict[str, Any]] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)


def env_key(env_kwargs: dict[str, Any]) -> str:
    """12 hex digits of the sha256 of the canonical JSON of the environment keywords."""
    return hashlib.sha256(json.dumps(env_kwargs, sort_keys=True).encode()).hexdigest()[:12]


def cache_path(out_dir: str | Path, entry: Entry, cond: Condition, env_kwargs: dict[str, Any]) -> Path:
    """``OUT/cache/<policy id>/<condition id>-<env key>.json``."""
    return Path(out_dir) / "cache" / entry.policy_id / f"{cond.id}-{env_key(env_kwargs)}.json"


def record_hash(record: dict[str, Any]) -> str:
    """sha256 of the canonical JSON of ``record`` without its ``record_sha256``."""
    body = {k: v for k, v in record.items() if k != HASH_KEY}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _number_problem(record: dict[str, Any]) -> str | None:
    """The first missing or non-finite number of ``record``, or None."""
    for k in REQUIRED_NUMBERS:
        v = record.get(k)
        if k not in record:
            return f"missing key {k!r}"
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return f"{k} is not a number ({v!r})"
    for k, v in record.items():
        if isinstance(v, float) and not math.isfinite(v):
            return f"{k} is not finite ({v!r})"
    return None


def _claim_problem(record: dict[str, Any], seed: str, entry: Entry, cond: Condition,
                   env_kwargs: dict[str, Any]) -> str | None:
    """The first thing ``record`` claims (seed, condition, policy, environment) that is not the request, or None."""
    claims = {"seed": int(seed), "condition_id": cond.id, "policy_id": entry.policy_id,
              "observation": entry.observation, "env_id": entry.env_id}
    for k in ENV_FIELDS:
        if k in env_kwargs and not (k == "iri" and record.get("road_model", "shaped") != "shaped"):
            claims[k] = env_kwargs[k]
    for k, want in claims.items():
        if k not in record:
            return f"missing key {k!r}"
        if isinstance(record[k], bool) or record[k] != want:
            return f"{k} is {record[k]!r}, the request is {want!r}"
    return None


def record_problem(record: Any, seed: str, entry: Entry, cond: Condition, env_kwargs: dict[str, Any]) -> str | None:
    """Why the cached ``record`` under ``seed`` cannot be used for this request, or None if it can."""
    if not isinstance(record, dict):
        return f"not a JSON object ({type(record).__name__})"
    if not seed.lstrip("-").isdigit():
        return f"seed key {seed!r} is not an integer"
    problem = _number_problem(record) or _claim_problem(record, seed, entry, cond, env_kwargs)
    if problem:
        return problem
    if record.get(HASH_KEY) != record_hash(record):
        return ("no content hash" if HASH_KEY not in record
                else "content hash mismatch (the record was changed after it was written)")
    return None


def _load(path: Path) -> tuple[Any, str | None]:
    """(the parsed file, None) or (None, why it cannot be parsed)."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        return None, f"unreadable ({exc.strerror or exc})"
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        return None, f"not UTF-8 ({exc.reason} at byte {exc.start})"
    try:
        return json.loads(text), None
    except json.JSONDecodeError as exc:
        return None, f"malformed JSON ({exc.msg} at line {exc.lineno} column {exc.colno})"


def _header_problem(data: Any, entry: Entry, cond: Condition, env_kwargs: dict[str, Any]) -> str | None:
    """Why the file (as a whole) is not for this request, or None."""
    if not isinstance(data, dict):
        return "not a JSON object"
    if data.get("cache_format") != CACHE_FORMAT:
        return f"cache format {data.get('cache_format')!r}, this version writes {CACHE_FORMAT}"
    for k, want in (("policy_id", entry.policy_id), ("condition_id", cond.id), ("env_kwargs", env_kwargs)):
        if data.get(k) != want:
            return f"{k} is {data.get(k)!r}, the request is {want!r}"
    if not isinstance(data.get("records"), dict):
        return "no 'records' object"
    return None


def read_cache(path: Path, entry: Entry, cond: Condition, env_kwargs: dict[str, Any]) -> CacheRead:
    """The verified cached records by seed; each record or file that fails verification is a problem.

    An absent file is no problem (nothing cached).  Problems name the file (and the seed) and
    the reason; their records are left out, so the caller recomputes them.
    """
    out = CacheRead()
    if not path.exists():
        return out
    data, problem = _load(path)
    problem = problem or _header_problem(data, entry, cond, env_kwargs)
    if problem:
        out.problems.append(f"cache file {path}: {problem}")
        return out
    for seed, rec in data["records"].items():
        problem = record_problem(rec, seed, entry, cond, env_kwargs)
        if problem:
            out.problems.append(f"cache file {path}, seed {seed}: {problem}")
        else:
            out.records[seed] = rec
    return out


def _hashed(record: dict[str, Any]) -> dict[str, Any]:
    """``record`` as it reads back from JSON (numpy scalars converted), with its content hash."""
    from aero_env.provenance import dumps_strict

    rec = json.loads(dumps_strict({k: v for k, v in record.items() if k != HASH_KEY}))
    rec[HASH_KEY] = record_hash(rec)
    return rec


def write_cache(path: Path, entry: Entry, cond: Condition, env_kwargs: dict[str, Any],
                records: dict[str, dict[str, Any]]) -> None:
    """Write the records of (``entry``, ``cond``) atomically, each with its content hash."""
    atomic_write_json(path, {
        "cache_format": CACHE_FORMAT, "policy": entry.name, "policy_id": entry.policy_id,
        "condition_id": cond.id, "env_kwargs": env_kwargs,
        "records": {s: _hashed(r) for s, r in records.items()},
    })
