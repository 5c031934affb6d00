"""The numba step kernel: one control step of N cars in SIMD loops over chunks of cars.

The physical and task functions it evaluates are the documented ones, compiled
(:func:`aero_env.kernels.jit.compiled`): the lift residual and the actuator power
(:mod:`aero_env.airfoil`), the counter-based normals (:mod:`aero_env.rng`), the reward terms
(:mod:`aero_env.reward`), the wheel acceleration and the observation scaling
(:mod:`aero_env.observation`).  What is written here is the data flow: the transition over
the model's block structure (:mod:`aero_env.kernels.layout`), one vector loop per state row,
the outputs, the records and the streaming sums.  See :mod:`aero_env.kernels` for the contract.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from aero_env import airfoil, observation, reward, rng
from aero_env.airfoil import LIFT_CUBIC, LIFT_LINEAR, LIFT_TABLE
from aero_env.kernels.fmath import _ONE, PRIMITIVES, PRIMITIVES_OCTANT, U, outside_octant
from aero_env.kernels.jit import compiled, ijit, kjit, rjit
from aero_env.kernels.layout import (
    A_ACT,
    A_CMD,
    A_CN,
    A_REW,
    A_RHN,
    A_SIGMA,
    A_TCOMF,
    A_TEFF,
    A_TROAD,
    A_VN,
    CHUNK,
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
    M_ABASE,
    M_COMFORT,
    M_D,
    M_EFFORT,
    M_LIFT,
    M_M,
    M_N,
    M_NLIFT,
    M_O_E,
    M_O_PW,
    M_O_GRES,
    M_O_GS,
    M_O_L,
    M_O_LIFT,
    M_OBS_FULL,
    M_P,
    M_PROFILE,
    M_R,
    M_RECORD,
    M_REWARD_VAR,
    M_S,
    M_SENSOR_NOISE,
    M_STBASE,
    M_STORE_Y,
    M_T,
    M_YBASE,
    NP,
    NS,
    O_AD,
    O_BU,
    O_C,
    O_DU,
    O_ISC,
    O_K,
    PARALLEL_BLOCK_CHUNKS,
    REC_ROWS,
    RECORD_NONE,
    RECORD_STREAMING,
    RECORD_WELCH,
    ST_LIFT,
    ST_PLIFT,
    ST_ROWS,
    ST_SAT,
    W_ACT,
    W_CMD,
    W_CN,
    W_PW,
    W_REW,
    W_RHN,
    W_ROWS,
    W_SIG,
    W_TCOMF,
    W_TEFF,
    W_TROAD,
    W_VN,
    W_ZQ,
    WN,
    WO,
    WRES,
    WSN,
    WY,
    WZ,
    Y_AACC,
    Y_AEFF,
    Y_ALPHA,
    Y_ARATE,
    Y_CA,
    Y_CS,
    Y_CV,
    Y_PCA,
    Y_PCS,
    Y_PRH,
    Y_PSD,
    Y_PTD,
    Y_RH,
    Y_SD,
    Y_SV,
    Y_TD,
    Y_WAL,
    Y_WV,
    Y_ZR,
)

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

@ijit
def _normals(W, ws, ix, keyrow, lo, k0, k1, r, wrow, scale_row, scale):
    """Counter normals (``rng.counter_normals``) of cars k0..k1 into W[wrow:wrow + r]."""
    half = (r + 1) // 2
    for j in range(half):
        for k in range(k0, k1):
            b = U(lo + k)
            key = U(ix[U(keyrow), b])
            base = U(2 * half) * U(ix[I_T, b])
            u1 = _uniform53(_splitmix64(key + (base + U(j) + _ONE) * _GOLDEN))
            u2 = _uniform53(_splitmix64(key + (base + U(half + j) + _ONE) * _GOLDEN))
            c, s = _normal_pair(u1, u2)
            sc = W[ws, U(scale_row * CHUNK + k)] if scale_row >= 0 else scale
            W[ws, U((wrow + j) * CHUNK + k)] = c * sc
            W[ws, U((wrow + half + j) * CHUNK + k)] = s * sc

@ijit
def _dot(mtab, um, off, W, ws, wrow, c0, c1, k, s):
    for c in range(c0, c1):
        s += W[ws, U((wrow + c) * CHUNK + k)] * mtab[um, U(off + c)]
    return s

@ijit
def _fdot(mtab, um, off, F, lo, c0, c1, k, s):
    for c in range(c0, c1):
        s += F[U(c), U(lo + k)] * mtab[um, U(off + c)]
    return s

@ijit
def _gsum(mtab, um, og, r, r0, r1, r2, r3, r4, s):
    """s + sum_j res_j G_res[j, r] over the 5 sub-steps, in the order of the generic path."""
    s += r0 * mtab[um, U(og + r)]
    s += r1 * mtab[um, U(og + NS + r)]
    s += r2 * mtab[um, U(og + 2 * NS + r)]
    s += r3 * mtab[um, U(og + 3 * NS + r)]
    s += r4 * mtab[um, U(og + 4 * NS + r)]
    return s

@ijit
def _lsum(mtab, um, ol, r, z0, z1, z2, z3, s):
    """s + sum_q z_q L[q, r] over 4 noise directions, in the order of the generic path."""
    s += z0 * mtab[um, U(ol + r)]
    s += z1 * mtab[um, U(ol + NS + r)]
    s += z2 * mtab[um, U(ol + 2 * NS + r)]
    s += z3 * mtab[um, U(ol + 3 * NS + r)]
    return s

@ijit
def _res(e0, e1, e2, e3, e4, x5, x6, x7, x8, cmd, kv, kind, lp):
    am = e0 * x5 + e1 * x6 + e2 * x7 + e3 * x8 + e4 * cmd
    return _lift_residual(am, kv, kind, lp)

# The fused update reads the command, the road normals and the residuals from, and writes
# the new state to, separate views of the scratch (each its own noalias argument, so LLVM
# vectorises every loop without runtime overlap checks).  Row r of a view: r * CHUNK + k.
@ijit
def _gsum_v(mtab, um, og, r, Wr, k):
    """_gsum of the sub-step residuals in ``Wr``."""
    return _gsum(mtab, um, og, r, Wr[U(k)], Wr[U(CHUNK + k)], Wr[U(2 * CHUNK + k)], Wr[U(3 * CHUNK + k)],
                 Wr[U(4 * CHUNK + k)], 0.0)

@ijit
def _lsum_v(mtab, um, ol, r, Wz, k):
    """_lsum of the road normals in ``Wz``."""
    return _lsum(mtab, um, ol, r, Wz[U(k)], Wz[U(CHUNK + k)], Wz[U(2 * CHUNK + k)], Wz[U(3 * CHUNK + k)], 0.0)

# one state row each (r literal at the call site: after inlining all offsets are constants)
@rjit
def _row_a(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, r, split, end):
    """A row with airfoil, residual-lift and noise terms: the car and road (0-3, columns
    0-9 summed as 0-``split`` + ``split``-``end``) and its road-holding filter (9-12)."""
    for k in range(k0, k1):
        t = (_fdot(mtab, um, O_AD + r * NS, F, lo, 0, split, k, 0.0)
             + _fdot(mtab, um, O_AD + r * NS, F, lo, split, end, k, 0.0))
        g = _gsum_v(mtab, um, og, r, Wr, k)
        q = _lsum_v(mtab, um, ol, r, Wz, k)
        Wo[U(r * CHUNK + k)] = ((t + Wc[U(k)] * mtab[um, U(O_BU + r)]) + g) + q

@rjit
def _row_s(mtab, um, F, Wc, Wo, lo, k0, k1, r):
    """Servo and lift-lag rows 5-8."""
    for k in range(k0, k1):
        t = _fdot(mtab, um, O_AD + r * NS, F, lo, 5, 9, k, 0.0)
        Wo[U(r * CHUNK + k)] = t + Wc[U(k)] * mtab[um, U(O_BU + r)]

@rjit
def _row_c(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, r):
    """Comfort weight filter rows 13-16."""
    for k in range(k0, k1):
        t = _fdot(mtab, um, O_AD + r * NS, F, lo, 0, 6, k, 0.0)
        t = t + _fdot(mtab, um, O_AD + r * NS, F, lo, 13, 17, k, _fdot(mtab, um, O_AD + r * NS, F, lo, 6, 9, k, 0.0))
        g = _gsum_v(mtab, um, og, r, Wr, k)
        q = _lsum_v(mtab, um, ol, r, Wz, k)
        Wo[U(r * CHUNK + k)] = ((t + Wc[U(k)] * mtab[um, U(O_BU + r)]) + g) + q

@rjit
def _row_p(mtab, um, ol, F, Wz, Wo, lo, k0, k1, r):
    """Passive-twin rows 17-20."""
    for k in range(k0, k1):
        t = _fdot(mtab, um, O_AD + r * NS, F, lo, 4, 5, k, 0.0)
        t = _fdot(mtab, um, O_AD + r * NS, F, lo, 17, 21, k, t)
        Wo[U(r * CHUNK + k)] = t + _lsum_v(mtab, um, ol, r, Wz, k)

@rjit
def _row_fr(mtab, um, ol, F, Wz, Wo, lo, k0, k1, r):
    """Twin road-holding filter rows 21-24: the car's rows 9-12 (``_row_a``) with the twin's
    columns and without the airfoil terms, in the same order (a passive policy: same bits)."""
    for k in range(k0, k1):
        t = _fdot(mtab, um, O_AD + r * NS, F, lo, 4, 5, k, _fdot(mtab, um, O_AD + r * NS, F, lo, 17, 21, k, 0.0))
        t = t + _fdot(mtab, um, O_AD + r * NS, F, lo, 21, 25, k, 0.0)
        Wo[U(r * CHUNK + k)] = t + _lsum_v(mtab, um, ol, r, Wz, k)

@rjit
def _row_fc(mtab, um, ol, F, Wz, Wo, lo, k0, k1, r):
    """Twin comfort filter rows 25-28: the car's rows 13-16 (``_row_c``), as ``_row_fr``."""
    for k in range(k0, k1):
        t = _fdot(mtab, um, O_AD + r * NS, F, lo, 4, 5, k, _fdot(mtab, um, O_AD + r * NS, F, lo, 17, 21, k, 0.0))
        t = t + _fdot(mtab, um, O_AD + r * NS, F, lo, 25, 29, k, 0.0)
        Wo[U(r * CHUNK + k)] = t + _lsum_v(mtab, um, ol, r, Wz, k)

