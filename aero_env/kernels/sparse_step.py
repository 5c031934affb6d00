"""The block-sparse numba kernel: one control step of N cars of any collapsed-scheme model with C >= 1
corners (the full car), driven by the data of :mod:`aero_env.kernels.sparsity`.

Nothing of a vehicle is written here.  The step: clip the actions and scale them to commands; each
corner's lift residual at each sub-step midpoint (``airfoil.lift_residual_force_of`` of the chain's
``E_mid`` map); the road normals (``rng``); the transition and the outputs as the two block-sparse
products of :mod:`~aero_env.kernels.sparsity`; per corner the observation (``observation``), the reward
terms (``reward``), the actuator power (``airfoil.actuator_power_of``), the records or streaming sums of
``layout.RECORDED`` / ``STREAMED``, then the body's.  The elementwise functions are the documented ones,
compiled (:func:`aero_env.kernels.jit.compiled`), as in :mod:`~aero_env.kernels.numba_step`.

Cars go in chunks of ``SCHUNK``; every loop over a chunk's cars runs the same operations for every
car.  The products have two loop orders giving the same bits: over the cars of a chunk, a block's
8 rows in registers (:func:`_product_cars`), and, for a chunk of one car (the single env), over a
block's rows, one tuple of 8 sums (one 512-bit vector) per block, four blocks at a time
(:func:`_product_one`).  Each entry is ``acc = 0; acc += a_j v_j`` over the block's columns in order,
fused multiply-adds, in both.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from aero_env import airfoil, observation, reward, rng
from aero_env.airfoil import LIFT_CUBIC, LIFT_LINEAR, LIFT_TABLE
from aero_env.kernels.fmath import _ONE, PRIMITIVES, PRIMITIVES_OCTANT, U, outside_octant
from aero_env.kernels.jit import compiled, ijit, kjit, rjit, vjit
from aero_env.kernels.layout import (
    I_MODEL,
    I_NKEY,
    I_SKEY,
    I_T,
    K_AMAX,
    K_CD0,
    K_HK,
    K_INERTIA,
    K_INVCDDEN,
    K_INVMU,
    K_KV,
    K_NSTD,
    K_SAT,
    K_STATIC,
    K_WC,
    K_WE,
    M_COMFORT,
    M_D,
    M_EFFORT,
    M_LIFT,
    M_M,
    M_N,
    M_NLIFT,
    M_OBS_FULL,
    M_P,
    M_R,
    M_RECORD,
    M_REWARD_VAR,
    M_S,
    M_SENSOR_NOISE,
    M_STBASE,
    M_STORE_Y,
    M_T,
    M_YBASE,
    M_ABASE,
    N_STREAM,
    PARALLEL_BLOCK_CHUNKS,
    RECORD_NONE,
    RECORD_WELCH,
    ST_LIFT,
    ST_PLIFT,
    ST_SAT,
)
from aero_env.kernels.sparsity import (
    BLOCK,
    G_AEFF,
    G_ALPHA,
    G_ARATE,
    G_CA,
    G_CS,
    G_PTD,
    G_RH,
    G_SD,
    G_SV,
    G_TD,
    G_WAL,
    H_A_ACT,
    H_A_CMD,
    H_A_CN,
    H_A_REW,
    H_A_RHN,
    H_A_SIG,
    H_A_TCOMF,
    H_A_TEFF,
    H_A_TROAD,
    H_A_VN,
    H_C,
    H_NB_A,
    H_NB_Y,
    H_NR_Y,
    H_NBODY_M,
    H_NBODY_S,
    H_O_ACOLS,
    H_O_APTR,
    H_O_AROWS,
    H_O_BODY_M,
    H_O_BODY_S,
    H_O_CHAIN,
    H_O_RECSIG,
    H_O_SIG,
    H_O_STRSIG,
    H_O_YCOLS,
    H_O_YPTR,
    H_O_RCOLS,
    H_O_RPTR,
    H_O_RROWS,
    H_O_YROWS,
    H_Q,
    H_V_A,
    H_V_E,
    H_V_ISC,
    H_V_K,
    H_V_LIFT,
    H_V_PW,
    H_V_Y,
    H_V_YR,
    H_W_ACC,
    H_W_ACT,
    H_W_CMD2,
    H_W_CN,
    H_W_OBS,
    H_W_PW,
    H_W_REW,
    H_W_RHN,
    H_W_SIG,
    H_W_SN,
    H_W_TCOMF,
    H_W_TEFF,
    H_W_TROAD,
    H_W_VN,
    H_W_XN,
    H_W_Y,
    N_SIG,
    SCHUNK,
)

SC = SCHUNK
_GOLDEN = np.uint64(rng.GOLDEN)
# the documented elementwise functions, compiled (aero_env.kernels.jit.compiled)
_lift_residual = compiled(airfoil.lift_residual_force_of, PRIMITIVES)
_power = compiled(airfoil.actuator_power_of, PRIMITIVES)
_power_octant = compiled(airfoil.actuator_power_of, PRIMITIVES_OCTANT)  # the same function, |alpha_eff| < pi/4
_splitmix64 = compiled(rng.splitmix64, PRIMITIVES)
_uniform53 = compiled(rng.uniform53, PRIMITIVES)
_normal_pair = compiled(rng.normal_pair, PRIMITIVES)
_road_term = compiled(reward.road_holding_term, PRIMITIVES)
_comfort_term = compiled(reward.comfort_term, PRIMITIVES)
_effort_term = compiled(reward.effort_term, PRIMITIVES)
_wheel_accel = compiled(observation.wheel_accel_of, PRIMITIVES)
_scaled = compiled(observation.scaled_value, PRIMITIVES)


@rjit
def _normals(wv, ix, keyrow, lo, k0, k1, r, wrow, sigrow, scale):
    """Counter normals (``rng.counter_normals``) of cars k0..k1 into rows wrow.. (times the row
    ``sigrow`` of the scratch, or ``scale`` when it is negative)."""
    half = (r + 1) // 2
    for j in range(half):
        for k in range(k0, k1):
            b = U(lo + k)
            key = U(ix[U(keyrow), b])
            base = U(2 * half) * U(ix[I_T, b])
            u1 = _uniform53(_splitmix64(key + (base + U(j) + _ONE) * _GOLDEN))
            u2 = _uniform53(_splitmix64(key + (base + U(half + j) + _ONE) * _GOLDEN))
            c, s = _normal_pair(u1, u2)
            sc = wv[U(sigrow * SC + k)] if sigrow >= 0 else scale
            wv[U((wrow + j) * SC + k)] = c * sc
            if half + j < r:
                wv[U((wrow + half + j) * SC + k)] = s * sc


@rjit
def _product_cars(mtab, um, vbase, meta, orows, optr, ocols, nb, Uv, Acc, Out, k0, k1):
    """Out = the block-sparse product of the input rows ``Uv`` for the chunk's cars (all SC lanes are
    computed, lanes k0..k1 stored): a block's 8 rows accumulate in registers over its columns."""
    for b in range(nb):
        for i in range(BLOCK * SC):
            Acc[U(i)] = 0.0
        p0 = meta[U(optr + b)]
        p1 = meta[U(optr + b + 1)]
        for jj in range(p0, p1):
            vo = meta[U(ocols + jj)] * SC
            base = vbase + jj * BLOCK
            c0 = mtab[um, U(base)]
            c1 = mtab[um, U(base + 1)]
            c2 = mtab[um, U(base + 2)]
            c3 = mtab[um, U(base + 3)]
            c4 = mtab[um, U(base + 4)]
            c5 = mtab[um, U(base + 5)]
            c6 = mtab[um, U(base + 6)]
            c7 = mtab[um, U(base + 7)]
            for k in range(SC):
                v = Uv[U(vo + k)]
                Acc[U(k)] += c0 * v
                Acc[U(SC + k)] += c1 * v
                Acc[U(2 * SC + k)] += c2 * v
                Acc[U(3 * SC + k)] += c3 * v
                Acc[U(4 * SC + k)] += c4 * v
                Acc[U(5 * SC + k)] += c5 * v
                Acc[U(6 * SC + k)] += c6 * v
                Acc[U(7 * SC + k)] += c7 * v
        for i in range(BLOCK):
            ro = meta[U(orows + b * BLOCK + i)] * SC
            for k in range(k0, k1):
                Out[U(ro + k)] = Acc[U(i * SC + k)]


