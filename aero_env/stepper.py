"""The step of a batch: the packed model table of its conditions and the step function.

:func:`build_table` packs each distinct condition's model for the backend: the numba kernel's
rows (``kernels.layout.pack_model``, collapsed scheme) and, for the numpy backend, the dense
matrices (``kernels.unpack_model``: any size, any number of corners) or a sequential-scheme
model's data (``kernels.unpack_substeps``).
:func:`step_function` picks the implementation: numpy, or the numba kernel serial, threaded or
adaptive (``kernels.AdaptiveStep``).  Every choice gives the same contract
``fn(mtab, meta, F, I, rec, slopes, W, obs)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from aero_env import kernels as kn
from aero_env.airfoil import lift_params
from aero_env.config import EnvConfig
from aero_env.kernels import layout as kl


@dataclass
class ModelTable:
    """The packed models of a batch's distinct conditions (one row each)."""

    keys: list
    index: dict
    layout: kl.Layout
    mtab: np.ndarray
    meta: np.ndarray
    unpacked: list | None
    #: The numba kernel the table is packed for: ``"fixed"`` (the one-corner model's block structure,
    #: :mod:`aero_env.kernels.numba_step`), ``"sparse"`` (generated from the model's sparsity,
    #: :mod:`aero_env.kernels.sparse_step`) or ``"none"`` (numpy only).
    kernel: str = "fixed"
    #: Scratch rows per slot of the numba kernel (``CHUNK`` or ``SCHUNK`` cars each).
    scratch_rows: int = kl.W_ROWS


def _fits(models: list) -> bool:
    """Whether ``models`` fit the one-corner kernel's fixed block structure."""
    try:
        for m in models:
            kl.check_structure(m)
    except ValueError:
        return False
    return True


def build_table(config: EnvConfig, keys: list, models: list, consts: list, scales: np.ndarray, obs_dim: int, *,
                profile_road: bool, record_mode: int, max_steps: int, store_outputs: bool, n_cars: int,
                numpy_backend: bool, actuator) -> ModelTable:
    """Pack ``models`` (one per condition of ``keys``) with their constants ``consts``."""
    sequential = actuator.scheme == "sequential"
    linear = [actuator.linear_part(m) for m in models]
    R = 0 if profile_road else max(m.noise_factor.shape[1] for m in linear)
    lift_kind, lift = lift_params(config.airfoil)
    lay = kl.make_layout(linear, obs_dim, R, lift.size)
    r = config.reward
    meta = kl.make_meta(
        lay, obs_full=config.observation.kind == "full_state", lift_kind=lift_kind,
        reward_variance=r.mode != "j_rh", comfort=r.comfort_weight > 0, effort=r.effort_weight > 0,
        sensor_noise=config.observation.noise_std > 0, record=record_mode, T=max_steps, profile=profile_road,
        store_outputs=store_outputs, n_cars=n_cars,
    )
    kernel, scratch_rows = "none", kl.W_ROWS
    if sequential:  # the numpy backend's data only (the kernel's packing is for the collapsed scheme)
        mtab = np.zeros((len(models), 1))
        unpacked = [kn.unpack_substeps(m, scales, c, lift) for m, c in zip(models, consts, strict=True)]
    elif "numba" not in actuator.backends:  # numpy only
        mtab = np.zeros((len(models), 1))
        unpacked = [kn.unpack_model(m, scales, c, lift, R) for m, c in zip(models, consts, strict=True)]
    elif _fits(models):  # the one-corner kernel's fixed block structure
        kernel = "fixed"
        mtab = np.stack([kl.pack_model(lay, m, scales, c, lift) for m, c in zip(models, consts, strict=True)])
    elif numpy_backend:
        mtab = np.zeros((len(models), 1))
    else:  # the block-sparse kernel, generated from the models' sparsity
        if profile_road:
            raise ValueError("the block-sparse numba kernel (models that do not fit the one-corner kernel's "
                             "structure) has no profile roads; use backend='numpy'")
        from aero_env.kernels.sparsity import pack_sparse

        kernel = "sparse"
        pack = pack_sparse(lay, meta, models, scales, consts, lift)
        mtab, meta, scratch_rows = pack.mtab, pack.meta, pack.scratch_rows
    if not sequential and "numba" in actuator.backends:
        # (the reset's observation of a C-corner model is the numpy backend's: its data too)
        unpacked = ([kn.unpack_model(m, scales, c, lift, R) for m, c in zip(models, consts, strict=True)]
                    if numpy_backend or kernel == "sparse" else None)
    for u in unpacked or ():
        u["reward"] = config.reward  # (the numpy backend's reward: reward.reward_terms)
    return ModelTable(keys=list(keys), index={k: i for i, k in enumerate(keys)}, layout=lay, mtab=mtab,
                      meta=meta, unpacked=unpacked, kernel=kernel, scratch_rows=scratch_rows)


def step_function(backend: str, threads: Any, n: int, table: ModelTable, previous: Any = None):
    """The step implementation for ``n`` cars (an adaptive chooser already in use is kept)."""
    if backend == "numpy":
        lay, unpacked = table.layout, table.unpacked

        def fn(mtab, meta, F, ix, rec, slopes, W, obs):
            return kn.step_numpy(lay, unpacked, meta, F, ix, rec, slopes, obs)

        return fn
    serial, parallel = _kernels(table)
    if threads == "auto" and n >= kn.PARALLEL_MIN_CARS and kn.numba.config.NUMBA_NUM_THREADS > 1:
        if isinstance(previous, kn.AdaptiveStep) and previous.kernels == (serial, parallel):
            return previous
        return kn.AdaptiveStep(serial, parallel)
    if threads != "auto" and threads > 1:
        return kn.threaded(parallel, threads)
    return serial


def _kernels(table: ModelTable):
    """The (serial, parallel) numba kernels of the table."""
    if table.kernel == "sparse":
        from aero_env.kernels import sparse_step

        return sparse_step.sparse_serial, sparse_step.sparse_parallel
    return kn.step_serial, kn.step_parallel


def scratch_slots(backend: str, fn: Any, n: int, table: ModelTable | None = None) -> int:
    """Scratch slots the step function needs (one per block of chunks when it may run in parallel)."""
    if backend != "numba":
        return 1
    if table is not None and table.kernel == "sparse":
        from aero_env.kernels import sparse_step

        return 1 if fn is sparse_step.sparse_serial else sparse_step.n_blocks(n)
    if fn is not kn.step_serial:
        return kl.n_blocks(n)
    return 1


def scratch_size(table: ModelTable) -> int:
    """Scratch entries per slot of the table's numba kernel."""
    if table.kernel == "sparse":
        from aero_env.kernels.sparsity import SCHUNK

        return table.scratch_rows * SCHUNK
    return kl.W_ROWS * kl.CHUNK
