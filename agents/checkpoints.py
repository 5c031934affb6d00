"""Crash-safe model directories and the pointers of a run directory.

A model directory (``checkpoints/step_000123456/``, ``best/step_000100000/``) is built under a
temporary name and renamed into place once complete, so it either exists whole or not at all;
it is never modified afterwards.  ``latest.json`` and ``best.json`` at the run root point to
one (written with :func:`aero_env.provenance.atomic_write_json`); older directories are deleted
only after the pointer moved on.  Readers follow the pointers, so no crash leaves a pointer to
a half-written model.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path
from typing import Any

from aero_env.provenance import atomic_write_json, dumps_strict

from agents.envs import get_rng_states
from agents.zoo import META_FILE, MODEL_FILE, VECNORM_FILE

REPLAY_FILE = "replay_buffer.pkl"
RNG_FILE = "env_rng.json"


def _fsync_dir(d: Path) -> None:
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _fsync_tree(d: Path) -> None:
    for f in d.iterdir():
        if f.is_file():
            with open(f, "rb") as fh:
                os.fsync(fh.fileno())
    _fsync_dir(d)


def save_model_dir(dest: Path, model, vecnorm, meta: dict[str, Any], *, replay_buffer: bool = False,
                   rng: bool = False) -> Path:
    """Write model (+ normalisation, meta, optional replay buffer and env RNG states) to ``dest``."""
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.parent / f".{dest.name}.tmp-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    try:
        model.save(tmp / MODEL_FILE)
        if vecnorm is not None:
            vecnorm.save(tmp / VECNORM_FILE)
        if replay_buffer and getattr(model, "replay_buffer", None) is not None:
            model.save_replay_buffer(tmp / REPLAY_FILE)
        if rng:
            states = get_rng_states(model.get_env())
            if states is not None:
                (tmp / RNG_FILE).write_text(dumps_strict(states))
        meta_plain = json.loads(json.dumps({**meta, "saved_unix": time.time()}, default=str))  # (str() of the rest)
        (tmp / META_FILE).write_text(dumps_strict(meta_plain, indent=2) + "\n")
        _fsync_tree(tmp)
        if dest.exists():  # same step saved twice (e.g. final == periodic): swap it out
            trash = dest.parent / f".{dest.name}.old-{os.getpid()}"
            os.replace(dest, trash)
            os.replace(tmp, dest)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.replace(tmp, dest)
        _fsync_dir(dest.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return dest


def write_pointer(run_dir: Path, name: str, target: Path, **info: Any) -> None:
    """Atomically point ``run_dir/<name>.json`` at ``target`` (a model directory)."""
    atomic_write_json(Path(run_dir) / f"{name}.json",
                      {"path": os.path.relpath(target, run_dir), **info})


def read_pointer(run_dir: Path, name: str) -> dict[str, Any] | None:
    f = Path(run_dir) / f"{name}.json"
    if not f.exists():
        return None
    return json.loads(f.read_text())


def prune(parent: Path, keep: int, protect: tuple[Path, ...] = ()) -> None:
    """Delete all but the ``keep`` newest ``step_*`` directories of ``parent`` (and stale temporaries)."""
    parent = Path(parent)
    if not parent.exists():
        return
    protect_set = {Path(p).resolve() for p in protect}
    dirs = sorted(d for d in parent.iterdir() if d.is_dir() and d.name.startswith("step_"))
    for d in dirs[:-keep] if keep > 0 else dirs:
        if d.resolve() not in protect_set:
            shutil.rmtree(d, ignore_errors=True)
    for d in parent.iterdir():
        if d.name.startswith(".step_") and (".tmp-" in d.name or ".old-" in d.name):
            shutil.rmtree(d, ignore_errors=True)


def step_name(num_timesteps: int) -> str:
    return f"step_{int(num_timesteps):010d}"
