"""The leaderboard: every policy on one fixed, versioned suite, with honest statistics.

``aero-bench leaderboard [--suite FILE] [--policy NAME_OR_PATH ...] [--out DIR] [--quick]
[--trust-pickle] [--only] [--no-cache]`` (see ``docs/leaderboard.md``).

Pipeline
--------
1. :func:`load_suite` reads and validates the suite (``configs/suite_v1.yml`` by default): an
   unknown key, a wrong type or an impossible condition is a :class:`SuiteError` naming the
   field (``conditions[2].iri``).  The content hash (sha256 of the canonical JSON of the parsed
   file, ``description`` excluded) must equal :data:`SUITE_HASHES` ``[version]`` when the
   version is registered: a changed suite must change its version.  Unregistered versions run
   and are labelled so.
2. :func:`resolve_policies`: every name of ``baselines.policies.known_policies()``, the shipped
   agents (weights-only files found through ``agents/zoo.py`` or in ``zoo/``; skipped with a note
   when absent) and the ``--policy`` agents (names or weights-only ``NAME.json`` files; pickles
   are refused unless ``--trust-pickle``).
3. :func:`run_suite`: for each (policy, condition) one :func:`aero_env.evaluation.evaluate_policy`
   call with all the seeds at once, unless the cache already holds them.
4. :func:`aggregate` and the writers: Markdown, CSV, JSON, PNG.

Cache rule
----------
One JSON per (policy id, condition key) under ``OUT/cache/<policy id>/``, holding per-seed
records.  The *policy id* is the policy name + the fingerprint of the code and packages that
produce the numbers (:func:`code_fingerprint`: sha256 of the simulator and baseline sources and
data, ``agents/weights_only.py`` and the versions of aero-env, numpy, scipy, gymnasium, torch,
...) + for file agents the sha256 of the agent files.  The *condition key* is the condition id +
a hash of the complete environment keywords (condition, rate, duration, metric convention,
observation set).  A record is reused only when all three match; changing any source file of
the environment or the baselines, a package version, an agent file or a condition recomputes
it; editing reporting code (this module, ``stats.py``, ``cli.py``, ``render.py``,
``provenance.py``) or the suite's version / description does not.  Seeds missing from a cache
file are computed in one batch and merged.  ``--no-cache`` ignores (and overwrites) the cache.
"""

from __future__ import annotations

import csv
import datetime as _dt
import functools
import hashlib
import io
import json
import math
import os
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from aero_env.evaluation import evaluate_policy
from aero_env.provenance import atomic_write_bytes, atomic_write_json, atomic_write_text, git_commit, package_versions
from aero_env.stats import format_interval, iqm, stratified_bootstrap

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SUITE = REPO_ROOT / "configs" / "suite_v1.yml"
DEFAULT_OUT = REPO_ROOT / "results" / "leaderboard"
DEFAULT_OUT_QUICK = REPO_ROOT / "results" / "leaderboard-quick"  # --quick never overwrites the real one
ZOO_DIR = REPO_ROOT / "zoo"
CACHE_FORMAT = 1
N_BOOT = 2000

#: Registered suites: version -> sha256 of the canonical content (see :func:`suite_hash`).
SUITE_HASHES: dict[int, str] = {
    1: "2fd8baaf8d9df80690c4df8d4b92c4b595f242f9b9e14d14077569e3936aa408",
}

#: The paper's quarter-car results (Tables V-VII) of its H-infinity controller:
#: value of the varied field -> (road holding %, comfort %, power RMS W).
PAPER_TABLES: dict[str, dict[str, Any]] = {
    "V": {"figure": 9, "title": "different velocities", "vary": "speed_kmh",
          "rows": {150.0: (5.35, 1.31, 280.0), 200.0: (7.41, 1.71, 375.0), 250.0: (8.39, 1.87, 596.0)}},
    "VI": {"figure": 10, "title": "different roughnesses", "vary": "iri",
           "rows": {2.0: (9.45, 2.30, 210.0), 3.5: (7.41, 1.71, 375.0), 5.0: (5.80, 1.34, 467.0)}},
    "VII": {"figure": 11, "title": "different airfoil surfaces", "vary": "airfoil_area",
            "rows": {0.05: (3.82, 0.81, 368.0), 0.10: (7.41, 1.71, 375.0), 0.15: (10.85, 2.40, 390.0)}},
}
PAPER_CONVENTION_NOTE = ("the paper's numbers are Tables V-VII as printed; the paper writes |F|^2 with F a PSD "
                         "ratio and does not say which reading it integrated (MODEL_NOTES)")
CONVENTION_LABEL = {"H2": "|F|^2 read as |H|^2 (integral of G_out/G_in)",
                    "psd_ratio_squared": "|F|^2 read literally (integral of (G_out/G_in)^2)"}

VARY_FIELDS = ("speed_kmh", "iri", "airfoil_area")
VARY_LABEL = {"speed_kmh": ("Speed", "{:g} km/h"), "iri": ("IRI", "{:g} m/km"), "airfoil_area": ("Surface", "{:g} m^2")}
SUITE_KEYS = ("version", "name", "description", "env", "seeds", "quick", "reference_policy", "conditions", "tables")
SUITE_REQUIRED = ("version", "name", "env", "seeds", "reference_policy", "conditions")
ENV_KEYS = {"control_hz": "number", "physics_hz": "number", "duration_s": "number", "metric_convention": "str",
            "alpha_r": "number"}
CONDITION_KEYS = {"id": "str", "speed_kmh": "number", "iri": "number", "airfoil_area": "number"}
SEEDS_KEYS = {"first": "int", "count": "int"}
QUICK_KEYS = {"seed_count": "int", "duration_s": "number"}
TABLE_KEYS = {"id": "str", "paper_table": "str_or_null", "vary": "str", "conditions": "list"}
#: Files whose content does not change any number (excluded from the code fingerprint).
REPORTING_FILES = ("leaderboard.py", "stats.py", "cli.py", "render.py", "provenance.py")
MIN_SEEDS, MIN_DURATION_S = 5, 60.0  # a leaderboard-grade suite


class SuiteError(ValueError):
    """A suite file that is malformed; the message names the field."""


# =========================================================================== the suite
@dataclass(frozen=True)
class Condition:
    id: str
    speed_kmh: float
    iri: float
    airfoil_area: float

    def as_dict(self) -> dict[str, float]:
        return {"speed_kmh": self.speed_kmh, "iri": self.iri, "airfoil_area": self.airfoil_area}