@ijit
def _dv(mtab, um, off, Wn, c0, c1, k, s):
    """s + sum_c Wn[c] C[c] over columns c0..c1 of an output row (as ``_dot``)."""
    for c in range(c0, c1):
        s += Wn[U(c * CHUNK + k)] * mtab[um, U(off + c)]
    return s

@ijit
def _dv2(mtab, um, y, Wn, a0, a1, b0, b1, k):
    """Output row ``y`` over two column ranges: a0..a1 first, then b0..b1 (as ``_dv`` nested)."""
    off = O_C + y * NS
    return _dv(mtab, um, off, Wn, b0, b1, k, _dv(mtab, um, off, Wn, a0, a1, k, 0.0))


@kjit
def _outputs_v(mtab, um, Wn, Wy, Wc, k0, k1, ext):
    """Outputs (``STREAM_OUTPUT_NAMES`` rows of ``Wy``) of the new state ``Wn`` and command
    ``Wc`` over the block structure (``C_SUPPORT``); one loop per group of outputs, so that
    each group's coefficients stay in registers."""
    for k in range(k0, k1):
        Wy[U(Y_TD * CHUNK + k)] = _dv2(mtab, um, Y_TD, Wn, 2, 3, 4, 5, k)
        Wy[U(Y_PTD * CHUNK + k)] = _dv2(mtab, um, Y_PTD, Wn, 4, 5, 19, 20, k)
        Wy[U(Y_SD * CHUNK + k)] = _dv2(mtab, um, Y_SD, Wn, 0, 1, 2, 3, k)
        Wy[U(Y_SV * CHUNK + k)] = _dv2(mtab, um, Y_SV, Wn, 1, 2, 3, 4, k)
        Wy[U(Y_ZR * CHUNK + k)] = _dv(mtab, um, O_C + Y_ZR * NS, Wn, 4, 5, k, 0.0)
        Wy[U(Y_WV * CHUNK + k)] = _dv(mtab, um, O_C + Y_WV * NS, Wn, 3, 4, k, 0.0)
        Wy[U(Y_CV * CHUNK + k)] = _dv(mtab, um, O_C + Y_CV * NS, Wn, 1, 2, k, 0.0)
        Wy[U(Y_PSD * CHUNK + k)] = _dv2(mtab, um, Y_PSD, Wn, 17, 18, 19, 20, k)
    for k in range(k0, k1):
        Wy[U(Y_CA * CHUNK + k)] = _dv(mtab, um, O_C + Y_CA * NS, Wn, 0, 4, k, 0.0)
        Wy[U(Y_PCA * CHUNK + k)] = _dv(mtab, um, O_C + Y_PCA * NS, Wn, 17, 21, k, 0.0)
        Wy[U(Y_WAL * CHUNK + k)] = _dv(mtab, um, O_C + Y_WAL * NS, Wn, 0, 9, k, 0.0)
    for k in range(k0, k1):
        Wy[U(Y_ALPHA * CHUNK + k)] = _dv(mtab, um, O_C + Y_ALPHA * NS, Wn, 5, 9, k, 0.0)
        Wy[U(Y_ARATE * CHUNK + k)] = _dv(mtab, um, O_C + Y_ARATE * NS, Wn, 5, 9, k, 0.0)
        Wy[U(Y_AEFF * CHUNK + k)] = _dv(mtab, um, O_C + Y_AEFF * NS, Wn, 5, 9, k, 0.0)
        Wy[U(Y_AACC * CHUNK + k)] = (_dv(mtab, um, O_C + Y_AACC * NS, Wn, 5, 9, k, 0.0)
                                     + Wc[U(k)] * mtab[um, U(O_DU + Y_AACC)])
        Wy[U(Y_RH * CHUNK + k)] = _dv(mtab, um, O_C + Y_RH * NS, Wn, 9, 13, k, 0.0)
        Wy[U(Y_CS * CHUNK + k)] = _dv(mtab, um, O_C + Y_CS * NS, Wn, 13, 17, k, 0.0)
    if ext:
        for k in range(k0, k1):
            Wy[U(Y_PRH * CHUNK + k)] = _dv(mtab, um, O_C + Y_PRH * NS, Wn, 21, 25, k, 0.0)
            Wy[U(Y_PCS * CHUNK + k)] = _dv(mtab, um, O_C + Y_PCS * NS, Wn, 25, 29, k, 0.0)

