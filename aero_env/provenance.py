"""Provenance of results (versions, commit) and crash-safe file writing.

Files written here are created with the usual mode ``0o666 & ~umask`` (not the 0600 of a bare
:func:`tempfile.mkstemp`), and JSON is strict (RFC 8259): NaN and infinities are written as
``null`` (:func:`strict_json`), never as the bare ``NaN`` / ``Infinity`` tokens other parsers refuse.
:func:`check_writable_file` / :func:`check_writable_dir` let a command refuse an unwritable output
before it starts working.
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

PACKAGES = ("aero-env", "gymnasium", "numpy", "scipy", "control", "slycot", "stable-baselines3", "torch")


def package_versions() -> dict[str, str | None]:
    """Installed versions of the packages results depend on (None if absent)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_commit(path: str | os.PathLike | None = None) -> str | None:
    """Commit of the git checkout the code runs from (``-dirty`` with uncommitted changes), or None.

    ``path`` defaults to this package's directory.  None when that directory is not a tracked
    part of a git work tree (an installed wheel, even one inside some other repository's
    virtual environment) or git is unavailable.
    """
    here = Path(path) if path else Path(__file__).resolve().parent

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", *args], cwd=here, capture_output=True, text=True, timeout=5)

    try:
        tracked = git("ls-files", "--error-unmatch", "--", ".")
        if tracked.returncode != 0 or not tracked.stdout.strip():
            return None
        sha = git("rev-parse", "HEAD")
        if sha.returncode != 0:
            return None
        dirty = git("status", "--porcelain", "--untracked-files=no")
        return sha.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def provenance(**extra: Any) -> dict[str, Any]:
    """Versions (including aero-env's), commit (None outside a git checkout), command line, plus ``extra``."""
    return {"versions": package_versions(), "commit": git_commit(), "argv": list(sys.argv), **extra}


def _umask() -> int:
    """The process's umask (from /proc on Linux; elsewhere by setting and restoring it)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode a plain ``open(path, "w")`` would create a file with: ``0o666 & ~umask``."""
    return 0o666 & ~_umask()


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename (never half-written).

    The file gets the mode ``0o666 & ~umask`` (:func:`file_mode`), as ``open()`` would give it.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        os.fchmod(fd, file_mode())  # mkstemp creates 0600 whatever the umask
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented strict JSON (:func:`strict_json`) atomically."""
    atomic_write_text(path, dumps_strict(obj, indent=2) + "\n")


def dumps_strict(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`strict_json` (``obj``) with ``allow_nan=False``: valid JSON for every parser."""
    return json.dumps(strict_json(obj), allow_nan=False, **kwargs)


def strict_json(o: Any) -> Any:
    """``o`` with numpy scalars/arrays as Python numbers/lists, paths as strings, tuples as lists and
    every NaN or infinity as None (JSON ``null``); a :class:`TypeError` names anything else."""
    import numpy as np

    if isinstance(o, bool) or o is None or isinstance(o, (str, int)):
        return o
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: strict_json(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [strict_json(v) for v in o]
    if isinstance(o, (np.ndarray, np.generic)):
        return strict_json(o.tolist())
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_dir_usable(d: Path, what: str, target: Path) -> None:
    if not d.is_dir():
        raise ValueError(f"{what} {str(target)!r}: {str(d)!r} is not a directory")
    if not os.access(d, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {str(target)!r}: directory {str(d)!r} is not writable")


def check_writable_file(path: str | os.PathLike, what: str = "output file") -> Path:
    """Refuse (ValueError naming ``what`` and the path) a file output that cannot be written.

    The target must not be a directory; its directory (or, when that does not exist yet, the
    nearest existing ancestor, since the atomic writers create missing parents) must be a
    writable directory.  Nothing is created.
    """
    p = Path(path)
    if str(path) == "" or p.name in ("", ".", ".."):
        raise ValueError(f"{what} {str(path)!r}: not a file name")
    if p.is_dir():
        raise ValueError(f"{what} {str(p)!r} is a directory")
    if p.exists() and not p.is_file():
        raise ValueError(f"{what} {str(p)!r} exists and is not a regular file")
    _check_dir_usable(_nearest_existing(p.parent if str(p.parent) else Path(".")), what, p)
    return p


def check_writable_dir(path: str | os.PathLike, what: str = "output directory") -> Path:
    """Refuse (ValueError naming ``what`` and the path) an output directory that cannot be written:
    it must be a writable directory, or not exist under a writable existing ancestor.  Nothing is created."""
    p = Path(path)
    if str(path) == "":
        raise ValueError(f"{what} {str(path)!r}: empty path")
    if p.exists() and not p.is_dir():
        raise ValueError(f"{what} {str(p)!r} exists and is not a directory")
    _check_dir_usable(_nearest_existing(p), what, p)
    return p
