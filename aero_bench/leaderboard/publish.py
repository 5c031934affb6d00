"""Publishing a run: its report, its figures and its summary as JSON, under versioned names, into a
directory the site reads (``aero-bench leaderboard --publish docs/results``).

``leaderboard.md`` becomes ``leaderboard_v<N>.md``, ``summary.json`` becomes ``leaderboard_v<N>.json`` and
every figure ``X.png`` becomes ``leaderboard_v<N>_X.png`` (N the suite's version; a ``--quick`` run adds
``_quick`` after it, so it never replaces the full run's files).  The JSON is the run's summary and
provenance with every path made portable (relative to the repository or the working directory, else the
file's name: the sha256 identifies an agent file), the names of the published files (``files``: the site,
:mod:`aero_bench.site`, finds the figures next to it) and each vehicle's conditions and tables (``layout``).
The per-episode records stay in the run's directory.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from aero_env.provenance import atomic_write_bytes, atomic_write_json

from aero_bench.leaderboard.suite import Suite

#: The packages whose files (the shipped agents) are published by their path inside the package tree.
PACKAGES = ("agents", "aero_bench", "aero_env", "baselines")

#: A published summary's file name: ``leaderboard_v<version>[_quick].json``.
PUBLISHED_RE = re.compile(r"^leaderboard_v(\d+)(_quick)?\.json$")


def stem(suite: Suite, quick: bool) -> str:
    """``leaderboard_v<N>`` (``leaderboard_v<N>_quick`` for a ``--quick`` run)."""
    return f"leaderboard_v{suite.version}{'_quick' if quick else ''}"


def _package_dirs() -> list[Path]:
    """The directories holding :data:`PACKAGES` (a checkout's root, or site-packages)."""
    out = []
    for name in PACKAGES:
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.submodule_search_locations:
            out.append(Path(list(spec.submodule_search_locations)[0]).resolve().parent)
    return out


def portable_path(path: str | os.PathLike | None) -> str | None:
    """``path`` relative to the working directory or, for a file of this distribution's packages (a shipped
    agent), from its package's folder (``agents/zoo/ppo/policy.json``), POSIX separators; else its name."""
    if path is None:
        return None
    p = Path(path)
    if not p.is_absolute():
        return p.as_posix()
    for base in (Path.cwd(), *_package_dirs()):
        try:
            return p.resolve().relative_to(base.resolve()).as_posix()
        except ValueError:
            continue
    return p.name


def portable_provenance(prov: dict[str, Any]) -> dict[str, Any]:
    """A copy of a run's provenance with the suite's, the agents' and the command's paths portable."""
    out = json.loads(json.dumps(prov))
    out["suite"]["path"] = portable_path(out["suite"].get("path"))
    for entry in out.get("policies", {}).values():
        entry["path"] = portable_path(entry.get("path"))
    argv = out.get("argv") or []
    out["argv"] = [Path(a).name if i == 0 else (portable_path(a) if os.path.isabs(a) else a)
                   for i, a in enumerate(argv)]
    return out


def suite_layout(suite: Suite) -> dict[str, Any]:
    """Each vehicle's environment, conditions and tables (the paper's layouts), by vehicle id."""
    return {v.id: {"env_id": v.env_id, "reference_policy": view.reference_policy,
                   "conditions": [{"id": c.id, **c.as_dict()} for c in view.conditions],
                   "tables": [{"id": t.id, "paper_table": t.paper_table, "vary": t.vary,
                               "conditions": list(t.conditions)} for t in view.tables]}
            for v, view in suite.views()}


def publish_outputs(out_dir: Path, written: Sequence[str], suite: Suite, quick: bool, dest: str | os.PathLike,
                    log: Callable[[str], None] = print) -> list[str]:
    """Copy the run's report and figures (``written``: the names :mod:`.report` wrote into ``out_dir``) and its
    summary as JSON into ``dest`` under :func:`stem` names; return the names written there."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    name = stem(suite, quick)
    figures = {w: f"{name}_{w}" for w in written if w.endswith(".png")}
    atomic_write_bytes(dest / f"{name}.md", (out_dir / "leaderboard.md").read_bytes())
    for src, dst in figures.items():
        atomic_write_bytes(dest / dst, (out_dir / src).read_bytes())
    data = json.loads((out_dir / "summary.json").read_text(encoding="utf-8"))
    data["provenance"] = portable_provenance(data["provenance"])
    data["files"] = {"markdown": f"{name}.md", "figures": figures}
    data["layout"] = suite_layout(suite)
    atomic_write_json(dest / f"{name}.json", data)
    names = [f"{name}.json", f"{name}.md", *figures.values()]
    log(f"published {', '.join(names)} to {dest}")
    return names


def latest_published(directory: str | os.PathLike) -> Path | None:
    """The published summary of the highest suite version in ``directory`` (a full run before a quick one)."""
    found = []
    for p in Path(directory).glob("leaderboard_v*.json"):
        m = PUBLISHED_RE.match(p.name)
        if m:
            found.append((int(m.group(1)), m.group(2) is None, p))
    return max(found)[2] if found else None