@vjit
def _product_rows(mtab, um, vbase, meta, orows, optr, ocols, nr, Uv, Acc, Out, k0, k1):
    """Out = the row-sparse product (``sparsity.RowPattern``) of the input rows ``Uv`` for the chunk's cars,
    each row over its own non-zero columns in order (all SC lanes computed, lanes k0..k1 stored): two rows at
    a time over their common length (two independent chains of multiply-adds), then the longer one's rest.
    Compiled on its own with the SLP vectoriser (:func:`aero_env.kernels.jit.vjit`): the lanes' loops are
    unrolled, and SLP makes them two vectors per row."""
    for i in range(0, nr, 2):
        p0, p1 = meta[U(optr + i)], meta[U(optr + i + 1)]
        q1 = meta[U(optr + i + 2)] if i + 1 < nr else p1
        n = q1 - p1  # rows are longest first: the second is the shorter
        for k in range(2 * SC):
            Acc[U(k)] = 0.0
        for t in range(n):
            c = mtab[um, U(vbase + p0 + t)]
            d = mtab[um, U(vbase + p1 + t)]
            vo = meta[U(ocols + p0 + t)] * SC
            wo = meta[U(ocols + p1 + t)] * SC
            for k in range(SC):
                Acc[U(k)] += c * Uv[U(vo + k)]
                Acc[U(SC + k)] += d * Uv[U(wo + k)]
        for jj in range(p0 + n, p1):
            c = mtab[um, U(vbase + jj)]
            vo = meta[U(ocols + jj)] * SC
            for k in range(SC):
                Acc[U(k)] += c * Uv[U(vo + k)]
        ro = meta[U(orows + i)] * SC
        for k in range(k0, k1):
            Out[U(ro + k)] = Acc[U(k)]
        if i + 1 < nr:
            ro = meta[U(orows + i + 1)] * SC
            for k in range(k0, k1):
                Out[U(ro + k)] = Acc[U(SC + k)]