@rjit
def _sensors_loop(mtab, um, Wy, Wact, Wo, k0, k1, kv, kind, lp):
    """The "sensors" observation (``observation.SENSOR_NAMES`` order) for one lift-curve kind."""
    m_u = mtab[um, U(O_K + K_INVMU)]
    s0 = mtab[um, U(O_ISC)]
    s1 = mtab[um, U(O_ISC + 1)]
    s2 = mtab[um, U(O_ISC + 2)]
    s3 = mtab[um, U(O_ISC + 3)]
    s4 = mtab[um, U(O_ISC + 4)]
    s5 = mtab[um, U(O_ISC + 5)]
    s6 = mtab[um, U(O_ISC + 6)]
    s7 = mtab[um, U(O_ISC + 7)]
    for k in range(k0, k1):
        res = _lift_residual(Wy[U(Y_AEFF * CHUNK + k)], kv, kind, lp)
        Wo[U(k)] = _scaled(Wy[U(Y_TD * CHUNK + k)], s0)
        Wo[U(CHUNK + k)] = _scaled(Wy[U(Y_SD * CHUNK + k)], s1)
        Wo[U(2 * CHUNK + k)] = _scaled(Wy[U(Y_SV * CHUNK + k)], s2)
        Wo[U(3 * CHUNK + k)] = _scaled(Wy[U(Y_CA * CHUNK + k)], s3)
        Wo[U(4 * CHUNK + k)] = _scaled(_wheel_accel(Wy[U(Y_WAL * CHUNK + k)], res, m_u), s4)
        Wo[U(5 * CHUNK + k)] = _scaled(Wy[U(Y_ALPHA * CHUNK + k)], s5)
        Wo[U(6 * CHUNK + k)] = _scaled(Wy[U(Y_ARATE * CHUNK + k)], s6)
        Wo[U(7 * CHUNK + k)] = _scaled(Wact[U(k)], s7)


@kjit
def _sensors_v(mtab, um, Wy, Wact, Wo, k0, k1, kv, kind, lp):
    """The "sensors" observation (8 rows of ``Wo``) from the outputs ``Wy`` and the action
    (one loop per lift-curve kind: the kind is a constant inside each)."""
    if kind == LIFT_CUBIC:
        _sensors_loop(mtab, um, Wy, Wact, Wo, k0, k1, kv, LIFT_CUBIC, lp)
    elif kind == LIFT_TABLE:
        _sensors_loop(mtab, um, Wy, Wact, Wo, k0, k1, kv, LIFT_TABLE, lp)
    else:
        _sensors_loop(mtab, um, Wy, Wact, Wo, k0, k1, kv, LIFT_LINEAR, lp)


@kjit
def _road_reward_v(Wsig, Wnorm, Wroad, Wrew, k0, k1):
    """Road-holding term -y^2 / normaliser, also the reward (comfort / effort terms add on)."""
    for k in range(k0, k1):
        road = _road_term(Wsig[U(k)], Wnorm[U(k)])
        Wroad[U(k)] = road
        Wrew[U(k)] = road

