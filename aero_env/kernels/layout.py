"""The kernel's data layout: the fixed block structure, the packed model rows, the switches.

One packed row of ``mtab`` per distinct discrete model (:func:`pack_model`): the transition
matrix (dense, stride ``NS``), held-input response, outputs, observation scales and scalar
constants (:data:`CONSTANTS`) at fixed offsets (``O_*``), then the residual-lift and slope
responses, the midpoint maps of alpha_eff and of the power's rate and acceleration, the noise
factor and the packed lift curve (offsets in ``meta``, :class:`Layout`).  ``meta`` holds sizes
and switches (``M_*``); the per-car rows of ``F`` after the state and outputs are ``A_*``, the streaming sums ``ST_*``;
``I`` holds the step counter, the two noise keys and the model row (``I_*``).  The output rows
``Y_*`` and the recorded / streamed signals are looked up by name in the model's outputs.
"""

from __future__ import annotations

import numpy as np

from aero_env.dynamics import STREAM_OUTPUT_NAMES

#: Cars per chunk of the numba kernel (the trip count of its SIMD loops).
CHUNK = 64
#: Chunks per block of the parallel kernel (a block is one task for a thread).
PARALLEL_BLOCK_CHUNKS = 8


def n_blocks(n_cars: int) -> int:
    """Scratch slots ``step_parallel`` needs for ``n_cars``."""
    nch = (n_cars + CHUNK - 1) // CHUNK
    return max(1, (nch + PARALLEL_BLOCK_CHUNKS - 1) // PARALLEL_BLOCK_CHUNKS)

# ---------------------------------------------------------------- fixed structure
NS = 29  # largest state (21 + the 8 streaming-metric filter states)
NP = 19  # largest output vector
DMAX = 22  # largest observation
RMAX = 8  # largest noise rank the kernel supports

# model row: fixed part
O_AD = 0
O_BU = O_AD + NS * NS
O_C = O_BU + NS
O_DU = O_C + NP * NS
O_SC = O_DU + NP
O_K = O_SC + DMAX
#: Scalar constants of a model row, in order (``pack_model``'s ``k`` keys).
CONSTANTS = ("kv", "amax", "inv_mu", "inertia", "hk", "cd0", "inv_cd_den", "static", "noise_std", "wc", "we", "sat")
(K_KV, K_AMAX, K_INVMU, K_INERTIA, K_HK, K_CD0, K_INVCDDEN, K_STATIC, K_NSTD, K_WC, K_WE, K_SAT) = range(12)
N_K = len(CONSTANTS)
O_ISC = O_K + N_K  # 1 / observation scales (DMAX)
O_VAR = O_ISC + DMAX

# meta
(M_S, M_M, M_R, M_P, M_D, M_OBS_FULL, M_LIFT, M_REWARD_VAR, M_COMFORT, M_EFFORT, M_SENSOR_NOISE,
 M_RECORD, M_T, M_PROFILE, M_YBASE, M_ABASE, M_STBASE, M_O_GRES, M_O_GS, M_O_E, M_O_L, M_K,
 M_STORE_Y, M_N, M_O_LIFT, M_NLIFT, M_O_PW, M_HEADER) = range(28)

RECORD_NONE, RECORD_WELCH, RECORD_STREAMING = 0, 1, 2

# per-car rows of F after the outputs (offsets from meta[M_ABASE]; one corner, :class:`AuxRows`)
A_ACT, A_PREV, A_CMD, A_SIGMA, A_RHN, A_CN, A_VN, A_REW, A_TROAD, A_TCOMF, A_TEFF = range(11)
N_AUX = 11


class AuxRows:
    """Offsets (from ``meta[M_ABASE]``) of the per-car rows of a model with ``corners`` corners:
    per corner the action, command and the three reward normalisers; per car the previous action,
    road sigma, reward and its terms.  One corner gives the kernel's ``A_*`` (the numba kernel
    serves one-corner models)."""

    def __init__(self, corners: int = 1) -> None:
        C = self.C = int(corners)
        self.act = 0
        self.prev = C
        self.cmd = C + 1
        self.sigma = 2 * C + 1
        self.rhn = 2 * C + 2
        self.cn = 3 * C + 2
        self.vn = 4 * C + 2
        self.rew = 5 * C + 2
        self.troad, self.tcomf, self.teff = self.rew + 1, self.rew + 2, self.rew + 3
        self.size = self.teff + 1

    def rows(self, start: int) -> slice:
        """The C rows of a per-corner quantity starting at offset ``start``."""
        return slice(start, start + self.C)

# streaming sums (offsets from meta[M_STBASE])
(ST_RH, ST_RHP, ST_C, ST_CP, ST_TD, ST_PTD, ST_CA, ST_PCA, ST_ZR, ST_PW, ST_SAT, ST_LIFT,
 ST_PLIFT) = range(13)
N_STREAM = 13
# rows of I
I_T, I_NKEY, I_SKEY, I_MODEL = range(4)

# outputs: their rows in dynamics.STREAM_OUTPUT_NAMES
(Y_TD, Y_PTD, Y_SD, Y_SV, Y_CA, Y_PCA, Y_WAL, Y_ZR, Y_ALPHA, Y_ARATE, Y_AEFF, Y_AACC, Y_RH, Y_CS,
 Y_WV, Y_CV, Y_PSD, Y_PRH, Y_PCS) = (STREAM_OUTPUT_NAMES.index(n) for n in (
    "tire_deflection", "passive_tire_deflection", "suspension_deflection", "suspension_velocity", "chassis_accel",
    "passive_chassis_accel", "wheel_accel_linear", "road_height", "alpha", "alpha_rate", "alpha_eff", "alpha_accel",
    "road_holding_signal", "comfort_signal", "wheel_velocity", "chassis_velocity", "passive_suspension_deflection",
    "passive_road_holding_signal", "passive_comfort_signal"))

#: Column ranges of each state row's non-zeros in the transition matrix (block structure of
#: ``dynamics.build_discrete_model`` and ``dynamics.streaming_model``).
AD_SUPPORT = (
    [((0, 9),)] * 4 + [((4, 5),)] + [((5, 9),)] * 4 + [((0, 13),)] * 4 + [((0, 9), (13, 17))] * 4
    + [((4, 5), (17, 21))] * 4 + [((4, 5), (17, 25))] * 4 + [((4, 5), (17, 21), (25, 29))] * 4
)
#: Rows reached by the command, the residual lift force, the road noise and the slope.
BU_ROWS = tuple(range(0, 4)) + tuple(range(5, 17))
GRES_ROWS = tuple(range(0, 4)) + tuple(range(9, 17))
L_ROWS = tuple(range(0, 5)) + tuple(range(9, 29))
GS_ROWS = L_ROWS
#: Column ranges of each output's non-zeros.
C_SUPPORT = (
    ((2, 3), (4, 5)), ((4, 5), (19, 20)), ((0, 1), (2, 3)), ((1, 2), (3, 4)), ((0, 4),), ((17, 21),),
    ((0, 9),), ((4, 5),), ((5, 9),), ((5, 9),), ((5, 9),), ((5, 9),), ((9, 13),), ((13, 17),),
    ((3, 4),), ((1, 2),), ((17, 18), (19, 20)), ((21, 25),), ((25, 29),),
)
DU_ROWS = (Y_AACC,)

# scratch rows (W is 1-D: row r, car k at r * CHUNK + k)
WX = 0  # state at the start of the step (NS rows)
WN = WX + NS  # new state
WY = WN + NS  # outputs
WZ = WY + NP  # road normals (RMAX + 1 rows)
WSN = WZ + RMAX + 1  # sensor normals (DMAX rows)
WA = WSN + DMAX
(W_ACT, W_CMD, W_SIG, W_RHN, W_CN, W_VN, W_REW, W_TROAD, W_TCOMF, W_TEFF, W_PW, W_ZQ) = range(WA, WA + 12)
WO = WA + 12  # observation entries (DMAX rows)
WRES = WO + DMAX  # residual lift forces of the sub-steps (fused path: 5 rows)
W_ROWS = WRES + 5

#: The signals recorded for the Welch metrics (``metrics.episode_metrics`` inputs), in order.
#: ``power`` is the RMS of the actuator power over the step's physics samples (the sub-step
#: midpoints, ``DiscreteModel.E_mid`` / ``E_power``) [W], so its RMS over the steps is the power
#: RMS at the physics rate.
RECORDED = (
    "tire_deflection", "passive_tire_deflection", "chassis_accel", "passive_chassis_accel",
    "road_height", "alpha", "alpha_command", "power",
)
#: The signals squared into the streaming sums ``ST_RH .. ST_PW``, in order.
STREAMED = (
    "road_holding_signal", "passive_road_holding_signal", "comfort_signal", "passive_comfort_signal",
    "tire_deflection", "passive_tire_deflection", "chassis_accel", "passive_chassis_accel", "road_height", "power",
)
#: Scratch row of each signal during a step (outputs, then the command and the actuator power).
SCRATCH_ROW = {**{n: WY + i for i, n in enumerate(STREAM_OUTPUT_NAMES)}, "alpha_command": W_CMD, "power": W_PW}
REC_ROWS = tuple(SCRATCH_ROW[n] for n in RECORDED)
ST_ROWS = tuple(SCRATCH_ROW[n] for n in STREAMED)


# ---------------------------------------------------------------- packing
def _mask(supports, n_rows: int) -> np.ndarray:
    m = np.zeros((n_rows, NS), dtype=bool)
    for r, ranges in enumerate(supports[:n_rows]):
        for a, b in ranges:
            m[r, a:b] = True
    return m


def _row_mask(rows, n: int) -> np.ndarray:
    m = np.zeros(n, dtype=bool)
    m[[r for r in rows if r < n]] = True
    return m


def check_structure(m) -> None:
    """Raise if model ``m`` has a non-zero outside the kernel's fixed block structure."""
    S, P = m.Ad.shape[0], m.C_out.shape[0]
    problems = []
    if S not in (21, NS) or P not in (17, NP):
        problems.append(f"sizes S={S}, P={P}")
    else:
        if np.any(m.Ad[~_mask(AD_SUPPORT, S)[:, :S]] != 0):
            problems.append("transition matrix")
        if np.any(m.C_out[~_mask(C_SUPPORT, P)[:, :S]] != 0):
            problems.append("output matrix")
        if np.any(m.Bu[~_row_mask(BU_ROWS, S)] != 0):
            problems.append("command response")
        if np.any(m.G_res[:, ~_row_mask(GRES_ROWS, S)] != 0):
            problems.append("residual response")
        if np.any(m.noise_factor[~_row_mask(L_ROWS, S)] != 0):
            problems.append("noise factor")
        if np.any(m.G_slope[:, ~_row_mask(GS_ROWS, S)] != 0):
            problems.append("slope response")
        if np.any(m.D_u[~_row_mask(DU_ROWS, P)] != 0):
            problems.append("output feed-through")
        if m.noise_factor.shape[1] > RMAX:
            problems.append(f"noise rank {m.noise_factor.shape[1]} > {RMAX}")
    if problems:
        raise ValueError("model does not fit the kernel's block structure: " + ", ".join(problems)
                         + " (update aero_env.kernels' supports)")


class Layout:
    """Sizes and offsets shared by every packed model of one batch."""

    def __init__(self, S: int, M: int, R: int, P: int, D: int, n_lift: int, C: int = 1) -> None:
        self.S, self.M, self.R, self.P, self.D, self.n_lift, self.C = S, M, R, P, D, n_lift, C
        self.aux = AuxRows(C)
        self.o_gres = O_VAR
        self.o_gs = self.o_gres + M * NS
        self.o_e = self.o_gs + M * NS
        self.o_pw = self.o_e + M * 5  # E_power: sub-step j's rate map at o_pw + 10 j, accel at + 5
        self.o_l = self.o_pw + M * 10
        self.o_lift = self.o_l + NS * max(R, 1)
        self.K = self.o_lift + n_lift


def make_layout(models, D: int, R: int, n_lift: int) -> Layout:
    """The layout of ``models`` (DiscreteModels of one batch) with ``D`` observation entries,
    noise rank ``R`` and ``n_lift`` packed lift-curve parameters (``airfoil.lift_params``)."""
    m0 = models[0]
    return Layout(m0.Ad.shape[0], m0.G_res.shape[0], R, m0.C_out.shape[0], D, n_lift, len(m0.chain_states))


def pack_model(lay: Layout, m, scales: np.ndarray, k: dict, lift: np.ndarray) -> np.ndarray:
    """One packed row of model ``m`` (a DiscreteModel, 21 or 29 states) for layout ``lay``:
    the matrices, the observation ``scales``, the constants ``k`` (keys :data:`CONSTANTS`) and
    the packed lift curve ``lift``."""
    check_structure(m)
    S, P, M, R = lay.S, lay.P, lay.M, lay.R
    row = np.zeros(lay.K)
    ad = np.zeros((NS, NS))
    ad[:S, :S] = m.Ad
    row[O_AD:O_AD + NS * NS] = ad.reshape(-1)
    row[O_BU:O_BU + S] = m.Bu
    c = np.zeros((NP, NS))
    c[:P, :S] = m.C_out
    row[O_C:O_C + NP * NS] = c.reshape(-1)
    row[O_DU:O_DU + P] = m.D_u
    row[O_SC:O_SC + lay.D] = scales
    ks = np.array([k[name] for name in CONSTANTS], dtype=float)
    row[O_K:O_K + N_K] = ks
    row[O_ISC:O_ISC + lay.D] = 1.0 / np.asarray(scales, dtype=float)
    g = np.zeros((M, NS))
    g[:, :S] = m.G_res
    row[lay.o_gres:lay.o_gres + M * NS] = g.reshape(-1)
    g = np.zeros((M, NS))
    g[:, :S] = m.G_slope
    row[lay.o_gs:lay.o_gs + M * NS] = g.reshape(-1)
    row[lay.o_e:lay.o_e + M * 5] = m.E_mid.reshape(-1)
    row[lay.o_pw:lay.o_pw + M * 10] = m.E_power.reshape(-1)
    L = np.zeros((max(R, 1), NS))  # noise direction q, state r at q * NS + r
    r = min(R, m.noise_factor.shape[1])
    L[:r, :S] = m.noise_factor[:, :r].T
    row[lay.o_l:lay.o_l + NS * max(R, 1)] = L.reshape(-1)
    row[lay.o_lift:lay.o_lift + lay.n_lift] = lift
    return row


def make_meta(lay: Layout, *, obs_full: bool, lift_kind: int, reward_variance: bool, comfort: bool,
              effort: bool, sensor_noise: bool, record: int, T: int, profile: bool,
              store_outputs: bool = True, n_cars: int = 1) -> np.ndarray:
    """Sizes and switches.  ``store_outputs=False`` leaves the outputs, the command and the
    road term (when it is the whole reward) out of ``F``: less memory traffic per step (the
    vector env does not need them; ``QuarterCarBatch.outputs`` then recomputes them)."""
    meta = np.zeros(M_HEADER, dtype=np.int64)
    meta[[M_S, M_M, M_R, M_P, M_D]] = lay.S, lay.M, lay.R, lay.P, lay.D
    meta[M_OBS_FULL] = obs_full
    meta[M_LIFT] = lift_kind
    meta[M_REWARD_VAR] = reward_variance
    meta[M_COMFORT] = comfort
    meta[M_EFFORT] = effort
    meta[M_SENSOR_NOISE] = sensor_noise
    meta[M_RECORD] = record
    meta[M_T] = T
    meta[M_PROFILE] = profile
    meta[M_YBASE] = lay.S
    meta[M_ABASE] = f_aux_base(lay.S, lay.P, store_outputs)
    meta[M_STBASE] = meta[M_ABASE] + AuxRows(lay.C).size
    meta[M_N] = n_cars
    meta[[M_O_GRES, M_O_GS, M_O_E, M_O_L]] = lay.o_gres, lay.o_gs, lay.o_e, lay.o_l
    meta[M_K] = lay.K
    meta[M_O_LIFT] = lay.o_lift
    meta[M_O_PW] = lay.o_pw
    meta[M_NLIFT] = lay.n_lift
    meta[M_STORE_Y] = store_outputs
    return meta


def f_aux_base(S: int, P: int, store_outputs: bool) -> int:
    """First per-car row of ``F`` after the state (and the outputs, if stored)."""
    return S + (P if store_outputs else 0)


def n_rows_F(S: int, P: int, store_outputs: bool = True, streaming: bool = True, n_extra: int = 0,
             corners: int = 1) -> int:
    """Rows of ``F``: state, outputs (if stored), per-car rows, streaming sums (``N_STREAM`` per corner,
    then the sums of a model's ``n_extra`` body and extra task signals)."""
    return f_aux_base(S, P, store_outputs) + AuxRows(corners).size + (N_STREAM * corners + n_extra if streaming else 0)


def padded_columns(n: int) -> int:
    """Row length of the per-car arrays for n cars: a multiple of 8 whose byte stride is not a
    multiple of 1 KiB (rows at power-of-two strides share cache sets and evict each other)."""
    m = n + (-n) % 8
    if m >= 64 and (m * 8) % 1024 == 0:
        m += 8
    return m

