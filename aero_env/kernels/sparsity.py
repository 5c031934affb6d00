"""The block-sparse kernel's data, generated from a collapsed-scheme model's sparsity.

The kernel of :mod:`aero_env.kernels.sparse_step` serves any collapsed-scheme model with C >= 1
corners (the full car of :mod:`aero_env.full_car`; the quarter car keeps its fused fast path,
:mod:`aero_env.kernels.numba_step`).  Nothing of a vehicle is written into it: the step is two
sparse products, generated here from the model's matrices,

* the transition ``x' = A_ext [x, command, residuals, normals]`` with ``A_ext = [Ad | Bu | G_res of
  each corner (its M sub-steps) | noise factor]`` (:func:`transition_matrix`), and
* the outputs ``y = C_ext [x', command]`` with ``C_ext = [C_out | D_u]`` (:func:`output_matrix`),

plus the elementwise functions per corner (lift residual at each sub-step midpoint, actuator power,
observation, reward terms), whose inputs are found by name (:data:`CORNER_SIGNALS`).

Each product is stored as **row blocks** (:class:`BlockPattern`): the rows are sorted by their
support and cut into blocks of :data:`BLOCK` rows; a block lists the union of its rows' columns in
ascending order, with a dense ``(columns, BLOCK)`` coefficient array (zeros where a row lacks the
column).  Every entry of either product is then the same sum, ``acc = 0; acc += a[r, j] * v[j]`` over
the block's columns in ascending order (fused multiply-adds), whichever way the kernel vectorises
it: over the cars of a chunk (the vector env) or over the rows of a block (one car: the single
env).  So a vector env reproduces single envs bit for bit.  The pattern is the union over the
batch's models (their structural zeros are the same; one layout per batch).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aero_env.dynamics import OUTPUT_NAMES, STREAM_OUTPUT_NAMES
from aero_env.kernels import layout as kl

#: Rows per block (one 512-bit vector of float64).
BLOCK = 8
#: Cars per chunk of the block-sparse kernel (the trip count of its SIMD loops over cars).
SCHUNK = 16
#: The per-corner outputs the kernel reads (looked up by name in each corner's block of outputs).
CORNER_SIGNALS = (
    "tire_deflection", "passive_tire_deflection", "suspension_deflection", "suspension_velocity", "chassis_accel",
    "passive_chassis_accel", "wheel_accel_linear", "road_height", "alpha", "alpha_rate", "alpha_eff",
    "road_holding_signal", "comfort_signal", "passive_road_holding_signal", "passive_comfort_signal",
)
(G_TD, G_PTD, G_SD, G_SV, G_CA, G_PCA, G_WAL, G_ZR, G_ALPHA, G_ARATE, G_AEFF, G_RH, G_CS, G_PRH,
 G_PCS) = range(len(CORNER_SIGNALS))
N_SIG = len(CORNER_SIGNALS)

# header of the kernel's int table after the layout's meta (``layout.M_HEADER`` entries)
_H = ("C", "Q", "NB_A", "O_AROWS", "O_APTR", "O_ACOLS", "NB_Y", "O_YROWS", "O_YPTR", "O_YCOLS", "NR_Y", "O_RROWS",
      "O_RPTR", "O_RCOLS", "O_CHAIN",
      "O_SIG", "NBODY_S", "O_BODY_S", "NBODY_M", "O_BODY_M", "V_A", "V_Y", "V_E", "V_PW", "V_ISC", "V_K", "V_LIFT",
      "W_XN", "W_CMD2", "W_Y", "W_OBS", "W_SN", "W_ACT", "W_RHN", "W_CN", "W_VN", "W_PW", "W_SIG", "W_REW",
      "W_TROAD", "W_TCOMF", "W_TEFF", "W_ACC", "W_ROWS", "V_YR", "O_RECSIG", "O_STRSIG", "A_ACT", "A_CMD", "A_SIG",
      "A_RHN", "A_CN", "A_VN", "A_REW", "A_TROAD", "A_TCOMF", "A_TEFF")
(H_C, H_Q, H_NB_A, H_O_AROWS, H_O_APTR, H_O_ACOLS, H_NB_Y, H_O_YROWS, H_O_YPTR, H_O_YCOLS, H_NR_Y, H_O_RROWS,
 H_O_RPTR, H_O_RCOLS, H_O_CHAIN,
 H_O_SIG, H_NBODY_S, H_O_BODY_S, H_NBODY_M, H_O_BODY_M, H_V_A, H_V_Y, H_V_E, H_V_PW, H_V_ISC, H_V_K, H_V_LIFT,
 H_W_XN, H_W_CMD2, H_W_Y, H_W_OBS, H_W_SN, H_W_ACT, H_W_RHN, H_W_CN, H_W_VN, H_W_PW, H_W_SIG, H_W_REW,
 H_W_TROAD, H_W_TCOMF, H_W_TEFF, H_W_ACC, H_W_ROWS, H_V_YR, H_O_RECSIG, H_O_STRSIG, H_A_ACT, H_A_CMD, H_A_SIG,
 H_A_RHN, H_A_CN, H_A_VN, H_A_REW, H_A_TROAD, H_A_TCOMF, H_A_TEFF) = range(kl.M_HEADER, kl.M_HEADER + len(_H))
H_END = kl.M_HEADER + len(_H)


def _per_corner_columns(a: np.ndarray, C: int) -> np.ndarray:
    """A per-corner input matrix as (rows, C) (a one-corner model's is a vector)."""
    a = np.asarray(a, dtype=float)
    return a[:, None] if C == 1 else a


def transition_matrix(m, R: int) -> np.ndarray:
    """``A_ext`` (S, S + C + C M + R): the transition, the commands, each corner's residual lift over
    its M sub-steps (corner c, sub-step j at column S + C + c M + j) and the road noise (padded to the
    batch's rank ``R``)."""
    S, C = m.Ad.shape[0], len(m.chain_states)
    G = np.asarray(m.G_res, dtype=float)  # (M, S) or (M, S, C)
    if G.ndim == 2:
        G = G[:, :, None]
    res = np.concatenate([G[:, :, c].T for c in range(C)], axis=1)  # (S, C M)
    L = np.zeros((S, R))
    L[:, :m.noise_factor.shape[1]] = m.noise_factor
    return np.concatenate([m.Ad, _per_corner_columns(m.Bu, C), res, L], axis=1)


def output_matrix(m) -> np.ndarray:
    """``C_ext`` (P, S + C): the outputs of the new state and the commands."""
    return np.concatenate([m.C_out, _per_corner_columns(m.D_u, len(m.chain_states))], axis=1)


@dataclass(frozen=True)
class BlockPattern:
    """Row blocks of a sparse matrix (module docstring).

    ``rows`` (nb * BLOCK,): the rows of each block in order (-1 pads the last block); ``ptr``
    (nb + 1,): block b's columns are ``cols[ptr[b]:ptr[b + 1]]`` (ascending)."""

    shape: tuple[int, int]
    rows: np.ndarray
    ptr: np.ndarray
    cols: np.ndarray

    @property
    def n_blocks(self) -> int:
        return self.ptr.size - 1

    def values(self, a: np.ndarray) -> np.ndarray:
        """The coefficients of ``a`` in the pattern, (len(cols), BLOCK) flattened; raises if ``a`` has a
        non-zero outside it."""
        a = np.asarray(a, dtype=float)
        if a.shape != self.shape:
            raise ValueError(f"matrix of shape {a.shape} does not fit the pattern's {self.shape}")
        ap = np.concatenate([a, np.zeros((1, a.shape[1]))])  # row -1: the padding
        out = np.zeros((self.cols.size, BLOCK))
        covered = 0
        for b in range(self.n_blocks):
            rows = self.rows[b * BLOCK:(b + 1) * BLOCK]
            cols = self.cols[self.ptr[b]:self.ptr[b + 1]]
            out[self.ptr[b]:self.ptr[b + 1]] = ap[rows][:, cols].T
            covered += np.count_nonzero(ap[rows][:, cols])
        if covered != np.count_nonzero(a):
            raise ValueError("the matrix has non-zeros outside the batch's block pattern")
        return out.reshape(-1)


def block_pattern(mask: np.ndarray) -> BlockPattern:
    """The row blocks of the non-zero pattern ``mask`` (rows, cols): rows sorted by their first
    column, their count and their columns, cut into blocks of :data:`BLOCK`."""
    mask = np.asarray(mask, dtype=bool)
    n = mask.shape[0]
    cols_of = [tuple(np.flatnonzero(r)) for r in mask]
    order = sorted(range(n), key=lambda i: (cols_of[i][:1], len(cols_of[i]), cols_of[i]))
    nb = (n + BLOCK - 1) // BLOCK
    rows = np.full(nb * BLOCK, -1, dtype=np.int64)
    rows[:n] = order
    ptr = [0]
    cols: list[int] = []
    for b in range(nb):
        blk = [r for r in rows[b * BLOCK:(b + 1) * BLOCK] if r >= 0]
        c = np.flatnonzero(mask[blk].any(axis=0))
        cols.extend(int(v) for v in c)
        ptr.append(len(cols))
    return BlockPattern(mask.shape, rows, np.array(ptr, dtype=np.int64), np.array(cols, dtype=np.int64))


@dataclass(frozen=True)
class RowPattern:
    """Chosen rows of a sparse matrix, each with its own non-zero columns (the outputs' product of the
    vector env, :func:`aero_env.kernels.sparse_step._product_rows`).

    ``rows`` (nr,): the rows, longest first; ``ptr`` (nr + 1,): row i's columns are ``cols[ptr[i]:ptr[i + 1]]``
    (ascending, so that each entry's sum has the block pattern's order without its zero terms: the same bits)."""

    shape: tuple[int, int]
    rows: np.ndarray
    ptr: np.ndarray
    cols: np.ndarray

    def values(self, a: np.ndarray) -> np.ndarray:
        """The coefficients of ``a`` at the pattern's entries, (len(cols),)."""
        a = np.asarray(a, dtype=float)
        if a.shape != self.shape:
            raise ValueError(f"matrix of shape {a.shape} does not fit the pattern's {self.shape}")
        row_of = np.repeat(self.rows, np.diff(self.ptr))
        if np.count_nonzero(a[self.rows]) != np.count_nonzero(a[row_of, self.cols]):
            raise ValueError("the matrix has non-zeros outside the batch's row pattern")
        return a[row_of, self.cols]


def row_pattern(mask: np.ndarray, rows) -> RowPattern:
    """The non-zero columns of the ``rows`` of ``mask`` (rows, cols), the rows longest first."""
    mask = np.asarray(mask, dtype=bool)
    rows = sorted({int(r) for r in rows}, key=lambda r: (-int(mask[r].sum()), r))
    cols = [np.flatnonzero(mask[r]) for r in rows]
    ptr = np.concatenate([[0], np.cumsum([c.size for c in cols])]).astype(np.int64)
    return RowPattern(mask.shape, np.array(rows, dtype=np.int64), ptr,
                      np.concatenate(cols).astype(np.int64) if cols else np.zeros(0, dtype=np.int64))


def read_output_rows(m, store_outputs: bool) -> np.ndarray:
    """The output rows a step needs: every one when the outputs are stored, else those the kernel reads
    (:data:`CORNER_SIGNALS` of each corner, the body's sensors and metric signals)."""
    if store_outputs:
        return np.arange(m.C_out.shape[0])
    sig = corner_signal_rows(m)
    rows = set(sig[sig >= 0].tolist()) | set(getattr(m, "body_sensor_rows", ()))
    rows |= set(getattr(m, "body_metric_rows", ()))
    return np.array(sorted(rows), dtype=np.int64)


def corner_signal_rows(m) -> np.ndarray:
    """(C, N_SIG) output rows of :data:`CORNER_SIGNALS` per corner (-1: not an output of this model)."""
    C = len(m.chain_states)
    out = np.full((C, N_SIG), -1, dtype=np.int64)
    P = m.C_out.shape[0]
    for c in range(C):
        for i, name in enumerate(CORNER_SIGNALS):
            if C == 1:
                row = STREAM_OUTPUT_NAMES.index(name) if name in STREAM_OUTPUT_NAMES else -1
            elif name in OUTPUT_NAMES:
                row = c * len(OUTPUT_NAMES) + OUTPUT_NAMES.index(name)
            else:
                row = -1
            out[c, i] = row if row < P else -1
        passive = getattr(m, "passive_signal_rows", None)
        if C > 1 and passive is not None:
            out[c, G_PRH], out[c, G_PCS] = passive[c]
    return out


@dataclass
class SparsePack:
    """The block-sparse kernel's tables of a batch: ``mtab`` (one float row per model) and ``meta``
    (the layout's meta, then the header ``H_*`` and the int arrays)."""

    mtab: np.ndarray
    meta: np.ndarray
    scratch_rows: int


def pack_sparse(lay: kl.Layout, meta0: np.ndarray, models: list, scales: np.ndarray, consts: list,
                lift: np.ndarray) -> SparsePack:
    """Pack the batch's ``models`` (one layout ``lay``, the layout's ``meta0``) for the block-sparse kernel."""
    m0 = models[0]
    S, P, M, R, D, C = lay.S, lay.P, lay.M, lay.R, lay.D, lay.C
    A = [transition_matrix(m, R) for m in models]
    Y = [output_matrix(m) for m in models]
    pa = block_pattern(np.any([a != 0 for a in A], axis=0))
    ymask = np.any([y != 0 for y in Y], axis=0)
    py = block_pattern(ymask)
    pr = row_pattern(ymask, read_output_rows(m0, meta0[kl.M_STORE_Y] != 0))
    Q = A[0].shape[1]
    ints: list[np.ndarray] = []
    head = np.zeros(H_END - kl.M_HEADER, dtype=np.int64)
    pos = H_END

    def put(key: int, arr) -> None:
        nonlocal pos
        arr = np.asarray(arr, dtype=np.int64).reshape(-1)
        head[key - kl.M_HEADER] = pos
        ints.append(arr)
        pos += arr.size

    # scratch rows (SCHUNK cars each): the transition's input [x, command, residuals, normals], the new
    # state with a copy of the commands (the outputs' input), a padding row, the outputs, a padding row, ...
    w = {}
    r = Q
    for name, size in (("XN", S), ("CMD2", C), ("PAD_A", 1), ("Y", P), ("PAD_Y", 1), ("OBS", D), ("SN", D),
                       ("ACT", C), ("RHN", C), ("CN", C), ("VN", C), ("PW", C), ("SIG", 1), ("REW", 1),
                       ("TROAD", 1), ("TCOMF", 1), ("TEFF", 1), ("ACC", BLOCK)):
        w[name] = r
        r += size
    n_rows = r
    # the block rows (relative to the product's first output row): padding writes to the padding row
    a_rows = np.where(pa.rows >= 0, pa.rows, w["PAD_A"] - w["XN"])
    put(H_O_AROWS, a_rows)
    put(H_O_APTR, pa.ptr)
    put(H_O_ACOLS, pa.cols)
    put(H_O_YROWS, np.where(py.rows >= 0, py.rows, w["PAD_Y"] - w["Y"]))
    put(H_O_YPTR, py.ptr)
    put(H_O_YCOLS, py.cols)
    put(H_O_RROWS, pr.rows)
    put(H_O_RPTR, pr.ptr)
    put(H_O_RCOLS, pr.cols)
    put(H_O_CHAIN, np.asarray(m0.chain_states, dtype=np.int64))
    sig = corner_signal_rows(m0)
    put(H_O_SIG, sig)
    body_s = list(getattr(m0, "body_sensor_rows", ()))
    body_m = list(getattr(m0, "body_metric_rows", ()))
    put(H_O_BODY_S, body_s + [0])
    put(H_O_BODY_M, body_m + [0])
    # the recorded signals per corner (layout.RECORDED): corner signal index, or -1 command, -2 power
    rec_map = {"tire_deflection": G_TD, "passive_tire_deflection": G_PTD, "chassis_accel": G_CA,
               "passive_chassis_accel": G_PCA, "road_height": G_ZR, "alpha": G_ALPHA, "alpha_command": -1,
               "power": -2}
    put(H_O_RECSIG, [rec_map[n] for n in kl.RECORDED])
    # the streamed signals per corner (layout.STREAMED), the same way
    str_map = {**rec_map, "road_holding_signal": G_RH, "passive_road_holding_signal": G_PRH, "comfort_signal": G_CS,
               "passive_comfort_signal": G_PCS}
    put(H_O_STRSIG, [str_map[n] for n in kl.STREAMED])
    aux = lay.aux
    for key, v in ((H_A_ACT, aux.act), (H_A_CMD, aux.cmd), (H_A_SIG, aux.sigma), (H_A_RHN, aux.rhn),
                   (H_A_CN, aux.cn), (H_A_VN, aux.vn), (H_A_REW, aux.rew), (H_A_TROAD, aux.troad),
                   (H_A_TCOMF, aux.tcomf), (H_A_TEFF, aux.teff)):
        head[key - kl.M_HEADER] = v
    for key, v in ((H_C, C), (H_Q, Q), (H_NB_A, pa.n_blocks), (H_NB_Y, py.n_blocks), (H_NR_Y, pr.rows.size),
                   (H_NBODY_S, len(body_s)), (H_NBODY_M, len(body_m)), (H_W_ROWS, n_rows)):
        head[key - kl.M_HEADER] = v
    for name in ("XN", "CMD2", "Y", "OBS", "SN", "ACT", "RHN", "CN", "VN", "PW", "SIG", "REW", "TROAD", "TCOMF",
                 "TEFF", "ACC"):
        head[globals()[f"H_W_{name}"] - kl.M_HEADER] = w[name]
    # float rows: block values of both products, the outputs' row values, midpoint maps, 1 / scales, constants,
    # lift curve
    n_a, n_y = pa.cols.size * BLOCK, py.cols.size * BLOCK
    offs = np.cumsum([0, n_a, n_y, pr.cols.size, M * C * 5, M * C * 10, D, kl.N_K])
    for key, o in zip((H_V_A, H_V_Y, H_V_YR, H_V_E, H_V_PW, H_V_ISC, H_V_K, H_V_LIFT), offs, strict=True):
        head[key - kl.M_HEADER] = o
    K = int(offs[-1]) + lift.size
    mtab = np.zeros((len(models), max(K, 1)))
    inv_scales = 1.0 / np.asarray(scales, dtype=float)
    for i, (m, k) in enumerate(zip(models, consts, strict=True)):
        E = np.asarray(m.E_mid, dtype=float).reshape(M, C, 5)
        Ep = np.asarray(m.E_power, dtype=float).reshape(M, C, 2, 5)
        row = [pa.values(A[i]), py.values(Y[i]), pr.values(Y[i]), E.reshape(-1), Ep.reshape(-1), inv_scales,
               np.array([k[name] for name in kl.CONSTANTS], dtype=float), np.asarray(lift, dtype=float)]
        mtab[i, :K] = np.concatenate(row)
    meta = np.concatenate([np.asarray(meta0, dtype=np.int64), head] + ints)
    return SparsePack(mtab=mtab, meta=meta, scratch_rows=n_rows)