@rjit
def _power_loop(mtab, um, oe, op, F, Wc, Wpw, lo, k0, k1, M, inertia, hk, cd0, inv_cd_den, kind, lp, octant):
    """Sum of the squared power over the M samples into ``Wpw``; with ``octant`` (a constant) the
    power's cos / sin skip their range reduction, and the return value says whether any angle
    needed it (then the caller redoes the chunk without ``octant``)."""
    for k in range(k0, k1):
        Wpw[U(k)] = 0.0
    far = 0
    for j in range(M):
        e0, e1, e2 = mtab[um, U(oe + 5 * j)], mtab[um, U(oe + 5 * j + 1)], mtab[um, U(oe + 5 * j + 2)]
        e3, e4 = mtab[um, U(oe + 5 * j + 3)], mtab[um, U(oe + 5 * j + 4)]
        r0, r1, r2 = mtab[um, U(op + 10 * j)], mtab[um, U(op + 10 * j + 1)], mtab[um, U(op + 10 * j + 2)]
        r3, r4 = mtab[um, U(op + 10 * j + 3)], mtab[um, U(op + 10 * j + 4)]
        a0, a1, a2 = mtab[um, U(op + 10 * j + 5)], mtab[um, U(op + 10 * j + 6)], mtab[um, U(op + 10 * j + 7)]
        a3, a4 = mtab[um, U(op + 10 * j + 8)], mtab[um, U(op + 10 * j + 9)]
        for k in range(k0, k1):
            x5 = F[U(5), U(lo + k)]
            x6 = F[U(6), U(lo + k)]
            x7 = F[U(7), U(lo + k)]
            x8 = F[U(8), U(lo + k)]
            cmd = Wc[U(k)]
            ae = e0 * x5 + e1 * x6 + e2 * x7 + e3 * x8 + e4 * cmd
            ar = r0 * x5 + r1 * x6 + r2 * x7 + r3 * x8 + r4 * cmd
            aa = a0 * x5 + a1 * x6 + a2 * x7 + a3 * x8 + a4 * cmd
            if octant:
                far |= outside_octant(ae)
                p = _power_octant(ae, ar, aa, kind, lp, inertia, hk, cd0, inv_cd_den)
            else:
                p = _power(ae, ar, aa, kind, lp, inertia, hk, cd0, inv_cd_den)
            Wpw[U(k)] += p * p
    return far


@rjit
def _power_kind(mtab, um, oe, op, F, Wc, Wpw, lo, k0, k1, M, inertia, hk, cd0, icd, kind, lp):
    """The chunk's power sums for one lift-curve kind (a constant): the first-octant pass, and the
    general one where an angle left the octant (the same numbers either way)."""
    if _power_loop(mtab, um, oe, op, F, Wc, Wpw, lo, k0, k1, M, inertia, hk, cd0, icd, kind, lp, True):
        _power_loop(mtab, um, oe, op, F, Wc, Wpw, lo, k0, k1, M, inertia, hk, cd0, icd, kind, lp, False)


@kjit
def _power_v(mtab, um, meta, F, Wc, Wpw, lo, k0, k1, kind, lp):
    """RMS of the actuator mechanical power (``airfoil.actuator_power_of``) over the step's physics
    samples, the sub-step midpoints of the start-of-step chain state and the held command [W]."""
    oe, op, M = meta[M_O_E], meta[M_O_PW], meta[M_M]
    inertia, hk = mtab[um, U(O_K + K_INERTIA)], mtab[um, U(O_K + K_HK)]
    cd0, icd = mtab[um, U(O_K + K_CD0)], mtab[um, U(O_K + K_INVCDDEN)]
    if kind == LIFT_CUBIC:
        _power_kind(mtab, um, oe, op, F, Wc, Wpw, lo, k0, k1, M, inertia, hk, cd0, icd, LIFT_CUBIC, lp)
    elif kind == LIFT_TABLE:
        _power_kind(mtab, um, oe, op, F, Wc, Wpw, lo, k0, k1, M, inertia, hk, cd0, icd, LIFT_TABLE, lp)
    else:
        _power_kind(mtab, um, oe, op, F, Wc, Wpw, lo, k0, k1, M, inertia, hk, cd0, icd, LIFT_LINEAR, lp)
    inv_m = 1.0 / M
    for k in range(k0, k1):
        Wpw[U(k)] = np.sqrt(Wpw[U(k)] * inv_m)


@rjit
def _fused_residuals(mtab, um, oe, F, Wc, Wr, lo, k0, k1, kv, kind, lp):
    """The 5 sub-step lift residuals of the fused path into ``Wr`` (``kind`` a constant)."""
    for k in range(k0, k1):
        cmd = Wc[U(k)]
        x5 = F[U(5), U(lo + k)]
        x6 = F[U(6), U(lo + k)]
        x7 = F[U(7), U(lo + k)]
        x8 = F[U(8), U(lo + k)]
        Wr[U(k)] = _res(mtab[um, U(oe)], mtab[um, U(oe + 1)], mtab[um, U(oe + 2)], mtab[um, U(oe + 3)],
                        mtab[um, U(oe + 4)], x5, x6, x7, x8, cmd, kv, kind, lp)
        Wr[U(CHUNK + k)] = _res(mtab[um, U(oe + 5)], mtab[um, U(oe + 6)], mtab[um, U(oe + 7)],
                                mtab[um, U(oe + 8)], mtab[um, U(oe + 9)], x5, x6, x7, x8, cmd,
                                kv, kind, lp)
        Wr[U(2 * CHUNK + k)] = _res(mtab[um, U(oe + 10)], mtab[um, U(oe + 11)], mtab[um, U(oe + 12)],
                                    mtab[um, U(oe + 13)], mtab[um, U(oe + 14)], x5, x6, x7, x8, cmd,
                                    kv, kind, lp)
        Wr[U(3 * CHUNK + k)] = _res(mtab[um, U(oe + 15)], mtab[um, U(oe + 16)], mtab[um, U(oe + 17)],
                                    mtab[um, U(oe + 18)], mtab[um, U(oe + 19)], x5, x6, x7, x8, cmd,
                                    kv, kind, lp)
        Wr[U(4 * CHUNK + k)] = _res(mtab[um, U(oe + 20)], mtab[um, U(oe + 21)], mtab[um, U(oe + 22)],
                                    mtab[um, U(oe + 23)], mtab[um, U(oe + 24)], x5, x6, x7, x8, cmd,
                                    kv, kind, lp)


