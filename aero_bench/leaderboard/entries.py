"""Policy resolution: which policies are on the leaderboard, how to build them, how they are identified.

:func:`resolve_policies` gives every classical policy of :func:`aero_bench.registry.known_policies`,
the shipped agents (:data:`agents.zoo.SHIPPED`, by their weights-only files; skipped with a note
when absent) and the ``--policy`` items (names or weights-only ``NAME.json`` files; pickles are
refused unless ``trust_pickle``).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from aero_env import ENV_ID
from aero_env.actuators import ACTUATORS
from aero_env.policy import Policy

from aero_bench import registry
from aero_bench.leaderboard.fingerprint import code_fingerprint


@dataclasses.dataclass(frozen=True)
class Entry:
    """A policy on the leaderboard: how to build it and how its results are identified.

    Attributes
    ----------
    name : str
        Label in the tables (``NAME#2`` for a second, different agent of the same name).
    policy_id : str
        ``name@<code fingerprint>`` (+ the agent files' sha256 for agents): the cache key.
    kind : str
        ``"builtin"`` (``"builtin (<env id>)"`` off the airfoil env), ``"shipped"`` or ``"file"``.
    observation : str
        The policy's observation set.
    build : callable
        Environment keywords -> the :class:`aero_env.policy.Policy` to evaluate.
    file_sha256, path : str or None
        Of an agent file.
    env_id : str
        The environment it acts on (the records' ``env_id``; :func:`on_vehicle` adapts it to another).
    realisable : bool
        False for a reference a car cannot run (``lqr``, ``clairvoyant``): shown marked, not ranked.
    """

    name: str
    policy_id: str
    kind: str
    observation: str
    build: Callable[[dict[str, Any]], Policy]
    file_sha256: str | None = None
    path: str | None = None
    env_id: str = ENV_ID
    realisable: bool = True


def safe_id(text: str) -> str:
    """``text`` with every character unsafe in a directory name replaced by ``_``."""
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", text)


def _build_builtin(name: str, env_kwargs: dict[str, Any]) -> Policy:
    """The classical policy ``name``, built for the suite's control rate when it is rate-specific."""
    return registry.make_policy(name, control_hz=env_kwargs.get("control_hz"))


def builtin_entry(name: str) -> Entry:
    """The entry of a classical policy (its class declares the observation set and environment)."""
    from baselines.policies import POLICIES

    cls = POLICIES[name]
    kind = "builtin" if cls.env_id == ENV_ID else f"builtin ({cls.env_id})"
    return Entry(name=name, policy_id=f"{safe_id(name)}@{code_fingerprint()[:12]}", kind=kind,
                 observation=cls.observation_set, build=functools.partial(_build_builtin, name), env_id=cls.env_id,
                 realisable=bool(getattr(cls, "realisable", True)))


def file_entry(path: str | os.PathLike, trust_pickle: bool = False, kind: str = "file",
               name: str | None = None) -> Entry:
    """An agent file: weights-only pair (or, with ``trust_pickle``, an SB3 zip), loaded once."""
    from agents.weights_only import load_agent

    pol = load_agent(path, trust_pickle=trust_pickle, name=name)
    fid = pol.files_sha256 or "nohash"
    return Entry(name=pol.name, policy_id=f"{safe_id(pol.name)}@{fid[:12]}.{code_fingerprint()[:12]}", kind=kind,
                 observation=pol.observation_set, build=lambda env_kwargs: pol, file_sha256=pol.files_sha256,
                 path=pol.path, env_id=getattr(pol, "env_id", ENV_ID),
                 realisable=bool(getattr(pol, "realisable", True)))


def _shipped_entry(name: str, trust_pickle: bool, notes: list[str]) -> Entry | None:
    """The entry of shipped agent ``name`` (weights-only; its zip only with ``trust_pickle``), or None
    with a note saying why."""
    from agents import zoo

    wo = zoo.weights_only_file(name)
    if wo is not None:
        try:
            return file_entry(wo, kind="shipped", name=name)
        except (ValueError, ImportError) as exc:  # a malformed file, or torch / safetensors missing
            notes.append(f"shipped agent {name!r}: {wo} could not be loaded ({exc}): skipped")
            return None
    pk = zoo.pickle_file(name)
    if pk is not None and trust_pickle:
        return file_entry(pk, trust_pickle=True, kind="shipped", name=name)
    if pk is not None:
        notes.append(f"shipped agent {name!r}: only {pk} (an SB3 zip: pickle) exists, not loaded; export it to "
                     f"the weights-only format with `python -m agents.weights_only export {pk.parent}` "
                     f"(or pass --trust-pickle)")
    return None


def shipped_entries(trust_pickle: bool, notes: list[str], only: Sequence[str] | None = None) -> list[Entry]:
    """The shipped agents (all of :data:`agents.zoo.SHIPPED_NAMES`, both vehicles', or those in ``only``); an
    absent one is a note (a vehicle's report leaves out the other vehicle's agents with a note)."""
    from agents import zoo

    names = [n for n in zoo.SHIPPED_NAMES if only is None or n in only]
    out, missing = [], []
    for name in names:
        entry = _shipped_entry(name, trust_pickle, notes)
        if entry is not None:
            out.append(entry)
        elif zoo.pickle_file(name) is None and zoo.weights_only_file(name) is None:
            missing.append(name)
    if missing:
        notes.append(f"shipped agents {missing}: no weights-only files in agents/zoo/ yet: skipped")
    return out


def _extra_entries(item: str, known: Sequence[str], trust_pickle: bool, notes: list[str]) -> list[Entry]:
    """The entries of one ``--policy`` item: a known name, a shipped agent or an agent file."""
    from agents.zoo import SHIPPED_NAMES

    if item in known:
        return [builtin_entry(item)]
    if item in SHIPPED_NAMES and not Path(item).exists():
        got = shipped_entries(trust_pickle, notes, only=[item])
        if not got:
            raise ValueError(f"shipped agent {item!r} is not available: {notes[-1] if notes else 'no files'}")
        return got
    p = Path(item)
    if not p.exists() and not p.suffix:
        raise ValueError(f"unknown policy {item!r}: not one of {list(known)} and not an agent file "
                         f"(NAME.json + NAME.safetensors)")
    return [file_entry(p, trust_pickle=trust_pickle)]


def _deduplicate(entries: Sequence[Entry]) -> list[Entry]:
    """One entry per policy id; a second, different agent with a taken name becomes ``NAME#2``."""
    seen_ids: set[str] = set()
    names: dict[str, int] = {}
    out = []
    for e in entries:
        if e.policy_id in seen_ids:
            continue
        seen_ids.add(e.policy_id)
        if e.name in names:
            names[e.name] += 1
            e = dataclasses.replace(e, name=f"{e.name}#{names[e.name]}")
        else:
            names[e.name] = 1
        out.append(e)
    return out


def resolve_policies(extra: Sequence[str] = (), trust_pickle: bool = False, only: bool = False,
                     include_shipped: bool = True, reference: str | None = None,
                     notes: list[str] | None = None, references: Sequence[str] = ()) -> list[Entry]:
    """Every known policy + the shipped agents + ``extra`` (names or agent files), de-duplicated.

    The opt-in references (:data:`baselines.policies.SUITE_OPT_IN`) only when the suite lists them
    (``references``) or they are in ``extra``.  With ``only``, just ``extra`` (+ ``passive`` and
    ``reference`` when known, for the score).  Notes (skipped agents) are appended to ``notes``.
    """
    from baselines.policies import SUITE_OPT_IN

    notes = notes if notes is not None else []
    known = registry.known_policies()
    entries: list[Entry] = []
    if not only:
        entries += [builtin_entry(n) for n in known if n not in SUITE_OPT_IN or n in references]
        if include_shipped:
            entries += shipped_entries(trust_pickle, notes)
    else:
        entries += [builtin_entry(n) for n in ("passive", reference) if n and n in known]
    for item in extra:
        entries += _extra_entries(item, known, trust_pickle, notes)
    return _deduplicate(entries)


#: The quarter car's environments (one per actuator: the airfoil's, the damper's): a quarter-car vehicle
#: runs the references of every actuator (the damper's are reported apart, not ranked: suite v1).
QUARTER_CAR_ENV_IDS = tuple(cls.env_id for cls in ACTUATORS.values())


def _build_adapted(build: Callable[[dict[str, Any]], Policy], env_id: str, name: str,
                   env_kwargs: dict[str, Any]) -> Policy:
    return registry.for_env(build(env_kwargs), env_id, name)


def on_vehicle(entry: Entry, env_id: str) -> Entry | str:
    """``entry`` as it runs on a vehicle of environment ``env_id``, or why it does not run there.

    Its own environment: unchanged; the quarter car also runs its other actuators' references
    (the damper's); a quarter-car airfoil policy on the sensors runs on the full car at every
    corner (:func:`aero_bench.registry.for_env`, :class:`aero_env.policy.PerCorner`; kind
    ``"..., per corner"``), or as its design on the full car when it has one
    (:data:`baselines.policies.FULL_CAR_DESIGNS`: ``lqg``, and ``clairvoyant`` although it reads the
    true state; kind ``"..., designed on the full car: ..."``).  The cache keeps the vehicles apart
    through the environment keywords (``vehicle``) and the records' ``env_id``.
    """
    if entry.env_id == env_id or (env_id == ENV_ID and entry.env_id in QUARTER_CAR_ENV_IDS):
        return entry
    how = registry.adaptation(entry.env_id, entry.observation, env_id)
    design = registry.full_car_design(entry.name) if env_id != ENV_ID and entry.env_id == ENV_ID else None
    if how == "per corner" or design is not None:
        kind = f"{entry.kind}, {'designed on the full car: ' + design if design else 'per corner'}"
        return dataclasses.replace(entry, kind=kind, env_id=env_id,
                                   build=functools.partial(_build_adapted, entry.build, env_id, entry.name))
    if how is None and entry.env_id == ENV_ID and entry.observation != "sensors":
        return f"observation {entry.observation!r}: a corner controller reads the sensors"
    return f"acts on {entry.env_id}"


def vehicle_entries(entries: Sequence[Entry], env_id: str, notes: list[str]) -> list[Entry]:
    """The entries that run on a vehicle of ``env_id`` (:func:`on_vehicle`); the others are one note."""
    out, left = [], []
    for e in entries:
        got = on_vehicle(e, env_id)
        if isinstance(got, str):
            left.append(f"{e.name} ({got})")
        else:
            out.append(got)
    if left:
        notes.append(f"not run on {env_id}: {', '.join(left)}")
    return out