_Z8 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@ijit
def _fma8(mtab, um, c, v, a):
    """``a`` plus ``v`` times the 8 coefficients at ``c``, entry by entry: a block's 8 row sums as one tuple
    (SLP-vectorised into one multiply-add, :func:`aero_env.kernels.jit.kjit`)."""
    return (a[0] + mtab[um, U(c)] * v, a[1] + mtab[um, U(c + 1)] * v, a[2] + mtab[um, U(c + 2)] * v,
            a[3] + mtab[um, U(c + 3)] * v, a[4] + mtab[um, U(c + 4)] * v, a[5] + mtab[um, U(c + 5)] * v,
            a[6] + mtab[um, U(c + 6)] * v, a[7] + mtab[um, U(c + 7)] * v)


@ijit
def _chain(mtab, um, vbase, meta, ocols, p0, p1, Uv, k, a):
    """``a`` plus a block's entries p0..p1 for the car in lane ``k``."""
    for jj in range(p0, p1):
        a = _fma8(mtab, um, vbase + jj * BLOCK, Uv[U(meta[U(ocols + jj)] * SC + k)], a)
    return a


@rjit
def _put8(meta, orows, b, a, Out, k):
    """Block ``b``'s 8 row sums into their output rows (lane ``k``)."""
    for i in range(BLOCK):
        Out[U(meta[U(orows + b * BLOCK + i)] * SC + k)] = a[i]


@vjit
def _product_one(mtab, um, vbase, meta, orows, optr, ocols, nb, Uv, Out, k):
    """The same product for the one car in lane ``k``: a block's 8 row sums in a tuple (one vector), four
    blocks at a time over their common columns (four independent chains of multiply-adds), then each
    block's remaining columns; each entry's sum is unchanged.  Compiled on its own with the SLP vectoriser
    (:func:`aero_env.kernels.jit.vjit`), called by the kernel."""
    for b0 in range(0, nb, 4):
        g = min(4, nb - b0)
        p = meta[U(optr + b0)]
        q1 = meta[U(optr + b0 + 1)]
        q2 = meta[U(optr + b0 + 2)] if g > 1 else q1
        q3 = meta[U(optr + b0 + 3)] if g > 2 else q2
        q4 = meta[U(optr + b0 + 4)] if g > 3 else q3
        n = min(q1 - p, q2 - q1, q3 - q2, q4 - q3) if g == 4 else 0
        s0 = s1 = s2 = s3 = _Z8
        for t in range(n):
            s0 = _fma8(mtab, um, vbase + (p + t) * BLOCK, Uv[U(meta[U(ocols + p + t)] * SC + k)], s0)
            s1 = _fma8(mtab, um, vbase + (q1 + t) * BLOCK, Uv[U(meta[U(ocols + q1 + t)] * SC + k)], s1)
            s2 = _fma8(mtab, um, vbase + (q2 + t) * BLOCK, Uv[U(meta[U(ocols + q2 + t)] * SC + k)], s2)
            s3 = _fma8(mtab, um, vbase + (q3 + t) * BLOCK, Uv[U(meta[U(ocols + q3 + t)] * SC + k)], s3)
        _put8(meta, orows, b0, _chain(mtab, um, vbase, meta, ocols, p + n, q1, Uv, k, s0), Out, k)
        if g > 1:
            _put8(meta, orows, b0 + 1, _chain(mtab, um, vbase, meta, ocols, q1 + n, q2, Uv, k, s1), Out, k)
        if g > 2:
            _put8(meta, orows, b0 + 2, _chain(mtab, um, vbase, meta, ocols, q2 + n, q3, Uv, k, s2), Out, k)
        if g > 3:
            _put8(meta, orows, b0 + 3, _chain(mtab, um, vbase, meta, ocols, q3 + n, q4, Uv, k, s3), Out, k)


@rjit
def _residual_loop(mtab, um, meta, wv, k0, k1, kv, kind, lp):
    """Each corner's lift residual at each sub-step midpoint into the transition's input rows."""
    C = meta[H_C]
    M = meta[M_M]
    S = meta[M_S]
    ve = meta[H_V_E]
    och = meta[H_O_CHAIN]
    for c in range(C):
        x0 = meta[U(och + 4 * c)] * SC
        x1 = meta[U(och + 4 * c + 1)] * SC
        x2 = meta[U(och + 4 * c + 2)] * SC
        x3 = meta[U(och + 4 * c + 3)] * SC
        xc = (S + c) * SC
        for j in range(M):
            e = ve + (j * C + c) * 5
            e0, e1, e2, e3, e4 = (mtab[um, U(e)], mtab[um, U(e + 1)], mtab[um, U(e + 2)], mtab[um, U(e + 3)],
                                  mtab[um, U(e + 4)])
            dst = (S + C + c * M + j) * SC
            for k in range(k0, k1):
                am = e0 * wv[U(x0 + k)] + e1 * wv[U(x1 + k)] + e2 * wv[U(x2 + k)] + e3 * wv[U(x3 + k)] \
                    + e4 * wv[U(xc + k)]
                wv[U(dst + k)] = _lift_residual(am, kv, kind, lp)