@kjit
def _fused_update(mtab, um, meta, F, Wc, Wz, Wr, Wo, lo, k0, k1, kv, kind, lp):
    """Transition + command + residual lift (M = 5) + road noise (R = 4): the default
    configuration.  As numpy groups it: ((A x + B u) + G r) + L z, each product its own sum
    (independent dependency chains, for the CPU; the transition's split in two).

    ``Wc`` the command row, ``Wz`` the 4 normal rows, ``Wr`` the 5 residual rows (written
    here), ``Wo`` the new state (scratch views, see above).  One pass for the residuals, then
    one vector loop per state row: a row's ~25 coefficients stay in registers through its
    loop (one loop over all rows would need ~700, which LLVM hoists and then spills: two
    memory operations per multiply-add)."""
    oe = meta[M_O_E]
    og = meta[M_O_GRES]
    ol = meta[M_O_L]
    if kind == LIFT_CUBIC:
        _fused_residuals(mtab, um, oe, F, Wc, Wr, lo, k0, k1, kv, LIFT_CUBIC, lp)
    else:
        _fused_residuals(mtab, um, oe, F, Wc, Wr, lo, k0, k1, kv, LIFT_TABLE, lp)
    _row_a(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, 0, 4, 9)
    _row_a(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, 1, 4, 9)
    _row_a(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, 2, 4, 9)
    _row_a(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, 3, 4, 9)
    for k in range(k0, k1):
        t = F[U(4), U(lo + k)] * mtab[um, U(O_AD + 4 * NS + 4)]
        Wo[U(4 * CHUNK + k)] = t + _lsum_v(mtab, um, ol, 4, Wz, k)
    _row_s(mtab, um, F, Wc, Wo, lo, k0, k1, 5)
    _row_s(mtab, um, F, Wc, Wo, lo, k0, k1, 6)
    _row_s(mtab, um, F, Wc, Wo, lo, k0, k1, 7)
    _row_s(mtab, um, F, Wc, Wo, lo, k0, k1, 8)
    _row_a(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, 9, 6, 13)
    _row_a(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, 10, 6, 13)
    _row_a(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, 11, 6, 13)
    _row_a(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, 12, 6, 13)
    _row_c(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, 13)
    _row_c(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, 14)
    _row_c(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, 15)
    _row_c(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, 16)
    _row_p(mtab, um, ol, F, Wz, Wo, lo, k0, k1, 17)
    _row_p(mtab, um, ol, F, Wz, Wo, lo, k0, k1, 18)
    _row_p(mtab, um, ol, F, Wz, Wo, lo, k0, k1, 19)
    _row_p(mtab, um, ol, F, Wz, Wo, lo, k0, k1, 20)
    if meta[M_S] == NS:
        _row_fr(mtab, um, ol, F, Wz, Wo, lo, k0, k1, 21)
        _row_fr(mtab, um, ol, F, Wz, Wo, lo, k0, k1, 22)
        _row_fr(mtab, um, ol, F, Wz, Wo, lo, k0, k1, 23)
        _row_fr(mtab, um, ol, F, Wz, Wo, lo, k0, k1, 24)
        _row_fc(mtab, um, ol, F, Wz, Wo, lo, k0, k1, 25)
        _row_fc(mtab, um, ol, F, Wz, Wo, lo, k0, k1, 26)
        _row_fc(mtab, um, ol, F, Wz, Wo, lo, k0, k1, 27)
        _row_fc(mtab, um, ol, F, Wz, Wo, lo, k0, k1, 28)

@rjit
def _substep_residuals(mtab, um, meta, F, W, ws, lo, k0, k1, M, kv, kind, lp):
    """Lift residual held over each sub-step, evaluated at its midpoint (start-of-step chain),
    added to the new state (the generic path; ``kind`` a constant)."""
    oe = meta[M_O_E]
    og = meta[M_O_GRES]
    for j in range(M):
        e0 = mtab[um, U(oe + 5 * j)]
        e1 = mtab[um, U(oe + 5 * j + 1)]
        e2 = mtab[um, U(oe + 5 * j + 2)]
        e3 = mtab[um, U(oe + 5 * j + 3)]
        e4 = mtab[um, U(oe + 5 * j + 4)]
        gj = og + j * NS
        for k in range(k0, k1):
            am = (e0 * F[U(5), U(lo + k)] + e1 * F[U(6), U(lo + k)]
                  + e2 * F[U(7), U(lo + k)] + e3 * F[U(8), U(lo + k)]
                  + e4 * W[ws, U(W_CMD * CHUNK + k)])
            res = _lift_residual(am, kv, kind, lp)
            W[ws, U(W_PW * CHUNK + k)] = res
            for r in range(0, 4):
                W[ws, U((WN + r) * CHUNK + k)] += res * mtab[um, U(gj + r)]
            for r in range(9, 17):
                W[ws, U((WN + r) * CHUNK + k)] += res * mtab[um, U(gj + r)]


@rjit
def _command(mtab, um, W, ws, k0, k1):
    """Clip the actions to [-1, 1] (the physical stop) and scale them to the angle command."""
    amax = mtab[um, U(O_K + K_AMAX)]
    for k in range(k0, k1):
        a = W[ws, U(W_ACT * CHUNK + k)]
        a = a if a > -1.0 else -1.0
        a = a if a < 1.0 else 1.0
        W[ws, U(W_ACT * CHUNK + k)] = a
        W[ws, U(W_CMD * CHUNK + k)] = a * amax


@rjit
def _transition(mtab, um, F, W, ws, lo, k0, k1):
    """The generic path's transition over the block structure, plus the held command."""
    for k in range(k0, k1):
        cmd = W[ws, U(W_CMD * CHUNK + k)]
        for r in range(0, 4):
            s = _fdot(mtab, um, O_AD + r * NS, F, lo, 0, 9, k, 0.0)
            W[ws, U((WN + r) * CHUNK + k)] = s + cmd * mtab[um, U(O_BU + r)]
        W[ws, U((WN + 4) * CHUNK + k)] = F[U(4), U(lo + k)] * mtab[um, U(O_AD + 4 * NS + 4)]
        for r in range(5, 9):
            s = _fdot(mtab, um, O_AD + r * NS, F, lo, 5, 9, k, 0.0)
            W[ws, U((WN + r) * CHUNK + k)] = s + cmd * mtab[um, U(O_BU + r)]
        for r in range(9, 13):
            s = _fdot(mtab, um, O_AD + r * NS, F, lo, 0, 13, k, 0.0)
            W[ws, U((WN + r) * CHUNK + k)] = s + cmd * mtab[um, U(O_BU + r)]
        for r in range(13, 17):
            s = _fdot(mtab, um, O_AD + r * NS, F, lo, 0, 9, k, 0.0)
            s = _fdot(mtab, um, O_AD + r * NS, F, lo, 13, 17, k, s)
            W[ws, U((WN + r) * CHUNK + k)] = s + cmd * mtab[um, U(O_BU + r)]
        for r in range(17, 21):
            s = _fdot(mtab, um, O_AD + r * NS, F, lo, 4, 5, k, 0.0)
            s = _fdot(mtab, um, O_AD + r * NS, F, lo, 17, 21, k, s)
            W[ws, U((WN + r) * CHUNK + k)] = s


