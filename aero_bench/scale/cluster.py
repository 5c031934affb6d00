"""Ray for the commands that scale out: the optional import and the session (local or a cluster).

Without ``--address`` a local Ray instance is started, sized to this machine (every CPU of
:func:`os.cpu_count`, an object store of :data:`LOCAL_OBJECT_STORE_BYTES`, no dashboard) and shut
down at the end; with ``--address`` (``auto``, ``HOST:6379`` or ``ray://HOST:10001``) the command
joins a running cluster (``ray start --head`` ...; ``docs/scale.md``).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from types import ModuleType

#: The extra that installs Ray (``pyproject.toml``; the version is pinned in ``constraints.txt``).
EXTRA = "scale"
INSTALL_HINT = 'pip install -c constraints.txt -e ".[scale]"'
#: The local instance's object store [bytes]: the commands pass policies and records (kilobytes), not data.
LOCAL_OBJECT_STORE_BYTES = 200 * 1024 ** 2


def require_ray(what: str, tune: bool = False) -> ModuleType:
    """The ``ray`` module (with ``ray.tune`` imported when ``tune``), or an ImportError saying how to install it.

    Parameters
    ----------
    what : str
        The command that needs it (``"aero-bench sweep"``), named in the message.
    tune : bool
        Also import Ray Tune (the ``ray[tune]`` part of the extra).
    """
    try:
        import ray

        if tune:
            import ray.tune  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"{what} needs Ray (ray[tune]), which is not installed ({exc}); install the "
                          f"'{EXTRA}' extra: {INSTALL_HINT}") from None
    return ray


def _import_root() -> str:
    """The ``sys.path`` entry the driver imports ``aero_bench`` from (a source checkout or site-packages):
    an import path for the workers, so that they run the driver's code and not another installed copy."""
    import aero_bench

    return os.path.dirname(os.path.dirname(os.path.abspath(aero_bench.__file__)))


def local_init_kwargs() -> dict:
    """``ray.init`` keywords of the local instance: this machine's CPUs, a small object store, no dashboard,
    and the driver's import root first on the workers' ``PYTHONPATH`` (a source checkout runs without an
    install, and a worker never imports another installed copy of the package)."""
    path = os.pathsep.join(p for p in (_import_root(), os.environ.get("PYTHONPATH", "")) if p)
    return {"address": "local", "num_cpus": os.cpu_count() or 1, "object_store_memory": LOCAL_OBJECT_STORE_BYTES,
            "include_dashboard": False, "log_to_driver": False,
            "runtime_env": {"env_vars": {"PYTHONPATH": path}}}


@contextmanager
def ray_session(address: str | None, what: str, tune: bool = False) -> Iterator[ModuleType]:
    """Ray connected for the block: a new local instance (``address`` None) or the cluster at ``address``.

    An instance already initialised in this process (a caller's own ``ray.init``) is used as it is
    and left running.
    """
    ray = require_ray(what, tune=tune)
    if ray.is_initialized():
        yield ray
        return
    if address is None:
        ray.init(**local_init_kwargs())
    else:
        ray.init(address=address, log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()


def cluster_cpus(ray: ModuleType) -> int:
    """The CPUs of the connected instance (all nodes)."""
    return int(ray.cluster_resources().get("CPU", 0))