@rjit
def _residuals(mtab, um, meta, wv, k0, k1, kv, kind, lp):
    if kind == LIFT_CUBIC:
        _residual_loop(mtab, um, meta, wv, k0, k1, kv, LIFT_CUBIC, lp)
    elif kind == LIFT_TABLE:
        _residual_loop(mtab, um, meta, wv, k0, k1, kv, LIFT_TABLE, lp)
    else:  # the linear lift has no residual
        C = meta[H_C]
        S = meta[M_S]
        for r in range(S + C, S + C + C * meta[M_M]):
            for k in range(k0, k1):
                wv[U(r * SC + k)] = 0.0


@rjit
def _sensor_loop(mtab, um, meta, wv, k0, k1, kv, kind, lp):
    """Each corner's eight sensors (``observation.SENSOR_NAMES``) into the observation rows."""
    C = meta[H_C]
    osig = meta[H_O_SIG]
    visc = meta[H_V_ISC]
    wy = meta[H_W_Y]
    wo = meta[H_W_OBS]
    wa = meta[H_W_ACT]
    inv_mu = mtab[um, U(meta[H_V_K] + K_INVMU)]
    for c in range(C):
        g = osig + c * N_SIG
        rtd = (wy + meta[U(g + G_TD)]) * SC
        rsd = (wy + meta[U(g + G_SD)]) * SC
        rsv = (wy + meta[U(g + G_SV)]) * SC
        rca = (wy + meta[U(g + G_CA)]) * SC
        rwal = (wy + meta[U(g + G_WAL)]) * SC
        raeff = (wy + meta[U(g + G_AEFF)]) * SC
        ral = (wy + meta[U(g + G_ALPHA)]) * SC
        rar = (wy + meta[U(g + G_ARATE)]) * SC
        ra = (wa + c) * SC
        o = (wo + 8 * c) * SC
        s = visc + 8 * c
        s0, s1, s2, s3 = mtab[um, U(s)], mtab[um, U(s + 1)], mtab[um, U(s + 2)], mtab[um, U(s + 3)]
        s4, s5, s6, s7 = mtab[um, U(s + 4)], mtab[um, U(s + 5)], mtab[um, U(s + 6)], mtab[um, U(s + 7)]
        for k in range(k0, k1):
            res = _lift_residual(wv[U(raeff + k)], kv, kind, lp)
            wv[U(o + k)] = _scaled(wv[U(rtd + k)], s0)
            wv[U(o + SC + k)] = _scaled(wv[U(rsd + k)], s1)
            wv[U(o + 2 * SC + k)] = _scaled(wv[U(rsv + k)], s2)
            wv[U(o + 3 * SC + k)] = _scaled(wv[U(rca + k)], s3)
            wv[U(o + 4 * SC + k)] = _scaled(_wheel_accel(wv[U(rwal + k)], res, inv_mu), s4)
            wv[U(o + 5 * SC + k)] = _scaled(wv[U(ral + k)], s5)
            wv[U(o + 6 * SC + k)] = _scaled(wv[U(rar + k)], s6)
            wv[U(o + 7 * SC + k)] = _scaled(wv[U(ra + k)], s7)


@rjit
def _observe(mtab, um, meta, wv, ix, lo, k0, k1, kv, kind, lp):
    """The observation rows (``observation.build_observation`` per corner, then the body's sensors;
    ``"full_state"``: the states, then each corner's action), plus the sensor noise."""
    C = meta[H_C]
    D = meta[M_D]
    visc = meta[H_V_ISC]
    wo = meta[H_W_OBS]
    if meta[M_OBS_FULL] != 0:
        wx = meta[H_W_XN]
        for i in range(D - C):
            sc = mtab[um, U(visc + i)]
            for k in range(k0, k1):
                wv[U((wo + i) * SC + k)] = _scaled(wv[U((wx + i) * SC + k)], sc)
        for c in range(C):
            sc = mtab[um, U(visc + D - C + c)]
            for k in range(k0, k1):
                wv[U((wo + D - C + c) * SC + k)] = _scaled(wv[U((meta[H_W_ACT] + c) * SC + k)], sc)
    else:
        if kind == LIFT_CUBIC:
            _sensor_loop(mtab, um, meta, wv, k0, k1, kv, LIFT_CUBIC, lp)
        elif kind == LIFT_TABLE:
            _sensor_loop(mtab, um, meta, wv, k0, k1, kv, LIFT_TABLE, lp)
        else:
            _sensor_loop(mtab, um, meta, wv, k0, k1, kv, LIFT_LINEAR, lp)
        ob = meta[H_O_BODY_S]
        wy = meta[H_W_Y]
        for i in range(meta[H_NBODY_S]):
            sc = mtab[um, U(visc + 8 * C + i)]
            ry = (wy + meta[U(ob + i)]) * SC
            o = (wo + 8 * C + i) * SC
            for k in range(k0, k1):
                wv[U(o + k)] = _scaled(wv[U(ry + k)], sc)
    if meta[M_SENSOR_NOISE] != 0:
        wsn = meta[H_W_SN]
        _normals(wv, ix, I_SKEY, lo, k0, k1, D, wsn, -1, mtab[um, U(meta[H_V_K] + K_NSTD)])
        for i in range(D):
            for k in range(k0, k1):
                wv[U((wo + i) * SC + k)] = wv[U((wo + i) * SC + k)] + wv[U((wsn + i) * SC + k)]