@rjit
def _twin_filters(mtab, um, F, W, ws, lo, k0, k1):
    """The twin's weight filters: as the car's rows 9-16, twin columns, no airfoil."""
    for k in range(k0, k1):
        for r in range(21, 25):
            s = _fdot(mtab, um, O_AD + r * NS, F, lo, 17, 21, k, 0.0)
            s = _fdot(mtab, um, O_AD + r * NS, F, lo, 4, 5, k, s)
            W[ws, U((WN + r) * CHUNK + k)] = _fdot(mtab, um, O_AD + r * NS, F, lo, 21, 25, k, s)
        for r in range(25, 29):
            s = _fdot(mtab, um, O_AD + r * NS, F, lo, 17, 21, k, 0.0)
            s = _fdot(mtab, um, O_AD + r * NS, F, lo, 4, 5, k, s)
            W[ws, U((WN + r) * CHUNK + k)] = _fdot(mtab, um, O_AD + r * NS, F, lo, 25, 29, k, s)


@rjit
def _road_noise(mtab, um, meta, W, ws, k0, k1, R, S):
    """The road noise response of the generic path."""
    ol = meta[M_O_L]
    for q in range(R):
        # the current direction in a fixed row, so that LLVM sees constant row distances
        for k in range(k0, k1):
            W[ws, U(W_ZQ * CHUNK + k)] = W[ws, U((WZ + q) * CHUNK + k)]
        for k in range(k0, k1):
            z = W[ws, U(W_ZQ * CHUNK + k)]
            for r in range(0, 5):
                W[ws, U((WN + r) * CHUNK + k)] += z * mtab[um, U(ol + q * NS + r)]
            for r in range(9, S):
                W[ws, U((WN + r) * CHUNK + k)] += z * mtab[um, U(ol + q * NS + r)]


@rjit
def _road_slope(mtab, um, meta, W, ws, ix, slopes, lo, k0, k1, M, T, S):
    """The road slope response (profile roads)."""
    ogs = meta[M_O_GS]
    for j in range(M):
        gj = ogs + j * NS
        for k in range(k0, k1):
            b = lo + k
            tb = ix[I_T, U(b)]
            sl = slopes[U(b), U(tb if tb < T - 1 else T - 1), U(j)]
            for r in range(0, 5):
                W[ws, U((WN + r) * CHUNK + k)] += sl * mtab[um, U(gj + r)]
            for r in range(9, S):
                W[ws, U((WN + r) * CHUNK + k)] += sl * mtab[um, U(gj + r)]


@rjit
def _generic_update(mtab, um, meta, F, W, ws, ix, slopes, lo, k0, k1, kv, kind, lp):
    """Any configuration: transition, twin filters, residual lift, noise and slope in turn."""
    S = meta[M_S]
    M = meta[M_M]
    R = meta[M_R]
    _transition(mtab, um, F, W, ws, lo, k0, k1)
    if S == NS:
        _twin_filters(mtab, um, F, W, ws, lo, k0, k1)
    if kind == LIFT_CUBIC:
        _substep_residuals(mtab, um, meta, F, W, ws, lo, k0, k1, M, kv, LIFT_CUBIC, lp)
    elif kind == LIFT_TABLE:
        _substep_residuals(mtab, um, meta, F, W, ws, lo, k0, k1, M, kv, LIFT_TABLE, lp)
    _road_noise(mtab, um, meta, W, ws, k0, k1, R, S)
    if meta[M_PROFILE] != 0:
        _road_slope(mtab, um, meta, W, ws, ix, slopes, lo, k0, k1, M, meta[M_T], S)


@rjit
def _observe(mtab, um, meta, W, ws, ix, lo, k0, k1, kv, kind, lp):
    """The observation rows of the scratch (``observation.build_observation``'s order)."""
    D = meta[M_D]
    wv = W[ws]
    sensor_noise = meta[M_SENSOR_NOISE] != 0
    if sensor_noise:
        _normals(W, ws, ix, I_SKEY, lo, k0, k1, D, WSN, -1, mtab[um, U(O_K + K_NSTD)])
    if meta[M_OBS_FULL] != 0:
        for i in range(D - 1):
            sc = mtab[um, U(O_ISC + i)]
            for k in range(k0, k1):
                W[ws, U((WO + i) * CHUNK + k)] = _scaled(W[ws, U((WN + i) * CHUNK + k)], sc)
        sc = mtab[um, U(O_ISC + D - 1)]
        for k in range(k0, k1):
            W[ws, U((WO + D - 1) * CHUNK + k)] = _scaled(W[ws, U(W_ACT * CHUNK + k)], sc)
    else:
        _sensors_v(mtab, um, wv[WY * CHUNK:(WY + NP) * CHUNK], wv[W_ACT * CHUNK:(W_ACT + 1) * CHUNK],
                   wv[WO * CHUNK:(WO + 8) * CHUNK], k0, k1, kv, kind, lp)
    if sensor_noise:
        for i in range(D):
            for k in range(k0, k1):
                W[ws, U((WO + i) * CHUNK + k)] = W[ws, U((WO + i) * CHUNK + k)] + W[ws, U((WSN + i) * CHUNK + k)]


@rjit
def _reward(mtab, um, meta, W, ws, k0, k1):
    """The reward and its terms (``reward.road_holding_term`` ...), summed in their order."""
    wv = W[ws]
    if meta[M_REWARD_VAR] != 0:
        _road_reward_v(wv[(WY + Y_TD) * CHUNK:(WY + Y_TD + 1) * CHUNK], wv[W_VN * CHUNK:(W_VN + 1) * CHUNK],
                       wv[W_TROAD * CHUNK:(W_TROAD + 1) * CHUNK], wv[W_REW * CHUNK:(W_REW + 1) * CHUNK], k0, k1)
    else:
        _road_reward_v(wv[(WY + Y_RH) * CHUNK:(WY + Y_RH + 1) * CHUNK], wv[W_RHN * CHUNK:(W_RHN + 1) * CHUNK],
                       wv[W_TROAD * CHUNK:(W_TROAD + 1) * CHUNK], wv[W_REW * CHUNK:(W_REW + 1) * CHUNK], k0, k1)
    if meta[M_COMFORT] != 0:
        wc = mtab[um, U(O_K + K_WC)]
        for k in range(k0, k1):
            c = _comfort_term(W[ws, U((WY + Y_CS) * CHUNK + k)], W[ws, U(W_CN * CHUNK + k)], wc)
            W[ws, U(W_TCOMF * CHUNK + k)] = c
            W[ws, U(W_REW * CHUNK + k)] = W[ws, U(W_REW * CHUNK + k)] + c
    if meta[M_EFFORT] != 0:
        we = mtab[um, U(O_K + K_WE)]
        for k in range(k0, k1):
            e = _effort_term(W[ws, U(W_ACT * CHUNK + k)], we)
            W[ws, U(W_TEFF * CHUNK + k)] = e
            W[ws, U(W_REW * CHUNK + k)] = W[ws, U(W_REW * CHUNK + k)] + e


