"""The per-(policy, condition) cache of per-seed records.

One JSON per (policy id, condition key) under ``OUT/cache/<policy id>/``: the *condition key*
is the condition id + a hash of the complete environment keywords.  A file is used only when
its format, policy id and environment keywords match (see ``docs/leaderboard.md``).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from aero_env.provenance import atomic_write_json

from aero_bench.leaderboard.entries import Entry
from aero_bench.leaderboard.suite import Condition

CACHE_FORMAT = 1


def env_key(env_kwargs: dict[str, Any]) -> str:
    """12 hex digits of the sha256 of the canonical JSON of the environment keywords."""
    return hashlib.sha256(json.dumps(env_kwargs, sort_keys=True).encode()).hexdigest()[:12]


def cache_path(out_dir: str | Path, entry: Entry, cond: Condition, env_kwargs: dict[str, Any]) -> Path:
    """``OUT/cache/<policy id>/<condition id>-<env key>.json``."""
    return Path(out_dir) / "cache" / entry.policy_id / f"{cond.id}-{env_key(env_kwargs)}.json"


def read_cache(path: Path, entry: Entry, env_kwargs: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The cached records by seed (``str(seed)``); empty when absent, unreadable or for another key."""
    try:
        data = json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError, OSError):
        return {}
    if (not isinstance(data, dict) or data.get("cache_format") != CACHE_FORMAT
            or data.get("policy_id") != entry.policy_id or data.get("env_kwargs") != env_kwargs):
        return {}
    recs = data.get("records")
    return recs if isinstance(recs, dict) else {}


def write_cache(path: Path, entry: Entry, cond: Condition, env_kwargs: dict[str, Any],
                records: dict[str, dict[str, Any]]) -> None:
    """Write the records of (``entry``, ``cond``) atomically."""
    atomic_write_json(path, {
        "cache_format": CACHE_FORMAT, "policy": entry.name, "policy_id": entry.policy_id,
        "condition_id": cond.id, "env_kwargs": env_kwargs, "records": records,
    })