@rjit
def _add_term(wv, dst, rew, C, k0, k1):
    """The corners' sum of a term in row ``dst``: averaged over the corners (C > 1), added to the reward."""
    for k in range(k0, k1):
        if C > 1:
            wv[U(dst + k)] = wv[U(dst + k)] / C
        wv[U(rew + k)] = wv[U(rew + k)] + wv[U(dst + k)]


@rjit
def _reward(mtab, um, meta, wv, k0, k1):
    """Each corner's reward terms (``reward.road_holding_term`` ...), summed over the corners in order
    and averaged (C > 1), then the reward (``reward.total_reward``'s order)."""
    C = meta[H_C]
    osig = meta[H_O_SIG]
    wy = meta[H_W_Y]
    road = meta[H_W_TROAD] * SC
    rew = meta[H_W_REW] * SC
    var = meta[M_REWARD_VAR] != 0
    for c in range(C):
        ry = (wy + meta[U(osig + c * N_SIG + (G_TD if var else G_RH))]) * SC
        rn = (meta[H_W_VN if var else H_W_RHN] + c) * SC
        for k in range(k0, k1):
            t = _road_term(wv[U(ry + k)], wv[U(rn + k)])
            wv[U(road + k)] = t if c == 0 else wv[U(road + k)] + t
    for k in range(k0, k1):
        if C > 1:
            wv[U(road + k)] = wv[U(road + k)] / C
        wv[U(rew + k)] = wv[U(road + k)]
    if meta[M_COMFORT] != 0:
        wc = mtab[um, U(meta[H_V_K] + K_WC)]
        cf = meta[H_W_TCOMF] * SC
        for c in range(C):
            ry = (wy + meta[U(osig + c * N_SIG + G_CS)]) * SC
            rn = (meta[H_W_CN] + c) * SC
            for k in range(k0, k1):
                t = _comfort_term(wv[U(ry + k)], wv[U(rn + k)], wc)
                wv[U(cf + k)] = t if c == 0 else wv[U(cf + k)] + t
        _add_term(wv, cf, rew, C, k0, k1)
    if meta[M_EFFORT] != 0:
        we = mtab[um, U(meta[H_V_K] + K_WE)]
        ef = meta[H_W_TEFF] * SC
        for c in range(C):
            ra = (meta[H_W_ACT] + c) * SC
            for k in range(k0, k1):
                t = _effort_term(wv[U(ra + k)], we)
                wv[U(ef + k)] = t if c == 0 else wv[U(ef + k)] + t
        _add_term(wv, ef, rew, C, k0, k1)


@rjit
def _power_loop(mtab, um, meta, wv, k0, k1, kind, lp, octant):
    """Sum over the step's physics samples of each corner's squared actuator power (``airfoil.actuator_power_of``
    at the sub-step midpoints of the start-of-step chain state and the held command) [W^2]; with ``octant`` (a
    constant) the power's cos / sin skip their range reduction, and the return value says whether any angle
    needed it (then the caller redoes the chunk without ``octant``: the same numbers either way)."""
    C = meta[H_C]
    M = meta[M_M]
    S = meta[M_S]
    ve = meta[H_V_E]
    vp = meta[H_V_PW]
    och = meta[H_O_CHAIN]
    kb = meta[H_V_K]
    inertia, hk = mtab[um, U(kb + K_INERTIA)], mtab[um, U(kb + K_HK)]
    cd0, icd = mtab[um, U(kb + K_CD0)], mtab[um, U(kb + K_INVCDDEN)]
    far = 0
    for c in range(C):
        x0 = meta[U(och + 4 * c)] * SC
        x1 = meta[U(och + 4 * c + 1)] * SC
        x2 = meta[U(och + 4 * c + 2)] * SC
        x3 = meta[U(och + 4 * c + 3)] * SC
        xc = (S + c) * SC
        pw = (meta[H_W_PW] + c) * SC
        for k in range(k0, k1):
            wv[U(pw + k)] = 0.0
        for j in range(M):
            e = ve + (j * C + c) * 5
            p = vp + (j * C + c) * 10
            e0, e1, e2, e3, e4 = (mtab[um, U(e)], mtab[um, U(e + 1)], mtab[um, U(e + 2)], mtab[um, U(e + 3)],
                                  mtab[um, U(e + 4)])
            r0, r1, r2, r3, r4 = (mtab[um, U(p)], mtab[um, U(p + 1)], mtab[um, U(p + 2)], mtab[um, U(p + 3)],
                                  mtab[um, U(p + 4)])
            a0, a1, a2, a3, a4 = (mtab[um, U(p + 5)], mtab[um, U(p + 6)], mtab[um, U(p + 7)], mtab[um, U(p + 8)],
                                  mtab[um, U(p + 9)])
            for k in range(k0, k1):
                v0, v1, v2, v3, v4 = wv[U(x0 + k)], wv[U(x1 + k)], wv[U(x2 + k)], wv[U(x3 + k)], wv[U(xc + k)]
                ae = e0 * v0 + e1 * v1 + e2 * v2 + e3 * v3 + e4 * v4
                ar = r0 * v0 + r1 * v1 + r2 * v2 + r3 * v3 + r4 * v4
                aa = a0 * v0 + a1 * v1 + a2 * v2 + a3 * v3 + a4 * v4
                if octant:
                    far |= outside_octant(ae)
                    q = _power_octant(ae, ar, aa, kind, lp, inertia, hk, cd0, icd)
                else:
                    q = _power(ae, ar, aa, kind, lp, inertia, hk, cd0, icd)
                wv[U(pw + k)] += q * q
    return far