@kjit
def _run(mtab, m, meta, F, W, ws, ix, slopes, lo, k0, k1):
    """One step of the chunk's cars k0..k1 (scratch columns), which share model row m."""
    M = meta[M_M]
    R = meta[M_R]
    kind = meta[M_LIFT]
    um = U(m)
    wv = W[ws]  # this slot's scratch; its row views are the noalias arguments of the helpers
    kv = mtab[um, U(O_K + K_KV)]
    lp = mtab[m, meta[M_O_LIFT]:meta[M_O_LIFT] + meta[M_NLIFT]]  # packed lift curve (airfoil.lift_params)
    _command(mtab, um, W, ws, k0, k1)
    if R > 0:  # road normals, times sigma
        _normals(W, ws, ix, I_NKEY, lo, k0, k1, R, WZ, W_SIG, 1.0)
    if kind != LIFT_LINEAR and M == 5 and R == 4 and meta[M_PROFILE] == 0:
        _fused_update(mtab, um, meta, F, wv[W_CMD * CHUNK:(W_CMD + 1) * CHUNK], wv[WZ * CHUNK:(WZ + 4) * CHUNK],
                      wv[WRES * CHUNK:(WRES + 5) * CHUNK], wv[WN * CHUNK:(WN + NS) * CHUNK], lo, k0, k1,
                      kv, kind, lp)
    else:
        _generic_update(mtab, um, meta, F, W, ws, ix, slopes, lo, k0, k1, kv, kind, lp)
    # outputs of the new state (noalias scratch views: vector loops without overlap checks)
    _outputs_v(mtab, um, wv[WN * CHUNK:(WN + NS) * CHUNK], wv[WY * CHUNK:(WY + NP) * CHUNK],
               wv[W_CMD * CHUNK:(W_CMD + 1) * CHUNK], k0, k1, meta[M_S] == NS)
    _observe(mtab, um, meta, W, ws, ix, lo, k0, k1, kv, kind, lp)
    _reward(mtab, um, meta, W, ws, k0, k1)
    if meta[M_RECORD] != RECORD_NONE:  # actuator power (recorded signals only; F still holds x_k)
        _power_v(mtab, um, meta, F, wv[W_CMD * CHUNK:(W_CMD + 1) * CHUNK], wv[W_PW * CHUNK:(W_PW + 1) * CHUNK],
                 lo, k0, k1, kind, lp)


@kjit
def _obs8(Wo, obs, lo, n):
    """The 8 observation rows of the scratch into ``obs[lo:lo + n]`` (float32, car-major)."""
    for k in range(n):
        b = U(lo + k)
        obs[b, U(0)] = np.float32(Wo[U(k)])
        obs[b, U(1)] = np.float32(Wo[U(CHUNK + k)])
        obs[b, U(2)] = np.float32(Wo[U(2 * CHUNK + k)])
        obs[b, U(3)] = np.float32(Wo[U(3 * CHUNK + k)])
        obs[b, U(4)] = np.float32(Wo[U(4 * CHUNK + k)])
        obs[b, U(5)] = np.float32(Wo[U(5 * CHUNK + k)])
        obs[b, U(6)] = np.float32(Wo[U(6 * CHUNK + k)])
        obs[b, U(7)] = np.float32(Wo[U(7 * CHUNK + k)])

@rjit
def _load(meta, F, W, ws, lo, n):
    """The chunk's actions, road sigmas and reward normalisers into the scratch."""
    ab = meta[M_ABASE]
    for k in range(n):
        W[ws, U(W_ACT * CHUNK + k)] = F[U(ab + A_ACT), U(lo + k)]
    for k in range(n):
        W[ws, U(W_SIG * CHUNK + k)] = F[U(ab + A_SIGMA), U(lo + k)]
    if meta[M_COMFORT] != 0:
        for k in range(n):
            W[ws, U(W_CN * CHUNK + k)] = F[U(ab + A_CN), U(lo + k)]
    if meta[M_REWARD_VAR] != 0:
        for k in range(n):
            W[ws, U(W_VN * CHUNK + k)] = F[U(ab + A_VN), U(lo + k)]
    else:
        for k in range(n):
            W[ws, U(W_RHN * CHUNK + k)] = F[U(ab + A_RHN), U(lo + k)]


@rjit
def _store(meta, F, W, ws, lo, n):
    """The new state, the outputs and command (if stored), the reward and its terms into ``F``."""
    S = meta[M_S]
    P = meta[M_P]
    ab = meta[M_ABASE]
    yb = meta[M_YBASE]
    for r in range(S):
        for k in range(n):
            F[U(r), U(lo + k)] = W[ws, U((WN + r) * CHUNK + k)]
    store_y = meta[M_STORE_Y] != 0
    if store_y:
        for q in range(P):
            for k in range(n):
                F[U(yb + q), U(lo + k)] = W[ws, U((WY + q) * CHUNK + k)]
        for k in range(n):
            F[U(ab + A_CMD), U(lo + k)] = W[ws, U(W_CMD * CHUNK + k)]
    for k in range(n):
        F[U(ab + A_REW), U(lo + k)] = W[ws, U(W_REW * CHUNK + k)]
    if store_y or meta[M_COMFORT] != 0 or meta[M_EFFORT] != 0:
        for k in range(n):
            F[U(ab + A_TROAD), U(lo + k)] = W[ws, U(W_TROAD * CHUNK + k)]
    if meta[M_COMFORT] != 0:
        for k in range(n):
            F[U(ab + A_TCOMF), U(lo + k)] = W[ws, U(W_TCOMF * CHUNK + k)]
    if meta[M_EFFORT] != 0:
        for k in range(n):
            F[U(ab + A_TEFF), U(lo + k)] = W[ws, U(W_TEFF * CHUNK + k)]


