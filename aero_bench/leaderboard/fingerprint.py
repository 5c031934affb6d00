"""The code fingerprint: what identifies the code and packages that produce the numbers.

sha256 over the installed versions of the packages (:func:`aero_env.provenance.package_versions`)
and the files of the simulator and the baselines, found through the imported packages
(``module.__file__``), so it is the same from a source checkout and from an installed wheel:

* ``aero_env/**/*.py`` except the reporting modules :data:`REPORTING_FILES`;
* ``baselines/**`` sources and data (:data:`BASELINE_SUFFIXES`);
* ``agents/weights_only.py`` and ``agents/residual.py`` (the agents' actor, and the residual on ``lqg`` around it).

Each file enters with its name relative to its package's parent (``aero_env/core.py``).
"""

from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path
from types import ModuleType

from aero_env.provenance import package_versions

#: aero_env modules whose content does not change any number (excluded from the fingerprint).
REPORTING_FILES = ("stats.py", "render.py", "provenance.py")
BASELINE_SUFFIXES = (".py", ".npz", ".json", ".yml", ".yaml", ".csv")


def _package_dir(module: ModuleType) -> Path:
    return Path(module.__file__).resolve().parent


def fingerprint_files() -> list[tuple[str, Path]]:
    """(relative name, path) of every file of the fingerprint, sorted by name."""
    import aero_env
    import agents.residual
    import agents.weights_only
    import baselines

    out: list[tuple[str, Path]] = []
    env_dir = _package_dir(aero_env)
    out += [(f"aero_env/{f.relative_to(env_dir).as_posix()}", f) for f in env_dir.rglob("*.py")
            if not (f.parent == env_dir and f.name in REPORTING_FILES)]
    base_dir = _package_dir(baselines)
    out += [(f"baselines/{f.relative_to(base_dir).as_posix()}", f) for f in base_dir.rglob("*")
            if f.is_file() and f.suffix in BASELINE_SUFFIXES]
    for mod in (agents.weights_only, agents.residual):
        f = Path(mod.__file__).resolve()
        out.append((f"agents/{f.name}", f))
    return sorted((n, f) for n, f in out if "__pycache__" not in f.parts)


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """sha256 of the code and packages that produce the numbers (the cache's invalidation key)."""
    h = hashlib.sha256()
    h.update(json.dumps(package_versions(), sort_keys=True).encode())
    for name, f in fingerprint_files():
        h.update(name.encode() + b"\0")
        h.update(hashlib.sha256(f.read_bytes()).digest())
    return h.hexdigest()