@dataclass(frozen=True)
class SuiteTable:
    id: str
    paper_table: str | None
    vary: str
    conditions: tuple[str, ...]


@dataclass(frozen=True)
class Suite:
    version: int
    name: str
    description: str
    env: dict[str, Any]
    first_seed: int
    seed_count: int
    quick: dict[str, Any]
    reference_policy: str
    conditions: tuple[Condition, ...]
    tables: tuple[SuiteTable, ...]
    content_hash: str
    registered: bool
    path: str | None = None

    def seeds(self, quick: bool = False) -> list[int]:
        n = self.quick.get("seed_count", self.seed_count) if quick else self.seed_count
        return list(range(self.first_seed, self.first_seed + n))

    def duration_s(self, quick: bool = False) -> float:
        return float(self.quick.get("duration_s", self.env["duration_s"]) if quick else self.env["duration_s"])

    def env_kwargs(self, cond: Condition, quick: bool = False, observation: str = "sensors") -> dict[str, Any]:
        kw = {**self.env, **cond.as_dict(), "duration_s": self.duration_s(quick)}
        if observation != "sensors":
            kw["observation"] = observation
        return kw

    def condition(self, cid: str) -> Condition:
        for c in self.conditions:
            if c.id == cid:
                return c
        raise KeyError(cid)

    def grade_notes(self, quick: bool = False) -> list[str]:
        notes = []
        if not self.registered:
            notes.append(f"suite {self.name!r} version {self.version} is not registered (SUITE_HASHES): "
                         f"not the official leaderboard")
        n, d = len(self.seeds(quick)), self.duration_s(quick)
        if n < MIN_SEEDS or d < MIN_DURATION_S:
            notes.append(f"{'--quick: ' if quick else ''}{n} seeds x {d:g} s per condition is below the leaderboard "
                         f"standard ({MIN_SEEDS} x {MIN_DURATION_S:g} s): indicative numbers only")
        return notes


