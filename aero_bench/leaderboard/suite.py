"""The suite: its schema, validation, content hash and registry.

:func:`load_suite` reads a suite YAML file (default: the built-in ``suite_v1.yml``, package data
of :mod:`aero_bench`; ``"v2"`` names the built-in ``suite_v2.yml``) and :func:`validate_suite`
checks it: an unknown key, a wrong type or an impossible condition is a :class:`SuiteError`
naming the field (``conditions[2].iri``, ``vehicles[1].tables[0].paper_table``).  The content
hash (sha256 of the canonical JSON of the parsed file, ``description`` excluded) must equal
:data:`SUITE_HASHES` ``[version]`` when the version is registered: a changed suite must change
its version.  Unregistered versions run and are labelled so.

A suite is either one vehicle's (top-level ``conditions`` and ``tables``: the quarter car,
``AeroQuarterCar-v0``, as suite v1) or several (``vehicles``: a list of ``{id, env_id,
reference_policy?, conditions, tables}``, suite v2).  Each vehicle is run, scored and reported
on its own: :meth:`Suite.views` gives one single-vehicle :class:`Suite` per vehicle.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any

from agents.seeds import LEADERBOARD_FIRST_SEED

from aero_env import ENV_ID, FULL_CAR_ENV_ID

from aero_bench.leaderboard.paper import PAPER_TABLES, VARY_FIELDS

#: The built-in suites (package data of :mod:`aero_bench`): ``suites/suite_v<N>.yml``.
SUITES_DIR: Traversable = resources.files("aero_bench") / "suites"
#: The default suite, run by ``aero-bench leaderboard`` without ``--suite``.
DEFAULT_SUITE: Traversable = SUITES_DIR / "suite_v1.yml"

#: Registered suites: version -> sha256 of the canonical content (see :func:`suite_hash`).
SUITE_HASHES: dict[int, str] = {
    1: "2fd8baaf8d9df80690c4df8d4b92c4b595f242f9b9e14d14077569e3936aa408",
    2: "a8115e0a33b5565366394b48e5226c9b9413a24b9f18c7bf7b856ba8f7b97084",
    3: "30c200eb450d9b86f95e8bbe4e41a3f208fbd3bb07e7f31cb3c6447804d980db",
}

SUITE_KEYS = ("version", "name", "description", "env", "seeds", "quick", "reference_policy", "conditions", "tables",
              "vehicles", "references")
SUITE_REQUIRED = ("version", "name", "env", "seeds", "reference_policy")
VEHICLE_KEYS = {"id": "str", "env_id": "str", "reference_policy": "str", "conditions": "list", "tables": "list"}
VEHICLE_REQUIRED = ("id", "env_id", "conditions")
#: The environments a vehicle section may name -> the environment keywords that select it (the
#: quarter car's are the defaults: none, so a one-vehicle suite's keywords are suite v1's).
VEHICLE_ENV_KWARGS: dict[str, dict[str, str]] = {ENV_ID: {}, FULL_CAR_ENV_ID: {"vehicle": "full_car"}}
ENV_KEYS = {"control_hz": "number", "physics_hz": "number", "duration_s": "number", "metric_convention": "str",
            "alpha_r": "number"}
CONDITION_KEYS = {"id": "str", "speed_kmh": "number", "iri": "number", "airfoil_area": "number"}
SEEDS_KEYS = {"first": "int", "count": "int"}
QUICK_KEYS = {"seed_count": "int", "duration_s": "number"}
TABLE_KEYS = {"id": "str", "paper_table": "str_or_null", "vary": "str", "conditions": "list"}
MIN_SEEDS, MIN_DURATION_S = 5, 60.0  # a leaderboard-grade suite


class SuiteError(ValueError):
    """A suite file that is malformed; the message names the field."""


@dataclass(frozen=True)
class Condition:
    """One environment condition of the suite (the paper's grid varies these three)."""

    id: str
    speed_kmh: float
    iri: float
    airfoil_area: float

    def as_dict(self) -> dict[str, float]:
        """The condition as environment keywords."""
        return {"speed_kmh": self.speed_kmh, "iri": self.iri, "airfoil_area": self.airfoil_area}


@dataclass(frozen=True)
class SuiteTable:
    """A table of the report (and a panel of the trade-off figure): conditions varying one field."""

    id: str
    paper_table: str | None
    vary: str
    conditions: tuple[str, ...]


@dataclass(frozen=True)
class Vehicle:
    """One vehicle of a suite: its environment, its reference policy, conditions and tables."""

    id: str
    env_id: str
    reference_policy: str
    conditions: tuple[Condition, ...]
    tables: tuple[SuiteTable, ...]

    @property
    def env_kwargs(self) -> dict[str, str]:
        """The environment keywords that select this vehicle (none for the quarter car)."""
        return dict(VEHICLE_ENV_KWARGS[self.env_id])


@dataclass(frozen=True)
class Suite:
    """A validated suite.  ``env`` holds the environment keywords shared by all conditions.

    ``conditions``, ``tables`` and ``reference_policy`` are those of the suite's only vehicle
    (a one-vehicle suite, or a view: :meth:`views`); a suite of several vehicles has none of its
    own (``conditions == ()``) and lists them in ``vehicles``.
    """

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
    vehicles: tuple[Vehicle, ...] = ()
    multi_vehicle: bool = False  # declared with ``vehicles`` (reported per vehicle)
    #: Opt-in references this suite runs (:data:`baselines.policies.SUITE_OPT_IN`: ``mpc``, ``clairvoyant``).
    references: tuple[str, ...] = ()

    @property
    def env_id(self) -> str:
        """The environment of a one-vehicle suite (or view)."""
        return self.vehicles[0].env_id if len(self.vehicles) == 1 else ENV_ID

    def views(self) -> list[tuple[Vehicle, Suite]]:
        """(vehicle, that vehicle's one-vehicle suite) for every vehicle, in the file's order."""
        if not self.multi_vehicle:
            return [(self.vehicles[0], self)]
        return [(v, dataclasses.replace(self, conditions=v.conditions, tables=v.tables,
                                        reference_policy=v.reference_policy, vehicles=(v,), multi_vehicle=False))
                for v in self.vehicles]

    def seeds(self, quick: bool = False) -> list[int]:
        """The road seeds (with ``quick``, the first ``quick.seed_count`` of them)."""
        n = self.quick.get("seed_count", self.seed_count) if quick else self.seed_count
        return list(range(self.first_seed, self.first_seed + n))

    def duration_s(self, quick: bool = False) -> float:
        """The episode length, s (with ``quick``, ``quick.duration_s``)."""
        return float(self.quick.get("duration_s", self.env["duration_s"]) if quick else self.env["duration_s"])

    def env_kwargs(self, cond: Condition, quick: bool = False, observation: str = "sensors") -> dict[str, Any]:
        """The complete environment keywords of ``cond`` (``observation`` only when not the default)."""
        vehicle = self.vehicles[0].env_kwargs if len(self.vehicles) == 1 else {}
        kw = {**self.env, **vehicle, **cond.as_dict(), "duration_s": self.duration_s(quick)}
        if observation != "sensors":
            kw["observation"] = observation
        return kw

    def condition(self, cid: str) -> Condition:
        """The condition with id ``cid`` (KeyError if there is none)."""
        for c in self.conditions:
            if c.id == cid:
                return c
        raise KeyError(cid)

    def grade_notes(self, quick: bool = False) -> list[str]:
        """Warnings for an unregistered suite or one below the minimum for ranked numbers."""
        notes = []
        if not self.registered:
            notes.append(f"suite {self.name!r} version {self.version} is not registered (SUITE_HASHES): "
                         f"not the official leaderboard")
        n, d = len(self.seeds(quick)), self.duration_s(quick)
        if n < MIN_SEEDS or d < MIN_DURATION_S:
            full = f"{len(self.seeds(False))} x {self.duration_s(False):g} s"
            notes.append(f"{'--quick: ' if quick else ''}{n} seeds x {d:g} s per condition is below the minimum for "
                         f"ranked numbers ({MIN_SEEDS} x {MIN_DURATION_S:g} s; this suite's full run is {full}): "
                         "indicative numbers only")
        return notes


def suite_hash(data: dict[str, Any]) -> str:
    """sha256 of the canonical JSON of a parsed suite (``description`` excluded)."""
    canon = {k: v for k, v in data.items() if k != "description"}
    return hashlib.sha256(json.dumps(canon, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


# --------------------------------------------------------------------------- field checks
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
            close = difflib.get_close_matches(str(k), known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SuiteError(f"{where}.{k}: unknown key{hint}; known keys: {known}")
    for k in required:
        if k not in mapping:
            raise SuiteError(f"{where}.{k}: missing required key")


def _check_section(where: str, mapping: Any, kinds: dict[str, str], required: Iterable[str]) -> None:
    """Known keys, required keys present, every value of its kind."""
    _check_keys(where, mapping, kinds, required)
    for k, v in mapping.items():
        _check_type(f"{where}.{k}", v, kinds[k])


# --------------------------------------------------------------------------- the steps of validation
def _validate_header(data: Any, source: str) -> str:
    """Top-level keys, version, name, reference policy; returns the description."""
    _check_keys(source, data, SUITE_KEYS, SUITE_REQUIRED)
    _check_type(f"{source}: version", data["version"], "int")
    if data["version"] < 1:
        raise SuiteError(f"{source}: version: must be a positive integer, got {data['version']!r}")
    _check_type(f"{source}: name", data["name"], "str")
    _check_type(f"{source}: reference_policy", data["reference_policy"], "str")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise SuiteError(f"{source}: description: must be a string")
    return description


def _validate_seeds(seeds: Any, quick: Any, source: str) -> None:
    """``seeds`` (held-out leaderboard roads) and ``quick`` (a subset, another length)."""
    _check_section(f"{source}: seeds", seeds, SEEDS_KEYS, SEEDS_KEYS)
    if seeds["first"] < LEADERBOARD_FIRST_SEED:
        raise SuiteError(f"{source}: seeds.first: {seeds['first']} is not a held-out road seed; leaderboard seeds "
                         f"start at {LEADERBOARD_FIRST_SEED} (agents/seeds.py: lower seeds are used by training and "
                         f"selection)")
    if seeds["count"] < 1:
        raise SuiteError(f"{source}: seeds.count: must be at least 1, got {seeds['count']}")
    _check_section(f"{source}: quick", quick, QUICK_KEYS, ())
    if "seed_count" in quick and not 1 <= quick["seed_count"] <= seeds["count"]:
        raise SuiteError(f"{source}: quick.seed_count: must be in 1..seeds.count={seeds['count']}, "
                         f"got {quick['seed_count']}")


def _validate_condition(c: Any, where: str, env: dict[str, Any], quick: dict[str, Any],
                        vehicle: dict[str, str] | None = None) -> Condition:
    """One condition: its fields, its id, and that it builds an environment (also with ``quick``)."""
    from aero_env.config import make_config

    _check_section(where, c, CONDITION_KEYS, CONDITION_KEYS)
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", c["id"]):
        raise SuiteError(f"{where}.id: {c['id']!r} must be letters, digits, '_', '.' or '-'")
    cond = Condition(c["id"], float(c["speed_kmh"]), float(c["iri"]), float(c["airfoil_area"]))
    for label, dur in (("", env["duration_s"]), (" (quick settings)", quick.get("duration_s", env["duration_s"]))):
        try:
            make_config(**{**env, **(vehicle or {}), **cond.as_dict(), "duration_s": dur})
        except (ValueError, TypeError) as exc:
            raise SuiteError(f"{where}: not a valid environment{label}: {exc}") from None
    return cond


def _validate_conditions(raw: Any, where: str, env: dict[str, Any], quick: dict[str, Any],
                         vehicle: dict[str, str] | None = None) -> list[Condition]:
    """The condition list at ``where``: at least one, ids and (speed, IRI, area) triples unique."""
    _check_type(where, raw, "list")
    if not raw:
        raise SuiteError(f"{where}: must list at least one condition")
    conditions: list[Condition] = []
    for i, c in enumerate(raw):
        at = f"{where}[{i}]"
        cond = _validate_condition(c, at, env, quick, vehicle)
        if any(cond.id == o.id for o in conditions):
            raise SuiteError(f"{at}.id: duplicate condition id {cond.id!r}")
        if any(cond.as_dict() == o.as_dict() for o in conditions):
            raise SuiteError(f"{at}: the same condition as an earlier one ({cond.as_dict()})")
        conditions.append(cond)
    return conditions


def _validate_table(t: Any, where: str, conditions: list[Condition], env_id: str = ENV_ID) -> SuiteTable:
    """One table: its fields, its paper table (of this vehicle), known condition ids, only ``vary`` varying."""
    _check_keys(where, t, TABLE_KEYS, ("id", "vary", "conditions"))
    for k, v in t.items():
        _check_type(f"{where}.{k}", v, TABLE_KEYS[k])
    if t["vary"] not in VARY_FIELDS:
        raise SuiteError(f"{where}.vary: must be one of {list(VARY_FIELDS)}, got {t['vary']!r}")
    pt = t.get("paper_table")
    if pt is not None and pt not in PAPER_TABLES:
        raise SuiteError(f"{where}.paper_table: must be one of {list(PAPER_TABLES)} or null, got {pt!r}")
    if pt is not None and PAPER_TABLES[pt]["env_id"] != env_id:
        mine = [k for k, v in PAPER_TABLES.items() if v["env_id"] == env_id]
        raise SuiteError(f"{where}.paper_table: Table {pt} is the paper's {PAPER_TABLES[pt]['env_id']} table, this "
                         f"vehicle is {env_id} (its tables: {mine})")
    if pt is not None and PAPER_TABLES[pt]["vary"] != t["vary"]:
        raise SuiteError(f"{where}.paper_table: Table {pt} varies {PAPER_TABLES[pt]['vary']}, not {t['vary']}")
    if not t["conditions"]:
        raise SuiteError(f"{where}.conditions: must list at least one condition id")
    by_id = {c.id: c for c in conditions}
    for j, cid in enumerate(t["conditions"]):
        if cid not in by_id:
            raise SuiteError(f"{where}.conditions[{j}]: unknown condition id {cid!r}; known: {sorted(by_id)}")
    members = [by_id[cid] for cid in t["conditions"]]
    for fld in VARY_FIELDS:
        if fld != t["vary"] and len({getattr(c, fld) for c in members}) > 1:
            raise SuiteError(f"{where}.conditions: {fld} must be fixed within a table that varies {t['vary']}")
    return SuiteTable(t["id"], pt, t["vary"], tuple(t["conditions"]))


def _validate_tables(raw: Any, where: str, conditions: list[Condition], env_id: str) -> list[SuiteTable]:
    """The table list at ``where`` (may be absent or empty); table ids unique."""
    raw = raw or []
    _check_type(where, raw, "list")
    tables = [_validate_table(t, f"{where}[{i}]", conditions, env_id) for i, t in enumerate(raw)]
    for i, t in enumerate(tables):
        if any(t.id == o.id for o in tables[:i]):
            raise SuiteError(f"{where}[{i}].id: duplicate table id {t.id!r}")
    return tables


def _validate_vehicle(v: Any, where: str, env: dict[str, Any], quick: dict[str, Any], reference: str) -> Vehicle:
    """One vehicle section: its keys, id, environment, reference policy, conditions and tables."""
    _check_keys(where, v, VEHICLE_KEYS, VEHICLE_REQUIRED)
    for k in ("id", "env_id", "reference_policy"):
        if k in v:
            _check_type(f"{where}.{k}", v[k], VEHICLE_KEYS[k])
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", v["id"]):
        raise SuiteError(f"{where}.id: {v['id']!r} must be letters, digits, '_', '.' or '-'")
    if v["env_id"] not in VEHICLE_ENV_KWARGS:
        raise SuiteError(f"{where}.env_id: must be one of {list(VEHICLE_ENV_KWARGS)}, got {v['env_id']!r}")
    kw = VEHICLE_ENV_KWARGS[v["env_id"]]
    conditions = _validate_conditions(v["conditions"], f"{where}.conditions", env, quick, kw)
    tables = _validate_tables(v.get("tables"), f"{where}.tables", conditions, v["env_id"])
    return Vehicle(v["id"], v["env_id"], v.get("reference_policy", reference), tuple(conditions), tuple(tables))


def _validate_vehicles(data: dict[str, Any], source: str, env: dict[str, Any],
                       quick: dict[str, Any]) -> tuple[list[Vehicle], bool]:
    """(the vehicles, whether declared as ``vehicles``): top-level ``conditions`` / ``tables`` are one quarter car."""
    if "vehicles" in data:
        for k in ("conditions", "tables"):
            if k in data:
                raise SuiteError(f"{source}: {k}: a suite with `vehicles` lists its conditions and tables per "
                                 f"vehicle (vehicles[i].{k}), not at the top level")
        raw = data["vehicles"]
        _check_type(f"{source}: vehicles", raw, "list")
        if not raw:
            raise SuiteError(f"{source}: vehicles: must list at least one vehicle")
        vehicles: list[Vehicle] = []
        for i, v in enumerate(raw):
            veh = _validate_vehicle(v, f"{source}: vehicles[{i}]", env, quick, data["reference_policy"])
            if any(veh.id == o.id for o in vehicles):
                raise SuiteError(f"{source}: vehicles[{i}].id: duplicate vehicle id {veh.id!r}")
            vehicles.append(veh)
        return vehicles, True
    if "conditions" not in data:
        raise SuiteError(f"{source}: conditions: missing required key (or `vehicles`: a list of vehicle sections)")
    conditions = _validate_conditions(data["conditions"], f"{source}: conditions", env, quick)
    tables = _validate_tables(data.get("tables"), f"{source}: tables", conditions, ENV_ID)
    return [Vehicle("quarter_car", ENV_ID, data["reference_policy"], tuple(conditions), tuple(tables))], False


def _validate_references(raw: Any, source: str) -> tuple[str, ...]:
    """``references``: opt-in classical references (:data:`baselines.policies.SUITE_OPT_IN`) the suite runs."""
    from baselines.policies import SUITE_OPT_IN

    _check_type(f"{source}: references", raw, "list")
    for i, name in enumerate(raw):
        if name not in SUITE_OPT_IN:
            raise SuiteError(f"{source}: references[{i}]: {name!r} is not an opt-in reference; known: "
                             f"{list(SUITE_OPT_IN)} (every other classical policy runs in every suite)")
    return tuple(raw)


def _check_registered(data: dict[str, Any], source: str) -> tuple[str, bool]:
    """(content hash, registered); a registered version with another hash is refused."""
    h = suite_hash(data)
    registered = data["version"] in SUITE_HASHES
    if registered and SUITE_HASHES[data["version"]] != h:
        raise SuiteError(
            f"{source}: version: suite version {data['version']} is registered with content hash "
            f"{SUITE_HASHES[data['version']][:16]}..., but this file hashes to {h[:16]}...: the suite was changed "
            f"without changing its version. Restore it, or give it a new version (and register its hash in "
            f"aero_bench.leaderboard.suite.SUITE_HASHES if it is to be an official suite)")
    return h, registered


def validate_suite(data: Any, source: str = "<suite>", check_registry: bool = True) -> Suite:
    """A :class:`Suite` from parsed YAML, or a :class:`SuiteError` naming the offending field."""
    description = _validate_header(data, source)
    env = data["env"]
    _check_section(f"{source}: env", env, ENV_KEYS, ("duration_s",))
    quick = data.get("quick", {}) or {}
    _validate_seeds(data["seeds"], quick, source)
    vehicles, multi = _validate_vehicles(data, source, env, quick)
    references = _validate_references(data.get("references", []), source)
    one = vehicles[0] if not multi else None
    if check_registry:
        h, registered = _check_registered(data, source)
    else:
        h, registered = suite_hash(data), data["version"] in SUITE_HASHES
    return Suite(
        version=data["version"], name=data["name"], description=description.strip(), env=dict(env),
        first_seed=data["seeds"]["first"], seed_count=data["seeds"]["count"], quick=dict(quick),
        reference_policy=data["reference_policy"], conditions=one.conditions if one else (),
        tables=one.tables if one else (), content_hash=h, registered=registered, path=source,
        vehicles=tuple(vehicles), multi_vehicle=multi, references=references,
    )


def builtin_suites() -> list[str]:
    """The names of the built-in suites (``v1``, ``v2``, ...), for ``--suite``."""
    names = [f.name for f in SUITES_DIR.iterdir() if re.fullmatch(r"suite_v\d+\.yml", f.name)]
    return sorted((n[len("suite_"):-len(".yml")] for n in names), key=lambda n: int(n[1:]))


def resolve_suite_path(path: str | os.PathLike | Traversable) -> Path | Traversable:
    """``path`` as a file; a built-in name (``"v2"``, ``"2"``) that is not an existing file is that built-in suite."""
    if not isinstance(path, (str, os.PathLike)):
        return path
    text = os.fspath(path)
    m = re.fullmatch(r"v?(\d+)", str(text))
    if m and not Path(text).exists():
        builtin = SUITES_DIR / f"suite_v{int(m.group(1))}.yml"
        if not builtin.is_file():
            raise SuiteError(f"no built-in suite {text!r}; built-in suites: {builtin_suites()} (or give a YAML file)")
        return builtin
    return Path(text)


def load_suite(path: str | os.PathLike | Traversable | None = None, check_registry: bool = True) -> Suite:
    """Read and validate a suite YAML file (default: the built-in :data:`DEFAULT_SUITE`; ``"v2"``: a built-in one).

    Raises
    ------
    SuiteError
        For a missing file, invalid YAML or an invalid suite (the message names the file and field).
    ImportError
        If pyyaml is not installed (``pip install 'aero-env[rl]'``).
    """
    try:
        import yaml
    except ImportError:
        raise ImportError("reading a suite needs pyyaml: pip install 'aero-env[rl]' (or pyyaml)") from None

    p = DEFAULT_SUITE if path is None else resolve_suite_path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SuiteError(f"suite file {str(p)!r} not found") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise SuiteError(f"{p}: not valid YAML ({exc})") from None
    return validate_suite(data, source=str(p), check_registry=check_registry)
