"""numba's on-disk cache of the kernel, stamped with every module the kernel is built from.

numba keys a cached function by its own source file only.  The kernel is compiled from the
documented functions in other modules (:mod:`aero_env.airfoil`, :mod:`aero_env.reward`, ...)
and reads the layout constants of :mod:`aero_env.kernels.layout`, so a cache entry is valid
only while *all* of those files are unchanged: the locators below add their digest to the
stamp of the kernel's functions, and an edit of any of them recompiles the kernel.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os

from numba.core import caching

#: Modules whose source the compiled kernel depends on.
DEPENDENCIES = (
    "aero_env.airfoil", "aero_env.elementwise", "aero_env.rng", "aero_env.reward", "aero_env.observation",
    "aero_env.dynamics", "aero_env.kernels.layout", "aero_env.kernels.fmath", "aero_env.kernels.jit",
    "aero_env.kernels.epilogue", "aero_env.kernels.numba_step", "aero_env.kernels.draws", "aero_env.kernels.sparsity",
    "aero_env.kernels.sparse_step",
)
_KERNEL_DIR = os.path.dirname(os.path.abspath(__file__))


def _file_stamp(path: str) -> tuple[str, float, int]:
    st = os.stat(path)
    return path, st.st_mtime, st.st_size


@functools.lru_cache(maxsize=8)
def _digest_of(stamps: tuple) -> str:
    h = hashlib.sha256()
    for path, _, _ in stamps:
        with open(path, "rb") as f:
            h.update(f.read())
    return h.hexdigest()


def dependency_digest() -> str:
    """SHA-256 of the sources of :data:`DEPENDENCIES` (re-read when a file changes)."""
    paths = [importlib.util.find_spec(m).origin for m in DEPENDENCIES]
    return _digest_of(tuple(_file_stamp(p) for p in paths))


class _DependencyStamp:
    """Locator mixin: only for the kernel's own files; their stamp includes the dependencies."""

    @classmethod
    def from_function(cls, py_func, py_file):
        if os.path.dirname(os.path.abspath(py_file)) != _KERNEL_DIR:
            return None
        return super().from_function(py_func, py_file)

    def get_source_stamp(self):
        return (super().get_source_stamp(), dependency_digest())


class InTreeDependencyLocator(_DependencyStamp, caching.InTreeCacheLocator):
    """``__pycache__`` next to the kernel (a writable install)."""


class UserWideDependencyLocator(_DependencyStamp, caching.UserWideCacheLocator):
    """numba's user-wide cache directory (a read-only install)."""


class UserProvidedDependencyLocator(_DependencyStamp, caching.UserProvidedCacheLocator):
    """``NUMBA_CACHE_DIR``."""


def install() -> None:
    """Put the dependency-stamped locators first, in numba's own order (idempotent)."""
    classes = caching.CacheImpl._locator_classes
    for cls in (UserWideDependencyLocator, InTreeDependencyLocator, UserProvidedDependencyLocator):
        if cls in classes:
            classes.remove(cls)
        classes.insert(0, cls)  # final order: NUMBA_CACHE_DIR, the tree, the user-wide directory


def _digest_file() -> str:
    from aero_env.kernels import numba_step

    return os.path.join(numba_step.step_serial._cache._cache_path, "aero_env_kernel.digest")


def compile_expected() -> bool:
    """True when the cache holds no kernel built from the current sources (a compile is coming)."""
    try:
        with open(_digest_file(), encoding="ascii") as f:
            return f.read().strip() != dependency_digest()
    except (OSError, AttributeError, UnicodeDecodeError):
        return True


def mark_compiled() -> None:
    """Record that the cached kernel matches the current sources."""
    try:
        path = _digest_file()
        tmp = path + f".{os.getpid()}.tmp"
        with open(tmp, "w", encoding="ascii") as f:
            f.write(dependency_digest())
        os.replace(tmp, path)
    except (OSError, AttributeError):
        pass