@rjit
def _store_obs(meta, W, ws, obs, lo, n):
    """The observation rows of the scratch into ``obs`` (float32)."""
    D = meta[M_D]
    if D == 8:  # the default observation: constant columns, which LLVM stores as a transpose
        wv = W[ws]
        _obs8(wv[WO * CHUNK:(WO + 8) * CHUNK], obs, lo, n)
    else:
        for k in range(n):
            for i in range(D):
                obs[U(lo + k), U(i)] = np.float32(W[ws, U((WO + i) * CHUNK + k)])


@rjit
def _record_welch(meta, ix, rec, W, ws, lo, n):
    """The recorded signals (``layout.RECORDED``) of this step into the Welch records."""
    T = meta[M_T]
    t0 = ix[I_T, U(lo)]
    same = True
    for k in range(n):
        same = same and ix[I_T, U(lo + k)] == t0
    if same:
        ti = U(min(t0, T - 1))
        for s in range(len(REC_ROWS)):
            row = REC_ROWS[s]
            for k in range(n):
                rec[U(s), ti, U(lo + k)] = W[ws, U(row * CHUNK + k)]
    else:
        for k in range(n):
            ti = U(min(ix[I_T, U(lo + k)], T - 1))
            for s in range(len(REC_ROWS)):
                rec[U(s), ti, U(lo + k)] = W[ws, U(REC_ROWS[s] * CHUNK + k)]


@rjit
def _record_streaming(mtab, meta, F, W, ws, lo, n):
    """The running sums of the streaming metrics (``layout.STREAMED``, saturation, lift-off)."""
    sb = meta[M_STBASE]
    # one loop per sum: each touches a single row of F (vectorisable)
    for q in range(len(ST_ROWS)):
        row = ST_ROWS[q]
        dst = U(sb + q)
        for k in range(n):
            y = W[ws, U(row * CHUNK + k)]
            F[dst, U(lo + k)] += y * y
    mu = mtab[0, U(O_K + K_STATIC)]
    sat = mtab[0, U(O_K + K_SAT)]
    for k in range(n):
        F[U(sb + ST_SAT), U(lo + k)] += 1.0 if abs(W[ws, U(W_CMD * CHUNK + k)]) >= sat else 0.0
    for k in range(n):
        F[U(sb + ST_LIFT), U(lo + k)] += 1.0 if W[ws, U((WY + Y_TD) * CHUNK + k)] >= mu else 0.0
    for k in range(n):
        F[U(sb + ST_PLIFT), U(lo + k)] += 1.0 if W[ws, U((WY + Y_PTD) * CHUNK + k)] >= mu else 0.0


@kjit
def _chunk(mtab, meta, F, ix, rec, slopes, W, obs, ws, lo, hi):
    """One step of the cars lo..hi (at most CHUNK) in scratch slot ``ws``."""
    n = hi - lo
    _load(meta, F, W, ws, lo, n)
    k0 = 0
    while k0 < n:
        m = ix[I_MODEL, U(lo + k0)]
        k1 = k0 + 1
        while k1 < n and ix[I_MODEL, U(lo + k1)] == m:
            k1 += 1
        _run(mtab, m, meta, F, W, ws, ix, slopes, lo, k0, k1)
        k0 = k1
    _store(meta, F, W, ws, lo, n)
    _store_obs(meta, W, ws, obs, lo, n)
    if meta[M_RECORD] == RECORD_WELCH:
        _record_welch(meta, ix, rec, W, ws, lo, n)
    elif meta[M_RECORD] == RECORD_STREAMING:
        _record_streaming(mtab, meta, F, W, ws, lo, n)
    for k in range(n):
        ix[I_T, U(lo + k)] += 1


@kjit
def _car0(meta, F, ix):
    ab = meta[M_ABASE]
    yb = meta[M_YBASE]
    if meta[M_STORE_Y] == 0:
        return (F[ab + A_REW, 0], F[ab + A_REW, 0], 0.0, 0.0, 0.0, 0.0, ix[I_T, 0])
    return (F[ab + A_REW, 0], F[ab + A_TROAD, 0], F[ab + A_TCOMF, 0], F[ab + A_TEFF, 0],
            F[yb + Y_TD, 0], F[ab + A_CMD, 0], ix[I_T, 0])

@kjit
def step_serial(mtab, meta, F, ix, rec, slopes, W, obs):
    """One step of every car on the calling thread; returns car 0's
    (reward, road term, comfort term, effort term, tyre deflection, command, steps).

    ``W`` is the scratch, (slots, ``W_ROWS * CHUNK``) float64 (slot 0 is used)."""
    N = meta[M_N]
    for lo in range(0, N, CHUNK):
        _chunk(mtab, meta, F, ix, rec, slopes, W, obs, U(0), lo, min(lo + CHUNK, N))
    return _car0(meta, F, ix)

@njit(cache=True, parallel=True, error_model="numpy")
def step_parallel(mtab, meta, F, ix, rec, slopes, W, obs):
    """As :func:`step_serial`, with one scratch slot per block of chunks; blocks are
    spread over numba's threads (W needs ``n_blocks(N)`` slots)."""
    N = meta[M_N]
    nch = (N + CHUNK - 1) // CHUNK
    nblk = (nch + PARALLEL_BLOCK_CHUNKS - 1) // PARALLEL_BLOCK_CHUNKS
    for bi in prange(nblk):
        for c in range(bi * PARALLEL_BLOCK_CHUNKS, min((bi + 1) * PARALLEL_BLOCK_CHUNKS, nch)):
            lo = c * CHUNK
            _chunk(mtab, meta, F, ix, rec, slopes, W, obs, U(bi), lo, min(lo + CHUNK, N))
    return _car0(meta, F, ix)

@kjit
def normals_kernel(keys, t, r):
    """Kernel normals of (key, counter) pairs, (len(keys), r): for tests against numpy."""
    n = keys.size
    out = np.empty((n, r))
    W = np.empty((1, W_ROWS * CHUNK))
    ix = np.zeros((4, n), dtype=np.int64)
    for i in range(n):
        ix[I_NKEY, i] = keys[i]
        ix[I_T, i] = t[i]
    for lo in range(0, n, CHUNK):
        hi = min(lo + CHUNK, n)
        _normals(W, U(0), ix, I_NKEY, lo, 0, hi - lo, r, WZ, -1, 1.0)
        for j in range(r):
            for k in range(hi - lo):
                out[lo + k, j] = W[0, (WZ + j) * CHUNK + k]
    return out