@rjit
def _power_kind(mtab, um, meta, wv, k0, k1, kind, lp):
    """The chunk's power RMS for one lift-curve kind (a constant): the first-octant pass, the general one
    where an angle left the octant, then the root of the mean over the M samples."""
    if _power_loop(mtab, um, meta, wv, k0, k1, kind, lp, True):
        _power_loop(mtab, um, meta, wv, k0, k1, kind, lp, False)
    inv_m = 1.0 / meta[M_M]
    for c in range(meta[H_C]):
        pw = (meta[H_W_PW] + c) * SC
        for k in range(k0, k1):
            wv[U(pw + k)] = np.sqrt(wv[U(pw + k)] * inv_m)


@rjit
def _power_rms(mtab, um, meta, wv, k0, k1, kind, lp):
    """RMS over the step's physics samples of each corner's actuator power [W]."""
    if kind == LIFT_CUBIC:
        _power_kind(mtab, um, meta, wv, k0, k1, LIFT_CUBIC, lp)
    elif kind == LIFT_TABLE:
        _power_kind(mtab, um, meta, wv, k0, k1, LIFT_TABLE, lp)
    else:
        _power_kind(mtab, um, meta, wv, k0, k1, LIFT_LINEAR, lp)


@kjit
def _run(mtab, m, meta, F, W, ws, ix, lo, k0, k1):
    """One step of the chunk's cars k0..k1 (scratch lanes), which share model row m."""
    um = U(m)
    wv = W[ws]
    kind = meta[M_LIFT]
    kb = meta[H_V_K]
    kv = mtab[um, U(kb + K_KV)]
    vl = meta[H_V_LIFT]
    lp = mtab[m, vl:vl + meta[M_NLIFT]]  # the packed lift curve (airfoil.lift_params)
    C = meta[H_C]
    S = meta[M_S]
    amax = mtab[um, U(kb + K_AMAX)]
    wa = meta[H_W_ACT]
    c2 = meta[H_W_CMD2]
    for c in range(C):  # the commands, in the transition's input and beside the new state
        for k in range(k0, k1):
            cmd = wv[U((wa + c) * SC + k)] * amax
            wv[U((S + c) * SC + k)] = cmd
            wv[U((c2 + c) * SC + k)] = cmd
    _residuals(mtab, um, meta, wv, k0, k1, kv, kind, lp)
    R = meta[M_R]
    if R > 0:  # road normals, times sigma
        _normals(wv, ix, I_NKEY, lo, k0, k1, R, S + C + C * meta[M_M], meta[H_W_SIG], 1.0)
    Q = meta[H_Q]
    wx = meta[H_W_XN]
    wy = meta[H_W_Y]
    acc = meta[H_W_ACC]
    P = meta[M_P]
    # transition, then outputs (noalias scratch views: input, accumulators, output rows + padding row)
    if k1 - k0 == 1:
        _product_one(mtab, um, meta[H_V_A], meta, meta[H_O_AROWS], meta[H_O_APTR], meta[H_O_ACOLS], meta[H_NB_A],
                     wv[:Q * SC], wv[wx * SC:(wx + S + C + 1) * SC], k0)
        _product_one(mtab, um, meta[H_V_Y], meta, meta[H_O_YROWS], meta[H_O_YPTR], meta[H_O_YCOLS], meta[H_NB_Y],
                     wv[wx * SC:(wx + S + C) * SC], wv[wy * SC:(wy + P + 1) * SC], k0)
    else:
        _product_cars(mtab, um, meta[H_V_A], meta, meta[H_O_AROWS], meta[H_O_APTR], meta[H_O_ACOLS], meta[H_NB_A],
                      wv[:Q * SC], wv[acc * SC:(acc + BLOCK) * SC], wv[wx * SC:(wx + S + C + 1) * SC], k0, k1)
        _product_rows(mtab, um, meta[H_V_YR], meta, meta[H_O_RROWS], meta[H_O_RPTR], meta[H_O_RCOLS], meta[H_NR_Y],
                      wv[wx * SC:(wx + S + C) * SC], wv[acc * SC:(acc + 2) * SC],
                      wv[wy * SC:(wy + P + 1) * SC], k0, k1)
    _observe(mtab, um, meta, wv, ix, lo, k0, k1, kv, kind, lp)
    _reward(mtab, um, meta, wv, k0, k1)
    if meta[M_RECORD] != RECORD_NONE:  # actuator power (recorded signals only; the input rows hold x_k)
        _power_rms(mtab, um, meta, wv, k0, k1, kind, lp)