def suite_hash(data: dict[str, Any]) -> str:
    """sha256 of the canonical JSON of a parsed suite (``description`` excluded)."""
    canon = {k: v for k, v in data.items() if k != "description"}
    return hashlib.sha256(json.dumps(canon, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _check_type(where: str, value: Any, kind: str) -> None:
    ok = {
        "number": isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value),
        "int": isinstance(value, int) and not isinstance(value, bool),
        "str": isinstance(value, str) and value != "",
        "str_or_null": value is None or (isinstance(value, str) and value != ""),
        "list": isinstance(value, list),
        "mapping": isinstance(value, dict),
    }[kind]
    if not ok:
        article = "an" if kind[0] in "aeiou" else "a"
        raise SuiteError(f"{where}: must be {article} {kind.replace('_', ' ')}, got {value!r} ({type(value).__name__})")


def _check_keys(where: str, mapping: Any, known: Iterable[str], required: Iterable[str]) -> None:
    _check_type(where, mapping, "mapping")
    known = list(known)
    for k in mapping:
        if k not in known:
            import difflib

            close = difflib.get_close_matches(str(k), known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SuiteError(f"{where}.{k}: unknown key{hint}; known keys: {known}")
    for k in required:
        if k not in mapping:
            raise SuiteError(f"{where}.{k}: missing required key")


def validate_suite(data: Any, source: str = "<suite>", check_registry: bool = True) -> Suite:
    """A :class:`Suite` from parsed YAML, or a :class:`SuiteError` naming the offending field."""
    from aero_env.config import make_config

    _check_keys(source, data, SUITE_KEYS, SUITE_REQUIRED)
    _check_type(f"{source}: version", data["version"], "int")
    if data["version"] < 1:
        raise SuiteError(f"{source}: version: must be a positive integer, got {data['version']!r}")
    _check_type(f"{source}: name", data["name"], "str")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise SuiteError(f"{source}: description: must be a string")
    env = data["env"]
    _check_keys(f"{source}: env", env, ENV_KEYS, ("duration_s",))
    for k, v in env.items():
        _check_type(f"{source}: env.{k}", v, ENV_KEYS[k])
    seeds = data["seeds"]
    _check_keys(f"{source}: seeds", seeds, SEEDS_KEYS, SEEDS_KEYS)
    for k, v in seeds.items():
        _check_type(f"{source}: seeds.{k}", v, SEEDS_KEYS[k])
    first_allowed = _leaderboard_first_seed()
    if seeds["first"] < first_allowed:
        raise SuiteError(f"{source}: seeds.first: {seeds['first']} is not a held-out road seed; leaderboard seeds "
                         f"start at {first_allowed} (agents/seeds.py: lower seeds are used by training and selection)")
    if seeds["count"] < 1:
        raise SuiteError(f"{source}: seeds.count: must be at least 1, got {seeds['count']}")
    quick = data.get("quick", {}) or {}
    _check_keys(f"{source}: quick", quick, QUICK_KEYS, ())
    for k, v in quick.items():
        _check_type(f"{source}: quick.{k}", v, QUICK_KEYS[k])
    if "seed_count" in quick and not 1 <= quick["seed_count"] <= seeds["count"]:
        raise SuiteError(f"{source}: quick.seed_count: must be in 1..seeds.count={seeds['count']}, got {quick['seed_count']}")
    _check_type(f"{source}: reference_policy", data["reference_policy"], "str")

    conds_raw = data["conditions"]
    _check_type(f"{source}: conditions", conds_raw, "list")
    if not conds_raw:
        raise SuiteError(f"{source}: conditions: must list at least one condition")
    conditions, seen, triples = [], set(), set()
    for i, c in enumerate(conds_raw):
        where = f"{source}: conditions[{i}]"
        _check_keys(where, c, CONDITION_KEYS, CONDITION_KEYS)
        for k, v in c.items():
            _check_type(f"{where}.{k}", v, CONDITION_KEYS[k])
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", c["id"]):
            raise SuiteError(f"{where}.id: {c['id']!r} must be letters, digits, '_', '.' or '-'")
        if c["id"] in seen:
            raise SuiteError(f"{where}.id: duplicate condition id {c['id']!r}")
        seen.add(c["id"])
        cond = Condition(c["id"], float(c["speed_kmh"]), float(c["iri"]), float(c["airfoil_area"]))
        key = (cond.speed_kmh, cond.iri, cond.airfoil_area)
        if key in triples:
            raise SuiteError(f"{where}: the same condition as an earlier one ({cond.as_dict()})")
        triples.add(key)
        for qk in ("", "quick"):
            dur = quick.get("duration_s", env["duration_s"]) if qk else env["duration_s"]
            try:
                make_config(**{**env, **cond.as_dict(), "duration_s": dur})
            except (ValueError, TypeError) as exc:
                raise SuiteError(f"{where}: not a valid environment{' (quick settings)' if qk else ''}: {exc}") from None
        conditions.append(cond)

    tables = []
    tables_raw = data.get("tables", []) or []
    _check_type(f"{source}: tables", tables_raw, "list")
    for i, t in enumerate(tables_raw):
        where = f"{source}: tables[{i}]"
        _check_keys(where, t, TABLE_KEYS, ("id", "vary", "conditions"))
        for k, v in t.items():
            _check_type(f"{where}.{k}", v, TABLE_KEYS[k])
        if t["vary"] not in VARY_FIELDS:
            raise SuiteError(f"{where}.vary: must be one of {list(VARY_FIELDS)}, got {t['vary']!r}")
        pt = t.get("paper_table")
        if pt is not None and pt not in PAPER_TABLES:
            raise SuiteError(f"{where}.paper_table: must be one of {list(PAPER_TABLES)} or null, got {pt!r}")
        if pt is not None and PAPER_TABLES[pt]["vary"] != t["vary"]:
            raise SuiteError(f"{where}.paper_table: Table {pt} varies {PAPER_TABLES[pt]['vary']}, not {t['vary']}")
        if not t["conditions"]:
            raise SuiteError(f"{where}.conditions: must list at least one condition id")
        for j, cid in enumerate(t["conditions"]):
            if cid not in seen:
                raise SuiteError(f"{where}.conditions[{j}]: unknown condition id {cid!r}; known: {sorted(seen)}")
        members = [next(c for c in conditions if c.id == cid) for cid in t["conditions"]]
        for fld in VARY_FIELDS:
            if fld != t["vary"] and len({getattr(c, fld) for c in members}) > 1:
                raise SuiteError(f"{where}.conditions: {fld} must be fixed within a table that varies {t['vary']}")
        tables.append(SuiteTable(t["id"], pt, t["vary"], tuple(t["conditions"])))

    h = suite_hash(data)
    registered = data["version"] in SUITE_HASHES
    if check_registry and registered and SUITE_HASHES[data["version"]] != h:
        raise SuiteError(
            f"{source}: version: suite version {data['version']} is registered with content hash "
            f"{SUITE_HASHES[data['version']][:16]}..., but this file hashes to {h[:16]}...: the suite was changed "
            f"without changing its version. Restore it, or give it a new version (and register its hash in "
            f"aero_env.leaderboard.SUITE_HASHES if it is to be an official suite)")
    return Suite(
        version=data["version"], name=data["name"], description=description.strip(), env=dict(env),
        first_seed=seeds["first"], seed_count=seeds["count"], quick=dict(quick),
        reference_policy=data["reference_policy"], conditions=tuple(conditions), tables=tuple(tables),
        content_hash=h, registered=registered, path=source,
    )


def _leaderboard_first_seed() -> int:
    try:
        from agents.seeds import LEADERBOARD_FIRST_SEED

        return int(LEADERBOARD_FIRST_SEED)
    except ImportError:
        return 1_000_000


def load_suite(path: str | os.PathLike | None = None, check_registry: bool = True) -> Suite:
    """Read and validate a suite YAML file (default ``configs/suite_v1.yml``)."""
    import yaml

    p = Path(path) if path is not None else DEFAULT_SUITE
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SuiteError(f"suite file {str(p)!r} not found") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise SuiteError(f"{p}: not valid YAML ({exc})") from None
    return validate_suite(data, source=str(p), check_registry=check_registry)


# =========================================================================== policies
@dataclass
class Entry:
    """A policy on the leaderboard: how to build it and how its results are identified."""

    name: str
    policy_id: str
    kind: str  # "builtin" | "shipped" | "file"
    observation: str
    build: Callable[[dict[str, Any]], Any]
    file_sha256: str | None = None
    path: str | None = None


def _fingerprint_files() -> list[Path]:
    files: list[Path] = []
    pkg = REPO_ROOT / "aero_env"
    files += [f for f in pkg.rglob("*.py") if not (f.parent == pkg and f.name in REPORTING_FILES)]
    base = REPO_ROOT / "baselines"
    if base.is_dir():
        files += [f for f in base.rglob("*") if f.is_file() and f.suffix in (".py", ".npz", ".json", ".yml", ".yaml", ".csv")]
    wo = REPO_ROOT / "agents" / "weights_only.py"
    if wo.is_file():
        files.append(wo)
    return sorted(f for f in files if "__pycache__" not in f.parts)


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """sha256 of the code and packages that produce the numbers (the cache's invalidation key)."""
    h = hashlib.sha256()
    h.update(json.dumps(package_versions(), sort_keys=True).encode())
    for f in _fingerprint_files():
        h.update(str(f.relative_to(REPO_ROOT)).encode() + b"\0")
        h.update(hashlib.sha256(f.read_bytes()).digest())
    return h.hexdigest()


def _safe_id(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", text)


def _build_builtin(name: str, env_kwargs: dict[str, Any]):
    """``make_policy(name)``; re-built with ``control_hz`` when it was designed for another rate.

    The evaluator then applies the policy's own ``check_config`` / ``observation_set`` /
    ``env_id`` (e.g. the damper variant for the semi-active references).
    """
    from baselines import policies as P

    hz = float(env_kwargs.get("control_hz", 200.0))
    if hasattr(P, "policy_kwargs_for"):
        return P.make_policy(name, **P.policy_kwargs_for(name, hz))
    make_policy = P.make_policy
    policy = make_policy(name)
    designed = getattr(policy, "control_hz", None)
    if isinstance(designed, (int, float)) and abs(float(designed) - hz) > 1e-9 * hz:
        policy = make_policy(name, control_hz=hz)
    return policy


def builtin_entry(name: str) -> Entry:
    from baselines import policies as P

    cls = P.POLICIES.get(name)
    obs = getattr(cls, "observation_set", "sensors")
    env_id = getattr(cls, "env_id", None)
    kind = "builtin" if env_id in (None, "AeroQuarterCar-v0") else f"builtin ({env_id})"
    return Entry(name=name, policy_id=f"{_safe_id(name)}@{code_fingerprint()[:12]}", kind=kind,
                 observation=obs, build=functools.partial(_build_builtin, name))


def file_entry(path: str | os.PathLike, trust_pickle: bool = False, kind: str = "file",
               name: str | None = None) -> Entry:
    """An agent file: weights-only pair (or, with ``trust_pickle``, an SB3 zip)."""
    from agents.weights_only import load_agent

    pol = load_agent(path, trust_pickle=trust_pickle, name=name)

    def build(env_kwargs: dict[str, Any], _pol=pol):
        from aero_env.config import make_config

        _pol.check_config(make_config(**env_kwargs))
        return _pol

    fid = pol.files_sha256 or "nohash"
    return Entry(name=pol.name, policy_id=f"{_safe_id(pol.name)}@{fid[:12]}.{code_fingerprint()[:12]}", kind=kind,
                 observation=pol.observation_set, build=build, file_sha256=pol.files_sha256, path=pol.path)


def _zoo_names(zoo_mod: Any) -> list[str]:
    for attr in ("SHIPPED_AGENTS", "SHIPPED", "AGENTS"):
        v = getattr(zoo_mod, attr, None)
        if isinstance(v, dict):
            return [str(k) for k in v]
        if isinstance(v, (list, tuple)):
            return [str(k) for k in v]
    fn = getattr(zoo_mod, "shipped_agents", None) or getattr(zoo_mod, "shipped", None)
    if callable(fn):
        try:
            v = fn()
            if isinstance(v, dict):
                return [str(k) for k in v]
            return [str(getattr(x, "name", x)) for x in v]
        except Exception:  # noqa: BLE001  (probing a module that may be half-written)
            pass
    return ["ppo", "sac"]


def _zoo_weights_only(zoo_mod: Any, name: str) -> Path | None:
    for attr in ("weights_only_path", "weights_only_file", "export_path"):
        fn = getattr(zoo_mod, attr, None) if zoo_mod is not None else None
        if callable(fn):
            try:
                p = fn(name)
                if p is not None and Path(p).suffix == ".json" and Path(p).is_file():
                    return Path(p)
            except Exception:  # noqa: BLE001
                pass
    for cand in (ZOO_DIR / f"{name}.json", ZOO_DIR / name / f"{name}.json", ZOO_DIR / name / "policy.json",
                 ZOO_DIR / name / "weights_only.json", ZOO_DIR / name / "model.json"):
        if cand.is_file():
            return cand
    return None


def _zoo_pickle(name: str) -> Path | None:
    for cand in (ZOO_DIR / f"{name}.zip", ZOO_DIR / name / f"{name}.zip", ZOO_DIR / name / "model.zip",
                 ZOO_DIR / name / "best_model.zip"):
        if cand.is_file():
            return cand
    return None


def _zoo_module(notes: list[str]) -> tuple[Any, bool]:
    """(agents.zoo or None, usable)."""
    try:
        import agents.zoo as zoo_mod  # type: ignore[import-not-found]
    except ImportError:
        return None, True
    except Exception as exc:  # noqa: BLE001  (a half-written module must not stop the leaderboard)
        notes.append(f"agents/zoo.py failed to import ({type(exc).__name__}: {exc}): shipped agents skipped")
        return None, False
    return zoo_mod, True


def shipped_names() -> list[str]:
    zoo_mod, _ = _zoo_module([])
    return _zoo_names(zoo_mod) if zoo_mod is not None else ["ppo", "sac"]


def shipped_entries(trust_pickle: bool, notes: list[str], only: Sequence[str] | None = None) -> list[Entry]:
    """The shipped agents, defensively: a missing module or file is a note, not an error."""
    zoo_mod, usable = _zoo_module(notes)
    if not usable:
        return []
    names = _zoo_names(zoo_mod) if zoo_mod is not None else ["ppo", "sac"]
    if only is not None:
        names = [n for n in names if n in only]
    out = []
    missing = []
    for name in names:
        wo = _zoo_weights_only(zoo_mod, name)
        if wo is not None:
            try:
                out.append(file_entry(wo, kind="shipped", name=name))
            except ValueError as exc:
                notes.append(f"shipped agent {name!r}: {wo} could not be loaded ({exc}): skipped")
            continue
        pk = _zoo_pickle(name)
        if pk is not None and trust_pickle:
            out.append(file_entry(pk, trust_pickle=True, kind="shipped", name=name))
        elif pk is not None:
            rel = pk.parent.relative_to(REPO_ROOT) if pk.name == "model.zip" else pk.relative_to(REPO_ROOT)
            hint = (f"python -m agents.weights_only export {rel}" if pk.name == "model.zip"
                    else f"python -m agents.weights_only export {rel} --out zoo/{name}/policy.json")
            notes.append(f"shipped agent {name!r}: only {pk.relative_to(REPO_ROOT)} (an SB3 zip: pickle) exists, not "
                         f"loaded; export it to the weights-only format with `{hint}` (or pass --trust-pickle)")
        else:
            missing.append(name)
    if missing:
        where = "agents/zoo.py is not there yet and " if zoo_mod is None else ""
        notes.append(f"shipped agents {missing}: {where}no weights-only files in zoo/ yet: skipped")
    return out


def resolve_policies(extra: Sequence[str] = (), trust_pickle: bool = False, only: bool = False,
                     include_shipped: bool = True, reference: str | None = None,
                     notes: list[str] | None = None) -> list[Entry]:
    """Every known policy + the shipped agents + ``extra`` (names or agent files), de-duplicated.

    With ``only``, just ``extra`` (+ ``passive`` and ``reference`` when known, for the score).
    """
    from baselines.policies import known_policies

    notes = notes if notes is not None else []
    known = known_policies()
    entries: list[Entry] = []
    if not only:
        entries += [builtin_entry(n) for n in known]
        if include_shipped:
            entries += shipped_entries(trust_pickle, notes)
    else:
        for n in ("passive", reference):
            if n and n in known:
                entries.append(builtin_entry(n))
    shipped = shipped_names()
    for item in extra:
        if item in known:
            entries.append(builtin_entry(item))
            continue
        if item in shipped and not Path(item).exists():
            got = shipped_entries(trust_pickle, notes, only=[item])
            if not got:
                raise ValueError(f"shipped agent {item!r} is not available: {notes[-1] if notes else 'no files'}")
            entries += got
            continue
        p = Path(item)
        if not p.exists() and not p.suffix:
            raise ValueError(f"unknown policy {item!r}: not one of {known} and not an agent file "
                             f"(NAME.json + NAME.safetensors)")
        entries.append(file_entry(p, trust_pickle=trust_pickle))
    seen_ids, names, out = set(), {}, []
    for e in entries:
        if e.policy_id in seen_ids:
            continue
        seen_ids.add(e.policy_id)
        if e.name in names:  # two different agents with one name
            names[e.name] += 1
            e.name = f"{e.name}#{names[e.name]}"
        else:
            names[e.name] = 1
        out.append(e)
    return out


# =========================================================================== running
def _env_key(env_kwargs: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(env_kwargs, sort_keys=True).encode()).hexdigest()[:12]


def cache_path(out_dir: Path, entry: Entry, cond: Condition, env_kwargs: dict[str, Any]) -> Path:
    return Path(out_dir) / "cache" / entry.policy_id / f"{cond.id}-{_env_key(env_kwargs)}.json"


def _read_cache(path: Path, entry: Entry, env_kwargs: dict[str, Any]) -> dict[str, dict[str, Any]]:
    try:
        data = json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError, OSError):
        return {}
    if (not isinstance(data, dict) or data.get("cache_format") != CACHE_FORMAT
            or data.get("policy_id") != entry.policy_id or data.get("env_kwargs") != env_kwargs):
        return {}
    recs = data.get("records")
    return recs if isinstance(recs, dict) else {}


@dataclass
class RunStats:
    computed: list[tuple[str, str]] = field(default_factory=list)  # (policy, condition) evaluated
    cached: list[tuple[str, str]] = field(default_factory=list)  # fully served from cache
    failed: dict[str, str] = field(default_factory=dict)  # policy -> error
    seconds: dict[str, float] = field(default_factory=dict)


def run_suite(suite: Suite, entries: Sequence[Entry], out_dir: str | os.PathLike, quick: bool = False,
              use_cache: bool = True, log: Callable[[str], None] = print) -> tuple[list[dict[str, Any]], RunStats]:
    """Evaluate every (policy, condition) not in the cache; return all per-episode records.

    One :func:`evaluate_policy` call per (policy, condition), with all of its missing seeds.
    A policy that fails (cannot be built, refuses the environment, raises) is reported in
    ``RunStats.failed`` and left out; the others go on.
    """
    out_dir = Path(out_dir)
    seeds = suite.seeds(quick)
    commit = git_commit(REPO_ROOT)
    fp = code_fingerprint()
    records: list[dict[str, Any]] = []
    stats = RunStats()
    for entry in entries:
        t0 = time.perf_counter()
        mine: list[dict[str, Any]] = []
        n_comp = 0
        try:
            for cond in suite.conditions:
                kw = suite.env_kwargs(cond, quick, entry.observation)
                path = cache_path(out_dir, entry, cond, kw)
                have = _read_cache(path, entry, kw) if use_cache else {}
                missing = [s for s in seeds if str(s) not in have]
                if missing:
                    policy = entry.build(kw)
                    new = evaluate_policy(policy, missing, kw, policy_name=entry.name)
                    now = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
                    for r in new:
                        r.update({"condition_id": cond.id, "policy_id": entry.policy_id, "policy_kind": entry.kind,
                                  "policy_file_sha256": entry.file_sha256, "policy_path": entry.path,
                                  "observation": entry.observation, "duration_s": kw["duration_s"],
                                  "batch_seeds": f"{missing[0]}..{missing[-1]} ({len(missing)})",
                                  "computed_commit": commit, "code_fingerprint": fp, "computed_at": now})
                        have[str(r["seed"])] = r
                    atomic_write_json(path, {
                        "cache_format": CACHE_FORMAT, "policy": entry.name, "policy_id": entry.policy_id,
                        "condition_id": cond.id, "env_kwargs": kw, "records": have,
                    })
                    stats.computed.append((entry.name, cond.id))
                    n_comp += 1
                else:
                    stats.cached.append((entry.name, cond.id))
                for s in seeds:
                    r = dict(have[str(s)])
                    r["policy"] = entry.name
                    mine.append(r)
        except Exception as exc:  # noqa: BLE001  (one broken policy must not sink the leaderboard)
            stats.failed[entry.name] = f"{type(exc).__name__}: {exc}"
            log(f"  {entry.name}: FAILED ({type(exc).__name__}: {exc}); left out")
            continue
        dt = time.perf_counter() - t0
        stats.seconds[entry.name] = dt
        records += mine
        log(f"  {entry.name}: {len(suite.conditions)} conditions x {len(seeds)} seeds "
            f"({n_comp} computed, {len(suite.conditions) - n_comp} cached) {dt:.1f} s")
    return records, stats


# =========================================================================== statistics
METRICS = ("road_holding_improvement_pct", "comfort_improvement_pct", "power_rms_w", "alpha_saturation_fraction")


def _matrix(records: list[dict[str, Any]], policy: str, key: str, cond_ids: Sequence[str],
            seeds: Sequence[int]) -> np.ndarray:
    idx = {(r["condition_id"], int(r["seed"])): r for r in records if r["policy"] == policy}
    m = np.full((len(cond_ids), len(seeds)), np.nan)
    for i, c in enumerate(cond_ids):
        for j, s in enumerate(seeds):
            r = idx.get((c, s))
            if r is not None and r.get(key) is not None:
                m[i, j] = float(r[key])
    return m


def _mean_est(m: np.ndarray, seed: int = 0) -> dict[str, float]:
    return stratified_bootstrap([m], lambda a: a.mean(axis=(-2, -1)), n_boot=N_BOOT, seed=seed)


def aggregate(records: list[dict[str, Any]], suite: Suite, policies: Sequence[str], seeds: Sequence[int],
              notes: list[str] | None = None) -> dict[str, Any]:
    """Suite-level and per-condition estimates of every policy.

    Score (when the reference policy is present and improves road holding on average):
    ``mean_{c,s} RH(policy) / mean_{c,s} RH(reference)`` — passive = 0, reference = 1 — with a
    paired stratified bootstrap (the same resampled roads for both); its IQM is the IQM of the
    per-episode normalised improvements ``RH_{c,s}(policy) / mean RH(reference)``.  Otherwise
    the score is the raw suite-mean road-holding improvement in %.
    """
    notes = notes if notes is not None else []
    cids = [c.id for c in suite.conditions]
    ref = suite.reference_policy
    ref_m = _matrix(records, ref, "road_holding_improvement_pct", cids, seeds) if ref in policies else None
    normalised = ref_m is not None and not np.isnan(ref_m).any() and ref_m.mean() > 0
    if ref_m is None:
        notes.append(f"reference policy {ref!r} is not on the leaderboard: the score is the raw road-holding "
                     f"improvement in % (not normalised)")
    elif not normalised:
        notes.append(f"reference policy {ref!r} does not improve road holding on average here: the score is the "
                     f"raw road-holding improvement in % (not normalised)")
    out: dict[str, Any] = {"score_kind": "normalised" if normalised else "raw_rh_pct", "reference_policy": ref,
                           "policies": {}}
    for p in policies:
        mats = {k: _matrix(records, p, k, cids, seeds) for k in METRICS}
        if np.isnan(mats["road_holding_improvement_pct"]).any():
            continue
        rh = mats["road_holding_improvement_pct"]
        s: dict[str, Any] = {"episodes": int(rh.size)}
        for k in METRICS:
            if not np.isnan(mats[k]).any():
                s[k] = _mean_est(mats[k])
        if normalised:
            s["score"] = stratified_bootstrap(
                [rh, ref_m], lambda a, b: a.mean(axis=(-2, -1)) / b.mean(axis=(-2, -1)), n_boot=N_BOOT, seed=1)
            s["score_iqm"] = stratified_bootstrap(
                [rh, ref_m], lambda a, b: iqm(a / b.mean(axis=(-2, -1))[..., None, None], axis=(-2, -1)),
                n_boot=N_BOOT, seed=2)
        else:
            s["score"] = s["road_holding_improvement_pct"]
            s["score_iqm"] = stratified_bootstrap([rh], lambda a: iqm(a, axis=(-2, -1)), n_boot=N_BOOT, seed=2)
        per = {}
        for i, c in enumerate(cids):
            per[c] = {k: stratified_bootstrap([mats[k][i:i + 1]], lambda a: a.mean(axis=(-2, -1)), n_boot=N_BOOT,
                                              seed=3 + i)
                      for k in METRICS if not np.isnan(mats[k][i]).any()}
        s["conditions"] = per
        out["policies"][p] = s
    return out


# =========================================================================== outputs
def _cell(est: dict[str, float] | None, fmt: str) -> str:
    return format_interval(est, fmt)


def _paper_row(table: SuiteTable, value: float) -> tuple[float, float, float] | None:
    if table.paper_table is None:
        return None
    rows = PAPER_TABLES[table.paper_table]["rows"]
    for v, row in rows.items():
        if math.isclose(v, value, rel_tol=1e-9, abs_tol=1e-12):
            return row
    return None


def _ranked(summary: dict[str, Any]) -> list[str]:
    return sorted(summary["policies"], key=lambda p: -summary["policies"][p]["score"]["point"])


def leaderboard_table(summary: dict[str, Any], entries: dict[str, Entry]) -> str:
    norm = summary["score_kind"] == "normalised"
    ref = summary["reference_policy"]
    score_h = f"score (passive 0, {ref} 1)" if norm else "score = RH % (raw; reference absent)"
    head = ["#", "policy", score_h, "score IQM", "road holding %", "comfort %", "power RMS W", "saturation", "kind"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    sfmt = "{:.3f}" if norm else "{:+.2f}"
    for i, p in enumerate(_ranked(summary), 1):
        s = summary["policies"][p]
        lines.append("| " + " | ".join([
            str(i), p, _cell(s["score"], sfmt), _cell(s["score_iqm"], sfmt),
            _cell(s.get("road_holding_improvement_pct"), "{:+.2f}"), _cell(s.get("comfort_improvement_pct"), "{:+.2f}"),
            _cell(s.get("power_rms_w"), "{:.1f}"), _cell(s.get("alpha_saturation_fraction"), "{:.3f}"),
            entries[p].kind if p in entries else "?",
        ]) + " |")
    return "\n".join(lines)


def paper_tables_md(summary: dict[str, Any], suite: Suite, policy: str) -> str:
    s = summary["policies"][policy]
    parts = []
    for t in suite.tables:
        label, vfmt = VARY_LABEL[t.vary]
        fixed = [c for c in VARY_FIELDS if c != t.vary]
        c0 = suite.condition(t.conditions[0])
        fixed_txt = ", ".join(VARY_LABEL[f][0] + " " + VARY_LABEL[f][1].format(getattr(c0, f)) for f in fixed)
        pt = f"Table {t.paper_table} layout" if t.paper_table else "table"
        title = PAPER_TABLES[t.paper_table]["title"] if t.paper_table else t.id
        parts.append(f"*{pt}: {title} ({fixed_txt})*\n")
        head = [label, "road holding %", "comfort %", "power RMS W", "saturation",
                "paper H∞ RH %", "paper H∞ comfort %", "paper H∞ power W"]
        rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for cid in t.conditions:
            c = suite.condition(cid)
            per = s["conditions"][cid]
            pr = _paper_row(t, getattr(c, t.vary))
            pcells = ["n/a"] * 3 if pr is None else [f"{pr[0]:+.2f}", f"{pr[1]:+.2f}", f"{pr[2]:.0f}"]
            rows.append("| " + " | ".join([
                vfmt.format(getattr(c, t.vary)), _cell(per.get("road_holding_improvement_pct"), "{:+.2f}"),
                _cell(per.get("comfort_improvement_pct"), "{:+.2f}"), _cell(per.get("power_rms_w"), "{:.1f}"),
                _cell(per.get("alpha_saturation_fraction"), "{:.3f}"), *pcells]) + " |")
        parts.append("\n".join(rows) + "\n")
    return "\n".join(parts)


def render_markdown(summary: dict[str, Any], suite: Suite, entries: dict[str, Entry], quick: bool,
                    notes: Sequence[str], stats: RunStats, wall_s: float) -> tuple[str, str]:
    """(full Markdown document, the printed head: title + leaderboard + notes)."""
    seeds = suite.seeds(quick)
    conv = suite.env.get("metric_convention", "H2")
    head = [
        f"# AeroQuarterCar-v0 leaderboard{' (--quick)' if quick else ''}",
        "",
        f"Suite `{suite.name}` version {suite.version} (sha256 `{suite.content_hash[:16]}`"
        f"{'' if suite.registered else ', UNREGISTERED'}): {len(suite.conditions)} conditions x {len(seeds)} road seeds "
        f"({seeds[0]}..{seeds[-1]}) x {suite.duration_s(quick):g} s at {suite.env.get('control_hz', 200.0):g} Hz. "
        f"metric_convention = `{conv}`: {CONVENTION_LABEL.get(conv, conv)}. Improvements (%) are vs the passive car "
        f"on the same roads (positive = better). Cells: mean over all episodes of the suite [95 % stratified "
        f"bootstrap CI over seeds]; IQM per rliable (pooled episodes).",
        "",
        leaderboard_table(summary, entries),
        "",
    ]
    all_notes = list(suite.grade_notes(quick)) + list(notes)
    for p, err in stats.failed.items():
        all_notes.append(f"{p}: not evaluated ({err})")
    if all_notes:
        head += ["Notes:", ""] + [f"- {n}" for n in all_notes] + [""]
    head.append(f"Wall time {wall_s:.1f} s ({len(stats.computed)} (policy, condition) evaluations computed, "
                f"{len(stats.cached)} from the cache).")
    printed = "\n".join(head)
    body = [printed, "", "## Per policy: the paper's Tables V-VII layout", "",
            f"Ours: {CONVENTION_LABEL.get(conv, conv)} (metric_convention `{conv}`); mean over {len(seeds)} roads "
            f"[95 % bootstrap CI]. Paper H∞ columns: the paper's own H-infinity numbers (quarter car, Tables V-VII); "
            f"{PAPER_CONVENTION_NOTE}. Power is defined by this package (docs/model.md), not by the paper.", ""]
    for p in _ranked(summary):
        e = entries.get(p)
        ident = f"`{e.policy_id}`" + (f", file sha256 `{e.file_sha256[:16]}`" if e and e.file_sha256 else "") if e else ""
        body += [f"### {p}", "", f"{e.kind if e else ''} {ident}".strip(), "", paper_tables_md(summary, suite, p)]
    body += ["## Files", "", "- `leaderboard.md` (this file), `episodes.csv`, `episodes.json` (every per-episode "
             "record with provenance), `summary.json`", "- `tradeoff.png` (Figs. 9-11 layout), `score.png`",
             "- `cache/<policy id>/<condition>-<env hash>.json` (per-seed records; see docs/leaderboard.md)", ""]
    return "\n".join(body), printed




def _save_figure(fig, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    atomic_write_bytes(path, buf.getvalue())


def tradeoff_figure(summary: dict[str, Any], suite: Suite, path: Path, focus: Sequence[str] | None = None) -> None:
    """Comfort vs road-holding improvement, one point per policy per condition, one panel per table.

    The axes are scaled to the ``focus`` policies (the airfoil ones) and the paper's points;
    a policy outside that range (e.g. a damper reference far off) is marked "off-scale".
    """
    from matplotlib.figure import Figure

    tables = list(suite.tables) or [SuiteTable("all", None, "speed_kmh", tuple(c.id for c in suite.conditions))]
    fig = Figure(figsize=(5.4 * len(tables), 4.8))
    axes = fig.subplots(1, len(tables), squeeze=False)[0]
    pols = _ranked(summary)
    focus = [p for p in (focus or pols) if p in pols] or pols
    markers = "osD^v<>PXh*"
    for ax, t in zip(axes, tables):
        label, vfmt = VARY_LABEL[t.vary]
        vals = [getattr(suite.condition(c), t.vary) for c in t.conditions]
        in_x, in_y = [0.0], [0.0]
        drawn = []
        for k, p in enumerate(pols):
            per = summary["policies"][p]["conditions"]
            xs = [per[c]["road_holding_improvement_pct"] for c in t.conditions]
            ys = [per[c]["comfort_improvement_pct"] for c in t.conditions]
            x = np.array([e["point"] for e in xs])
            y = np.array([e["point"] for e in ys])
            xerr = np.array([[e["point"] - e["lo"] for e in xs], [e["hi"] - e["point"] for e in xs]])
            yerr = np.array([[e["point"] - e["lo"] for e in ys], [e["hi"] - e["point"] for e in ys]])
            if p in focus:
                in_x += list(x - xerr[0]) + list(x + xerr[1])
                in_y += list(y - yerr[0]) + list(y + yerr[1])
            drawn.append((k, p, x, y, xerr, yerr))
        rows = []
        if t.paper_table:
            rows = [(r, v) for r, v in ((_paper_row(t, v), v) for v in vals) if r is not None]
            in_x += [r[0] for r, _ in rows]
            in_y += [r[1] for r, _ in rows]
        px = 0.08 * (max(in_x) - min(in_x)) + 0.3
        py = 0.08 * (max(in_y) - min(in_y)) + 0.3
        xlim, ylim = (min(in_x) - px, max(in_x) + px), (min(in_y) - py, max(in_y) + py)
        for k, p, x, y, xerr, yerr in drawn:
            off = not np.any((x >= xlim[0]) & (x <= xlim[1]) & (y >= ylim[0]) & (y <= ylim[1]))
            lab = p + (f" (off-scale: RH {x.mean():+.0f} %, comfort {y.mean():+.0f} %)" if off else "")
            ax.errorbar(x, y, xerr=xerr, yerr=yerr, marker=markers[k % len(markers)], ms=5, lw=1, capsize=2,
                        label=lab, color=f"C{k % 10}")
            if not off:
                for xi, yi, v in zip(x, y, vals):
                    ax.annotate(f"{v:g}", (xi, yi), textcoords="offset points", xytext=(3, 3), fontsize=6,
                                color=f"C{k % 10}")
        if rows:
            ax.plot([r[0] for r, _ in rows], [r[1] for r, _ in rows], "k*--", ms=9, lw=1,
                    label="paper H∞ (Tables V-VII)")
            for r, v in rows:
                ax.annotate(f"{v:g}", (r[0], r[1]), textcoords="offset points", xytext=(4, -9), fontsize=7)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.axhline(0, color="0.6", lw=0.6)
        ax.axvline(0, color="0.6", lw=0.6)
        fig_no = PAPER_TABLES[t.paper_table]["figure"] if t.paper_table else None
        unit = VARY_LABEL[t.vary][1].split("} ")[-1]
        ax.set_title(f"{label} [{unit}]" + (f" (cf. Fig. {fig_no}, Table {t.paper_table})" if fig_no else ""),
                     fontsize=10)
        ax.set_xlabel("road-holding improvement [%]")
        ax.set_ylabel("comfort improvement [%]")
        ax.grid(alpha=0.3)
    handles, labels = axes[-1].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=min(4, len(labels)), bbox_to_anchor=(0.5, -0.02))
    conv = suite.env.get("metric_convention", "H2")
    fig.suptitle(f"Comfort - road holding trade-off (mean [95 % CI] over roads), suite v{suite.version}, "
                 f"metric_convention {conv}", fontsize=10)
    fig.subplots_adjust(bottom=0.16 + 0.035 * math.ceil(len(labels) / 4))
    _save_figure(fig, path)


def score_figure(summary: dict[str, Any], path: Path) -> None:
    from matplotlib.figure import Figure

    pols = _ranked(summary)[::-1]
    pts = np.array([summary["policies"][p]["score"]["point"] for p in pols])
    lo = np.array([summary["policies"][p]["score"]["lo"] for p in pols])
    hi = np.array([summary["policies"][p]["score"]["hi"] for p in pols])
    fig = Figure(figsize=(6.5, 0.45 * len(pols) + 1.4))
    ax = fig.subplots()
    ax.barh(np.arange(len(pols)), pts, xerr=[pts - lo, hi - pts], color="C0", alpha=0.8, capsize=3)
    ax.set_yticks(np.arange(len(pols)), pols)
    ax.axvline(0, color="k", lw=0.8)
    norm = summary["score_kind"] == "normalised"
    if norm:
        ax.axvline(1, color="C3", lw=0.8, ls="--", label=summary["reference_policy"])
        ax.legend(fontsize=8)
    ax.set_xlabel(f"normalised score (passive 0, {summary['reference_policy']} 1)" if norm
                  else "road-holding improvement [%] (raw: reference absent)")
    ax.set_title("Leaderboard score, mean [95 % bootstrap CI]", fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    _save_figure(fig, path)


def _csv_text(records: list[dict[str, Any]]) -> str:
    first = ["suite_version", "suite_hash", "quick", "policy", "policy_id", "policy_kind", "policy_file_sha256",
             "condition_id", "seed", "speed_kmh", "iri", "airfoil_area", "control_hz", "duration_s",
             "metric_convention", "observation"]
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


def run_leaderboard(suite: str | os.PathLike | Suite | None = None, policies: Sequence[str] = (),
                    out: str | os.PathLike | None = None, quick: bool = False, trust_pickle: bool = False,
                    only: bool = False, use_cache: bool = True, include_shipped: bool = True,
                    log: Callable[[str], None] = print) -> dict[str, Any]:
    """Resolve, run (with the cache), aggregate and write everything; return a result dict."""
    t0 = time.perf_counter()
    su = suite if isinstance(suite, Suite) else load_suite(suite)
    out_dir = Path(out) if out is not None else (DEFAULT_OUT_QUICK if quick else DEFAULT_OUT)
    notes: list[str] = []
    entries = resolve_policies(policies, trust_pickle=trust_pickle, only=only, include_shipped=include_shipped,
                               reference=su.reference_policy, notes=notes)
    seeds = su.seeds(quick)
    log(f"leaderboard: suite {su.name} v{su.version}{' (quick)' if quick else ''}: {len(entries)} policies x "
        f"{len(su.conditions)} conditions x {len(seeds)} seeds x {su.duration_s(quick):g} s -> {out_dir}")
    for n in notes:
        log(f"  note: {n}")
    records, stats = run_suite(su, entries, out_dir, quick=quick, use_cache=use_cache, log=log)
    by_name = {e.name: e for e in entries if e.name not in stats.failed}
    summary = aggregate(records, su, [e.name for e in entries if e.name not in stats.failed], seeds, notes)
    versions = package_versions()
    commit = git_commit(REPO_ROOT)
    for r in records:
        r.update({"suite_version": su.version, "suite_hash": su.content_hash, "quick": quick})
    wall = time.perf_counter() - t0
    md, printed = render_markdown(summary, su, by_name, quick, notes, stats, wall)
    prov = {
        "suite": {"path": su.path, "name": su.name, "version": su.version, "content_hash": su.content_hash,
                  "registered": su.registered, "seeds": seeds, "duration_s": su.duration_s(quick),
                  "env": su.env, "quick": quick},
        "metric_convention": su.env.get("metric_convention", "H2"),
        "versions": versions, "commit": commit, "code_fingerprint": code_fingerprint(), "argv": list(sys.argv),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), "wall_s": wall,
        "policies": {e.name: {"policy_id": e.policy_id, "kind": e.kind, "file_sha256": e.file_sha256,
                              "path": e.path, "observation": e.observation} for e in entries},
        "failed": stats.failed, "notes": list(su.grade_notes(quick)) + notes,
        "cache_rule": "reuse a record iff policy id (name + code fingerprint [+ agent file sha256]) and the "
                      "complete environment keywords and the seed match",
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_dir / "leaderboard.md", md)
    atomic_write_text(out_dir / "episodes.csv", _csv_text(records))
    atomic_write_json(out_dir / "episodes.json", {"provenance": prov, "episodes": records})
    atomic_write_json(out_dir / "summary.json", {"provenance": prov, "summary": summary})
    if summary["policies"]:
        focus = [e.name for e in entries if e.kind in ("builtin", "shipped", "file")]
        tradeoff_figure(summary, su, out_dir / "tradeoff.png", focus=focus)
        score_figure(summary, out_dir / "score.png")
    log("")
    log(printed)
    log(f"\nwrote {out_dir}/leaderboard.md (per-policy Tables V-VII), episodes.csv, episodes.json, summary.json, "
        f"tradeoff.png, score.png")
    return {"summary": summary, "records": records, "stats": stats, "entries": entries, "markdown": md,
            "out_dir": out_dir, "suite": su, "wall_s": wall, "notes": notes}


# =========================================================================== command line
def add_arguments(p) -> None:
    p.add_argument("--suite", help=f"suite YAML (default {DEFAULT_SUITE.relative_to(REPO_ROOT)})")
    p.add_argument("--policy", action="extend", nargs="+", default=[], metavar="NAME_OR_PATH",
                   help="extra policy: a known name or a weights-only agent NAME.json (repeatable)")
    p.add_argument("--out", help=f"output directory (default {DEFAULT_OUT.relative_to(REPO_ROOT)}/, with --quick "
                                 f"{DEFAULT_OUT_QUICK.relative_to(REPO_ROOT)}/)")
    p.add_argument("--quick", action="store_true", help="the suite's quick seeds/duration (same grid)")
    p.add_argument("--trust-pickle", action="store_true",
                   help="also load SB3 .zip agents (UNPICKLES them: they can run code; only for files you trust)")
    p.add_argument("--only", action="store_true",
                   help="evaluate only the --policy ones (plus passive and the reference policy)")
    p.add_argument("--no-cache", action="store_true", help="recompute everything (and overwrite the cache)")
    p.add_argument("--no-shipped", action="store_true", help="leave out the shipped agents")


def cli(args) -> int:
    res = run_leaderboard(suite=args.suite, policies=args.policy or [], out=args.out, quick=args.quick,
                          trust_pickle=args.trust_pickle, only=args.only, use_cache=not args.no_cache,
                          include_shipped=not args.no_shipped)
    return 1 if res["stats"].failed else 0


def main(argv: Sequence[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m aero_env.leaderboard")
    add_arguments(p)
    try:
        return cli(p.parse_args(argv))
    except (ValueError, TypeError, KeyError) as exc:
        print(f"leaderboard: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