@rjit
def _load(mtab, meta, F, W, ws, lo, n):
    """The chunk's states, clipped actions, road sigmas and reward normalisers into the scratch."""
    wv = W[ws]
    ab = meta[M_ABASE]
    C = meta[H_C]
    if n == 1:  # (one loop, not one loop per row: the single env)
        for r in range(meta[M_S]):
            wv[U(r * SC)] = F[U(r), U(lo)]
    else:
        for r in range(meta[M_S]):
            for k in range(n):
                wv[U(r * SC + k)] = F[U(r), U(lo + k)]
    wa = meta[H_W_ACT]
    for c in range(C):
        for k in range(n):
            a = F[U(ab + meta[H_A_ACT] + c), U(lo + k)]
            a = a if a > -1.0 else -1.0
            a = a if a < 1.0 else 1.0
            wv[U((wa + c) * SC + k)] = a
    for k in range(n):
        wv[U(meta[H_W_SIG] * SC + k)] = F[U(ab + meta[H_A_SIG]), U(lo + k)]
    for c in range(C):
        for k in range(n):
            wv[U((meta[H_W_RHN] + c) * SC + k)] = F[U(ab + meta[H_A_RHN] + c), U(lo + k)]
            wv[U((meta[H_W_CN] + c) * SC + k)] = F[U(ab + meta[H_A_CN] + c), U(lo + k)]
            wv[U((meta[H_W_VN] + c) * SC + k)] = F[U(ab + meta[H_A_VN] + c), U(lo + k)]


@rjit
def _store_rows(meta, F, wv, lo, n):
    """The new state and the outputs (if stored) into ``F`` (one car: one loop, not one loop per row)."""
    S = meta[M_S]
    wx = meta[H_W_XN]
    yb = meta[M_YBASE]
    wy = meta[H_W_Y]
    store_y = meta[M_STORE_Y] != 0
    if n == 1:
        for r in range(S):
            F[U(r), U(lo)] = wv[U((wx + r) * SC)]
        if store_y:
            for q in range(meta[M_P]):
                F[U(yb + q), U(lo)] = wv[U((wy + q) * SC)]
        return
    for r in range(S):
        for k in range(n):
            F[U(r), U(lo + k)] = wv[U((wx + r) * SC + k)]
    if store_y:
        for q in range(meta[M_P]):
            for k in range(n):
                F[U(yb + q), U(lo + k)] = wv[U((wy + q) * SC + k)]


@rjit
def _store(meta, F, W, ws, obs, lo, n):
    """The new state, the outputs and commands (if stored), the reward and its terms into ``F``; the
    observation into ``obs`` (float32)."""
    wv = W[ws]
    S = meta[M_S]
    ab = meta[M_ABASE]
    _store_rows(meta, F, wv, lo, n)
    if meta[M_STORE_Y] != 0:
        for c in range(meta[H_C]):
            for k in range(n):
                F[U(ab + meta[H_A_CMD] + c), U(lo + k)] = wv[U((S + c) * SC + k)]
    for k in range(n):
        F[U(ab + meta[H_A_REW]), U(lo + k)] = wv[U(meta[H_W_REW] * SC + k)]
        F[U(ab + meta[H_A_TROAD]), U(lo + k)] = wv[U(meta[H_W_TROAD] * SC + k)]
    if meta[M_COMFORT] != 0:
        for k in range(n):
            F[U(ab + meta[H_A_TCOMF]), U(lo + k)] = wv[U(meta[H_W_TCOMF] * SC + k)]
    if meta[M_EFFORT] != 0:
        for k in range(n):
            F[U(ab + meta[H_A_TEFF]), U(lo + k)] = wv[U(meta[H_W_TEFF] * SC + k)]
    wo = meta[H_W_OBS]
    for k in range(n):
        for i in range(meta[M_D]):
            obs[U(lo + k), U(i)] = np.float32(wv[U((wo + i) * SC + k)])


@rjit
def _signal_row(meta, c, code):
    """The scratch row of corner c's signal ``code`` (a ``CORNER_SIGNALS`` index; -1 the command,
    -2 the actuator power)."""
    if code == -1:
        return meta[M_S] + c
    if code == -2:
        return meta[H_W_PW] + c
    return meta[H_W_Y] + meta[U(meta[H_O_SIG] + c * N_SIG + code)]


@rjit
def _record(mtab, meta, F, ix, rec, W, ws, lo, n):
    """The recorded signals (``layout.RECORDED`` per corner, then the body's) or the streaming sums
    (``layout.STREAMED`` squared, saturation and lift-off counts per corner, then the body's squares)."""
    wv = W[ws]
    C = meta[H_C]
    wy = meta[H_W_Y]
    if meta[M_RECORD] == RECORD_WELCH:
        T = meta[M_T]
        j = 0
        for c in range(C):
            for s in range(8):
                row = _signal_row(meta, c, meta[U(meta[H_O_RECSIG] + s)]) * SC
                for k in range(n):
                    t = ix[I_T, U(lo + k)]
                    rec[U(j), U(t if t < T - 1 else T - 1), U(lo + k)] = wv[U(row + k)]
                j += 1
        for i in range(meta[H_NBODY_M]):
            row = (wy + meta[U(meta[H_O_BODY_M] + i)]) * SC
            for k in range(n):
                t = ix[I_T, U(lo + k)]
                rec[U(j), U(t if t < T - 1 else T - 1), U(lo + k)] = wv[U(row + k)]
            j += 1
        return
    sb = meta[M_STBASE]
    um = U(ix[I_MODEL, U(lo)])
    mu = mtab[um, U(meta[H_V_K] + K_STATIC)]
    sat = mtab[um, U(meta[H_V_K] + K_SAT)]
    for c in range(C):
        base = sb + c * N_STREAM
        for q in range(10):
            row = _signal_row(meta, c, meta[U(meta[H_O_STRSIG] + q)]) * SC
            for k in range(n):
                y = wv[U(row + k)]
                F[U(base + q), U(lo + k)] += y * y
        rc = (meta[M_S] + c) * SC
        rtd = _signal_row(meta, c, G_TD) * SC
        rptd = _signal_row(meta, c, G_PTD) * SC
        for k in range(n):
            F[U(base + ST_SAT), U(lo + k)] += 1.0 if abs(wv[U(rc + k)]) >= sat else 0.0
            F[U(base + ST_LIFT), U(lo + k)] += 1.0 if wv[U(rtd + k)] >= mu else 0.0
            F[U(base + ST_PLIFT), U(lo + k)] += 1.0 if wv[U(rptd + k)] >= mu else 0.0
    j = sb + C * N_STREAM
    for i in range(meta[H_NBODY_M]):
        row = (wy + meta[U(meta[H_O_BODY_M] + i)]) * SC
        for k in range(n):
            y = wv[U(row + k)]
            F[U(j), U(lo + k)] += y * y
        j += 1


@kjit
def _chunk(mtab, meta, F, ix, rec, W, obs, ws, lo, hi):
    """One step of the cars lo..hi (at most SCHUNK) in scratch slot ``ws``."""
    n = hi - lo
    _load(mtab, meta, F, W, ws, lo, n)
    k0 = 0
    while k0 < n:
        m = ix[I_MODEL, U(lo + k0)]
        k1 = k0 + 1
        while k1 < n and ix[I_MODEL, U(lo + k1)] == m:
            k1 += 1
        _run(mtab, m, meta, F, W, ws, ix, lo, k0, k1)
        k0 = k1
    _store(meta, F, W, ws, obs, lo, n)
    if meta[M_RECORD] != RECORD_NONE:
        _record(mtab, meta, F, ix, rec, W, ws, lo, n)
    for k in range(n):
        ix[I_T, U(lo + k)] += 1


@kjit
def _car0(meta, F, ix):
    ab = meta[M_ABASE]
    if meta[M_STORE_Y] == 0:
        r = F[ab + meta[H_A_REW], 0]
        return (r, r, 0.0, 0.0, 0.0, 0.0, ix[I_T, 0])
    return (F[ab + meta[H_A_REW], 0], F[ab + meta[H_A_TROAD], 0], F[ab + meta[H_A_TCOMF], 0],
            F[ab + meta[H_A_TEFF], 0], F[meta[M_YBASE] + meta[meta[H_O_SIG] + G_TD], 0], F[ab + meta[H_A_CMD], 0],
            ix[I_T, 0])


@kjit
def sparse_serial(mtab, meta, F, ix, rec, slopes, W, obs):
    """One step of every car on the calling thread; returns car 0's (reward, road term, comfort term,
    effort term, tyre deflection, command, steps) (the kernel contract of :mod:`aero_env.kernels`)."""
    N = meta[M_N]
    for lo in range(0, N, SC):
        _chunk(mtab, meta, F, ix, rec, W, obs, U(0), lo, min(lo + SC, N))
    return _car0(meta, F, ix)


@njit(cache=True, parallel=True, error_model="numpy")
def sparse_parallel(mtab, meta, F, ix, rec, slopes, W, obs):
    """As :func:`sparse_serial`, one scratch slot per block of chunks, blocks spread over numba's threads."""
    N = meta[M_N]
    nch = (N + SC - 1) // SC
    nblk = (nch + PARALLEL_BLOCK_CHUNKS - 1) // PARALLEL_BLOCK_CHUNKS
    for bi in prange(nblk):
        for c in range(bi * PARALLEL_BLOCK_CHUNKS, min((bi + 1) * PARALLEL_BLOCK_CHUNKS, nch)):
            lo = c * SC
            _chunk(mtab, meta, F, ix, rec, W, obs, U(bi), lo, min(lo + SC, N))
    return _car0(meta, F, ix)


def n_blocks(n_cars: int) -> int:
    """Scratch slots ``sparse_parallel`` needs for ``n_cars``."""
    nch = (n_cars + SC - 1) // SC
    return max(1, (nch + PARALLEL_BLOCK_CHUNKS - 1) // PARALLEL_BLOCK_CHUNKS)
