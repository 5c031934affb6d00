"""The whole control step of N cars in one call: a numba kernel and a pure-numpy fallback.

Both backends implement one contract on preallocated arrays (built by
:class:`aero_env.core.QuarterCarBatch`):

``mtab`` (n_models, K) float64
    One packed row per distinct discrete model (:func:`pack_model`): the transition matrix
    (dense, stride ``NS``), held-input response, outputs, observation scales and scalar
    constants at fixed offsets (``O_*``), then the residual-lift and slope responses, the
    midpoint map of alpha_eff and the noise factor (offsets in ``meta``).
``meta`` (k,) int64
    Sizes and switches (``M_*``).
``F`` (NF, Npad) float64, structure of arrays (one column per car; rows padded so that their
    stride is not a power of two, :func:`padded_columns`)
    rows ``[0, S)`` the state (S = 21, or 29 with the streaming-metric filters), ``[S, S + P)``
    the outputs of the last step (``dynamics.STREAM_OUTPUT_NAMES`` order; only when
    ``meta[M_STORE_Y]``), then the per-car rows ``A_*`` (action in, command, road sigma, reward
    normalisers, reward and its terms) and the streaming-metric sums ``ST_*``.
``I`` (4, Npad) int64
    step counter, road-noise key, sensor-noise key (uint64 bit patterns), model row.
``obs`` (N, D) float32 (fresh for each step), ``rec`` (8, T, N) float64 (Welch records,
time-major so that a step writes one contiguous row per signal), ``slopes`` (N, T, M)
(profile roads).

One step: clip the action, draw the road noise (counter-based normals: the same function of
key and counter as :func:`aero_env.dynamics.counter_normals`), advance the state over the
structural non-zeros of the transition matrix (the block pattern of
:func:`aero_env.dynamics.build_discrete_model`, fixed at compile time and checked against
every packed model), add the lift residual evaluated at the sub-step midpoints and the noise,
form the outputs, the observation, the reward, the records and the streaming sums, and count
the step.

The numba kernel works on chunks of ``CHUNK`` cars with a scratch array of fixed layout;
every inner loop runs over the chunk's cars with a body of fixed structure, which LLVM turns
into SIMD code (hence the branch-free, vectorisable ``log``, ``sin`` and ``cos`` below:
fdlibm's polynomials, within an ulp or two of libm / numpy, and reciprocals instead of
divisions by constants).  All array arguments are declared ``noalias`` (they never overlap;
helpers get disjoint row views of the scratch), without which LLVM would not vectorise, and the
kernels ask for 512-bit vectors (:data:`VECTOR_BITS`; AVX-512 where the CPU has it).  The
arrays are cache-line aligned (``core.aligned_zeros``: no vector load straddles two lines).
For the default configuration (5 sub-steps, noise rank 4) the transition, the held command,
the residual lift and the noise are one vector loop per state row (:func:`_fused_update`: a
row's coefficients stay in registers).  Multiply-adds are fused (numba's
``fastmath={"contract"}`` only: no reassociation), and every car goes through the same
sequence of operations whatever N and its place in the batch, vector lane or scalar
remainder: a batch of N cars reproduces N single environments bit for bit.
``step_parallel`` spreads blocks of chunks over numba's threads (:func:`select_threads`; same
results).  Cars whose models differ (speed / area randomisation, per-car conditions) are
processed in runs of equal model.

The numpy backend does the same with dense matrix products (the pre-kernel implementation);
the two agree to round-off (``tests/test_speed.py``).

Backend selection (explicit): :func:`select_backend` takes ``"numba"``, ``"numpy"`` or
``"auto"`` (default: the environment variable ``AERO_ENV_BACKEND``, else ``"auto"``, which is
numba when it imports and numpy otherwise; ``AERO_ENV_NO_NUMBA=1`` hides numba).
``QuarterCarBatch(..., backend=...)`` and the environments' ``backend=`` keyword override it
per instance.

Compilation: the first step on a machine compiles the kernels (about 40 s; ``cache=True``
stores them in ``aero_env/__pycache__``, or numba's cache directory), later processes load
them in about 1 s.  ``python -m aero_env.kernels`` compiles them ahead of time.
"""

from __future__ import annotations

import math
import os

import numpy as np

try:  # numba is the optional "speed" extra
    if os.environ.get("AERO_ENV_NO_NUMBA"):
        raise ImportError("AERO_ENV_NO_NUMBA is set")
    import numba
    from llvmlite import ir as _llir
    from numba import njit, prange, types as _nbtypes
    from numba.extending import intrinsic

    HAVE_NUMBA = True
except ImportError:
    numba = None
    HAVE_NUMBA = False

BACKENDS = ("auto", "numba", "numpy")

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
(K_KV, K_CLA, K_AS, K_AMAX, K_3AS2, K_MU, K_INERTIA, K_HK, K_CD0, K_CDDEN, K_STATIC, K_NSTD,
 K_WC, K_WE, K_SAT, K_INV3AS2, K_INVMU, K_INVCDDEN) = range(18)
N_K = 18
O_ISC = O_K + N_K  # 1 / observation scales (DMAX)
O_VAR = O_ISC + DMAX

# meta
(M_S, M_M, M_R, M_P, M_D, M_OBS_FULL, M_CUBIC, M_REWARD_VAR, M_COMFORT, M_EFFORT, M_SENSOR_NOISE,
 M_RECORD, M_T, M_PROFILE, M_YBASE, M_ABASE, M_STBASE, M_O_GRES, M_O_GS, M_O_E, M_O_L, M_K,
 M_STORE_Y, M_N, M_HEADER) = range(25)

RECORD_NONE, RECORD_WELCH, RECORD_STREAMING = 0, 1, 2

# per-car rows of F after the outputs (offsets from meta[M_ABASE])
A_ACT, A_PREV, A_CMD, A_SIGMA, A_RHN, A_CN, A_VN, A_REW, A_TROAD, A_TCOMF, A_TEFF = range(11)
N_AUX = 11
# streaming sums (offsets from meta[M_STBASE])
(ST_RH, ST_RHP, ST_C, ST_CP, ST_TD, ST_PTD, ST_CA, ST_PCA, ST_ZR, ST_PW, ST_SAT, ST_LIFT,
 ST_PLIFT) = range(13)
N_STREAM = 13
# rows of I
I_T, I_NKEY, I_SKEY, I_MODEL = range(4)

# outputs (dynamics.STREAM_OUTPUT_NAMES order)
(Y_TD, Y_PTD, Y_SD, Y_SV, Y_CA, Y_PCA, Y_WAL, Y_ZR, Y_ALPHA, Y_ARATE, Y_AEFF, Y_AACC, Y_RH, Y_CS,
 Y_WV, Y_CV, Y_PSD, Y_PRH, Y_PCS) = range(19)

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

_GOLDEN_I = 0x9E3779B97F4A7C15
_M1_I = 0xBF58476D1CE4E5B9
_M2_I = 0x94D049BB133111EB
_TWO_M53 = 1.0 / 9007199254740992.0
_TWO_PI = 2.0 * math.pi
# fdlibm e_log.c, k_sin.c, k_cos.c, e_rem_pio2.c
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11
_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00
_PIO2_1T = 6.07710050650619224932e-11


def select_backend(requested: str | None = None) -> str:
    """The backend to use: ``"numba"`` or ``"numpy"``.

    Parameters
    ----------
    requested : {"auto", "numba", "numpy"} or None
        None reads ``AERO_ENV_BACKEND`` (default ``"auto"``).  ``"auto"`` is numba when it
        imports (``AERO_ENV_NO_NUMBA=1`` hides it), else numpy; ``"numba"`` without numba
        raises ``ImportError``.
    """
    if requested is None:
        requested = os.environ.get("AERO_ENV_BACKEND", "auto") or "auto"
    if requested not in BACKENDS:
        raise ValueError(f"backend must be one of {list(BACKENDS)}, got {requested!r}")
    if requested == "auto":
        return "numba" if HAVE_NUMBA else "numpy"
    if requested == "numba" and not HAVE_NUMBA:
        raise ImportError("backend='numba' needs numba (pip install 'aero-env[speed]')")
    return requested


#: Below this many cars ``threads="auto"`` always runs the serial kernel.
PARALLEL_MIN_CARS = 1024


def select_threads(requested: int | str | None = None) -> int | str:
    """Threads of the numba kernel: ``requested``, else ``AERO_ENV_THREADS``, else ``"auto"``.

    An int k: k threads (0 = all of numba's); ``"auto"``: the serial kernel below
    ``PARALLEL_MIN_CARS`` cars, and above it whichever of the serial and the all-threads kernel
    is faster right now (:class:`AdaptiveStep`: on a shared machine, a parallel region whose
    second thread waits for a busy core costs more than it saves).  Results are the same bit
    for bit whatever the choice.
    """
    if requested is None:
        env = os.environ.get("AERO_ENV_THREADS", "").strip()
        requested = env if env else "auto"
    if requested == "auto":
        return "auto" if HAVE_NUMBA else 1
    try:
        k = int(requested)
    except (TypeError, ValueError):
        raise ValueError(f"threads must be 'auto' or an int >= 0, got {requested!r}") from None
    if k < 0:
        raise ValueError(f"threads must be 'auto' or an int >= 0, got {requested!r}")
    if not HAVE_NUMBA:
        return 1
    return numba.config.NUMBA_NUM_THREADS if k == 0 else min(k, numba.config.NUMBA_NUM_THREADS)


def threaded(fn, threads: int):
    """``fn`` run with numba's thread count set to ``threads`` (restored afterwards)."""

    def call(*args):
        prev = numba.get_num_threads()
        if prev != threads:
            numba.set_num_threads(threads)
            try:
                return fn(*args)
            finally:
                numba.set_num_threads(prev)
        return fn(*args)

    return call


class AdaptiveStep:
    """Run the step with the serial or the parallel kernel, whichever was faster lately.

    The other kernel is probed after ``probe`` calls: it runs ``PROBE_CALLS`` consecutive
    steps and its cost is the fastest of them but the first (a parallel region after a serial
    stretch first has to wake its sleeping threads, which would bias every probe against it).
    Each time it loses, the interval doubles (up to ``max_probe``), so that a parallel region
    that waits for a core busy with another process is rarely paid for.  The running kernel's
    cost is an exponential average of its wall time.  Both give the same result bit for bit.
    """

    PROBE_CALLS = 3

    def __init__(self, probe: int = 50, max_probe: int = 1600) -> None:
        import time

        self._clock = time.perf_counter
        self.min_probe = probe
        self.max_probe = max_probe
        self.interval = probe
        self.countdown = 1
        self.mode = 1  # 0 serial, 1 parallel
        self.cost = [math.inf, math.inf]
        self._probe_left = 0
        self._probe_best = math.inf

    def __call__(self, *args):
        mode = self.mode
        if self._probe_left == 0:
            self.countdown -= 1
            if self.countdown <= 0 or self.cost[1 - mode] == math.inf:
                self._probe_left = self.PROBE_CALLS
                self._probe_best = math.inf
        probing = self._probe_left > 0
        if probing:
            mode = 1 - mode
        t0 = self._clock()
        out = step_parallel(*args) if mode else step_serial(*args)
        dt = self._clock() - t0
        if not probing:
            c = self.cost[mode]
            self.cost[mode] = dt if c == math.inf else 0.8 * c + 0.2 * dt
            return out
        self._probe_left -= 1
        if self._probe_left < self.PROBE_CALLS - 1:  # the first call of a probe only warms up
            self._probe_best = min(self._probe_best, dt)
        if self._probe_left == 0:
            self.cost[mode] = self._probe_best
            if self._probe_best < self.cost[1 - mode]:
                self.mode = mode
                self.interval = self.min_probe
            else:
                self.interval = min(2 * self.interval, self.max_probe)
            self.countdown = self.interval
        return out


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

    def __init__(self, S: int, M: int, R: int, P: int, D: int) -> None:
        self.S, self.M, self.R, self.P, self.D = S, M, R, P, D
        self.o_gres = O_VAR
        self.o_gs = self.o_gres + M * NS
        self.o_e = self.o_gs + M * NS
        self.o_l = self.o_e + M * 5
        self.K = self.o_l + NS * max(R, 1)


def make_layout(models, D: int, R: int) -> Layout:
    m0 = models[0]
    return Layout(m0.Ad.shape[0], m0.G_res.shape[0], R, m0.C_out.shape[0], D)


def pack_model(lay: Layout, m, scales: np.ndarray, k: dict) -> np.ndarray:
    """One packed row of model ``m`` (a DiscreteModel, 21 or 29 states) for layout ``lay``."""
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
    ks = np.zeros(N_K)
    for name, idx in (("kv", K_KV), ("cla", K_CLA), ("a_s", K_AS), ("amax", K_AMAX), ("three_as2", K_3AS2),
                      ("m_u", K_MU), ("inertia", K_INERTIA), ("hk", K_HK), ("cd0", K_CD0),
                      ("cd_den", K_CDDEN), ("static", K_STATIC), ("noise_std", K_NSTD), ("wc", K_WC),
                      ("we", K_WE), ("sat", K_SAT)):
        ks[idx] = k[name]
    ks[K_INV3AS2] = 1.0 / ks[K_3AS2]
    ks[K_INVMU] = 1.0 / ks[K_MU]
    ks[K_INVCDDEN] = 1.0 / ks[K_CDDEN]
    row[O_K:O_K + N_K] = ks
    row[O_ISC:O_ISC + lay.D] = 1.0 / np.asarray(scales, dtype=float)
    g = np.zeros((M, NS))
    g[:, :S] = m.G_res
    row[lay.o_gres:lay.o_gres + M * NS] = g.reshape(-1)
    g = np.zeros((M, NS))
    g[:, :S] = m.G_slope
    row[lay.o_gs:lay.o_gs + M * NS] = g.reshape(-1)
    row[lay.o_e:lay.o_e + M * 5] = m.E_mid.reshape(-1)
    L = np.zeros((max(R, 1), NS))  # noise direction q, state r at q * NS + r
    r = min(R, m.noise_factor.shape[1])
    L[:r, :S] = m.noise_factor[:, :r].T
    row[lay.o_l:lay.o_l + NS * max(R, 1)] = L.reshape(-1)
    return row


def make_meta(lay: Layout, *, obs_full: bool, cubic: bool, reward_variance: bool, comfort: bool,
              effort: bool, sensor_noise: bool, record: int, T: int, profile: bool,
              store_outputs: bool = True, n_cars: int = 1) -> np.ndarray:
    """Sizes and switches.  ``store_outputs=False`` leaves the outputs, the command and the
    road term (when it is the whole reward) out of ``F``: less memory traffic per step (the
    vector env does not need them; ``QuarterCarBatch.outputs`` then recomputes them)."""
    meta = np.zeros(M_HEADER, dtype=np.int64)
    meta[[M_S, M_M, M_R, M_P, M_D]] = lay.S, lay.M, lay.R, lay.P, lay.D
    meta[M_OBS_FULL] = obs_full
    meta[M_CUBIC] = cubic
    meta[M_REWARD_VAR] = reward_variance
    meta[M_COMFORT] = comfort
    meta[M_EFFORT] = effort
    meta[M_SENSOR_NOISE] = sensor_noise
    meta[M_RECORD] = record
    meta[M_T] = T
    meta[M_PROFILE] = profile
    meta[M_YBASE] = lay.S
    meta[M_ABASE] = f_aux_base(lay.S, lay.P, store_outputs)
    meta[M_STBASE] = meta[M_ABASE] + N_AUX
    meta[M_N] = n_cars
    meta[[M_O_GRES, M_O_GS, M_O_E, M_O_L]] = lay.o_gres, lay.o_gs, lay.o_e, lay.o_l
    meta[M_K] = lay.K
    meta[M_STORE_Y] = store_outputs
    return meta


def f_aux_base(S: int, P: int, store_outputs: bool) -> int:
    """First per-car row of ``F`` after the state (and the outputs, if stored)."""
    return S + (P if store_outputs else 0)


def n_rows_F(S: int, P: int, store_outputs: bool = True, streaming: bool = True) -> int:
    return f_aux_base(S, P, store_outputs) + N_AUX + (N_STREAM if streaming else 0)


def padded_columns(n: int) -> int:
    """Row length of the per-car arrays for n cars: a multiple of 8 whose byte stride is not a
    multiple of 1 KiB (rows at power-of-two strides share cache sets and evict each other)."""
    m = n + (-n) % 8
    if m >= 64 and (m * 8) % 1024 == 0:
        m += 8
    return m


# ---------------------------------------------------------------- numba kernel
if HAVE_NUMBA:
    from numba.core.compiler import Compiler as _Compiler

    from numba.core.compiler_machinery import LoweringPass, register_pass
    from numba.core.typed_passes import NativeLowering as _NativeLowering

    #: Vector width the kernels ask LLVM for (``"prefer-vector-width"``): 512 lets the loops
    #: use AVX-512 where the CPU has it (LLVM's default there is 256; about 4 % faster on the
    #: development machine); a CPU without AVX-512 keeps 256.  Every lane does the same
    #: operations whatever the width, so results do not depend on it.
    VECTOR_BITS = 512

    @register_pass(mutates_CFG=False, analysis_only=True)
    class _VectorWidthLibrary(LoweringPass):
        """Create the function's code library so that every function it lowers carries
        ``"prefer-vector-width"`` (LLVM's own default on AVX-512 CPUs is 256)."""

        _name = "aero_env_vector_width_library"

        def __init__(self):
            LoweringPass.__init__(self)

        def run_pass(self, state):
            if state.library is None:
                lib = state.targetctx.codegen().create_library(state.func_id.func_qualname)
                lib.enable_object_caching()
                add = lib.add_ir_module
                attr = f'"prefer-vector-width"="{VECTOR_BITS}"'

                def add_ir_module(ir_module):
                    for fn in ir_module.functions:
                        if not fn.is_declaration:
                            set.add(fn.attributes, attr)  # (llvmlite's add() knows no string attributes)
                    return add(ir_module)

                lib.add_ir_module = add_ir_module
                state.library = lib
            return False

    class _NoAliasCompiler(_Compiler):
        """numba's pipeline with ``noalias`` on every array argument (C ``restrict``) and the
        kernels' vector width (:data:`VECTOR_BITS`).

        The kernel's arrays never overlap (``QuarterCarBatch`` allocates each separately), and
        without the promise LLVM cannot vectorise the car loops (too many runtime alias checks).
        """

        def define_pipelines(self):
            self.state.flags.noalias = True
            pms = super().define_pipelines()
            for pm in pms:
                names = [p for p, _ in pm.passes]
                if _NativeLowering in names:
                    pm.passes.insert(names.index(_NativeLowering), (_VectorWidthLibrary, "kernel vector width"))
                    pm.finalize()
            return pms

    def _kjit(fn):
        return njit(cache=True, error_model="numpy", fastmath={"contract"}, pipeline_class=_NoAliasCompiler)(fn)

    def _ijit(fn):
        return njit(forceinline=True, error_model="numpy", fastmath={"contract"})(fn)

    def _rjit(fn):
        """An inlined helper that stores into its array arguments: noalias as for ``_kjit``."""
        return njit(forceinline=True, error_model="numpy", fastmath={"contract"}, pipeline_class=_NoAliasCompiler)(fn)

    U = np.uint64
    _U11 = np.uint64(11)
    _U27 = np.uint64(27)
    _U30 = np.uint64(30)
    _U31 = np.uint64(31)
    _GOLDEN = np.uint64(_GOLDEN_I)
    _M1 = np.uint64(_M1_I)
    _M2 = np.uint64(_M2_I)
    _ONE = np.uint64(1)
    _REC_ROWS = (WY + Y_TD, WY + Y_PTD, WY + Y_CA, WY + Y_PCA, WY + Y_ZR, WY + Y_ALPHA, W_CMD, W_PW)
    # scratch row of the signal squared into each streaming sum ST_RH .. ST_PW
    _ST_ROWS = (WY + Y_RH, WY + Y_PRH, WY + Y_CS, WY + Y_PCS, WY + Y_TD, WY + Y_PTD, WY + Y_CA, WY + Y_PCA,
                WY + Y_ZR, W_PW)

    @intrinsic
    def _f2i(typingctx, x):
        sig = _nbtypes.int64(_nbtypes.float64)

        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], _llir.IntType(64))

        return sig, codegen

    @intrinsic
    def _i2f(typingctx, x):
        sig = _nbtypes.float64(_nbtypes.int64)

        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], _llir.DoubleType())

        return sig, codegen

    @_ijit
    def _uniform(z):
        z = (z ^ (z >> _U30)) * _M1
        z = (z ^ (z >> _U27)) * _M2
        z = z ^ (z >> _U31)
        return (np.float64(z >> _U11) + 0.5) * _TWO_M53

    @_ijit
    def _log(x):
        """Natural log of a positive normal double (fdlibm e_log.c, main path; < 1 ulp)."""
        hx = _f2i(x)
        k = (hx >> 52) - 1023
        mant = hx & 0x000FFFFFFFFFFFFF
        i = (mant + 0x00095F6400000000) & 0x0010000000000000
        f = _i2f(mant | (i ^ 0x3FF0000000000000)) - 1.0
        dk = np.float64(k + (i >> 52))
        s = f / (2.0 + f)
        z = s * s
        w = z * z
        t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
        t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
        r = t2 + t1
        hfsq = 0.5 * f * f
        return dk * _LN2_HI - ((hfsq - (s * (hfsq + r) + dk * _LN2_LO)) - f)

    @_ijit
    def _kernel_sincos(x):
        """sin and cos for |x| <= pi/4 (fdlibm k_sin.c, k_cos.c)."""
        z = x * x
        v = z * x
        sn = x + v * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
        rc = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
        ax = abs(x)
        qx = _i2f((_f2i(ax) - 0x0020000000000000) & -4294967296)
        qx = 0.0 if ax < 0.3 else (0.28125 if ax > 0.78125 else qx)
        cs = (1.0 - qx) - ((0.5 * z - qx) - z * rc)
        return sn, cs

    @_ijit
    def _quadrant(n, sn, cs):
        """(cos, sin) of x + n pi/2 from sin x, cos x."""
        odd = (n & 1) == 1
        a = sn if odd else cs
        b = cs if odd else sn
        c = a * (1.0 - 2.0 * np.float64(((n + 1) >> 1) & 1))
        s = b * (1.0 - 2.0 * np.float64((n >> 1) & 1))
        return c, s

    @_ijit
    def _cossin_2pi(u):
        """(cos 2 pi u, sin 2 pi u) for u in (0, 1); the reduction u - n/4 is exact."""
        q = math.floor(4.0 * u + 0.5)
        sn, cs = _kernel_sincos((u - 0.25 * q) * _TWO_PI)
        return _quadrant(np.int64(q), sn, cs)

    @_ijit
    def _cossin(x):
        """(cos x, sin x) with a two-part Cody-Waite reduction (accurate for |x| < 1e5)."""
        q = math.floor(x * _INV_PIO2 + 0.5)
        fq = np.float64(q)
        sn, cs = _kernel_sincos((x - fq * _PIO2_1) - fq * _PIO2_1T)
        return _quadrant(np.int64(q), sn, cs)

    @_ijit
    def _cl(a, cla, a_s, inv3as2, cubic):
        if not cubic:
            return cla * a
        c = a if a > -a_s else -a_s
        c = c if c < a_s else a_s
        return cla * c * (1.0 - c * c * inv3as2)

    @_ijit
    def _normals(W, ws, I, keyrow, lo, k0, k1, r, wrow, scale_row, scale):
        """Counter normals (``dynamics.counter_normals``) of cars k0..k1 into W[wrow:wrow + r]."""
        half = (r + 1) // 2
        for j in range(half):
            for k in range(k0, k1):
                b = U(lo + k)
                key = U(I[U(keyrow), b])
                base = U(2 * half) * U(I[I_T, b])
                u1 = _uniform(key + (base + U(j) + _ONE) * _GOLDEN)
                u2 = _uniform(key + (base + U(half + j) + _ONE) * _GOLDEN)
                rad = math.sqrt(-2.0 * _log(u1))
                c, s = _cossin_2pi(u2)
                sc = W[ws, U(scale_row * CHUNK + k)] if scale_row >= 0 else scale
                W[ws, U((wrow + j) * CHUNK + k)] = rad * c * sc
                W[ws, U((wrow + half + j) * CHUNK + k)] = rad * s * sc

    @_ijit
    def _dot(mtab, um, off, W, ws, wrow, c0, c1, k, s):
        for c in range(c0, c1):
            s += W[ws, U((wrow + c) * CHUNK + k)] * mtab[um, U(off + c)]
        return s

    @_ijit
    def _fdot(mtab, um, off, F, lo, c0, c1, k, s):
        for c in range(c0, c1):
            s += F[U(c), U(lo + k)] * mtab[um, U(off + c)]
        return s

    @_ijit
    def _gsum(mtab, um, og, r, r0, r1, r2, r3, r4, s):
        """s + sum_j res_j G_res[j, r] over the 5 sub-steps, in the order of the generic path."""
        s += r0 * mtab[um, U(og + r)]
        s += r1 * mtab[um, U(og + NS + r)]
        s += r2 * mtab[um, U(og + 2 * NS + r)]
        s += r3 * mtab[um, U(og + 3 * NS + r)]
        s += r4 * mtab[um, U(og + 4 * NS + r)]
        return s

    @_ijit
    def _lsum(mtab, um, ol, r, z0, z1, z2, z3, s):
        """s + sum_q z_q L[q, r] over 4 noise directions, in the order of the generic path."""
        s += z0 * mtab[um, U(ol + r)]
        s += z1 * mtab[um, U(ol + NS + r)]
        s += z2 * mtab[um, U(ol + 2 * NS + r)]
        s += z3 * mtab[um, U(ol + 3 * NS + r)]
        return s

    @_ijit
    def _res(e0, e1, e2, e3, e4, x5, x6, x7, x8, cmd, kv, cla, a_s, inv3as2):
        am = e0 * x5 + e1 * x6 + e2 * x7 + e3 * x8 + e4 * cmd
        return kv * (_cl(am, cla, a_s, inv3as2, True) - cla * am)

    # The fused update reads the command, the road normals and the residuals from, and writes
    # the new state to, separate views of the scratch (each its own noalias argument, so LLVM
    # vectorises every loop without runtime overlap checks).  Row r of a view: r * CHUNK + k.
    @_ijit
    def _gsum_v(mtab, um, og, r, Wr, k):
        """_gsum of the sub-step residuals in ``Wr``."""
        return _gsum(mtab, um, og, r, Wr[U(k)], Wr[U(CHUNK + k)], Wr[U(2 * CHUNK + k)], Wr[U(3 * CHUNK + k)],
                     Wr[U(4 * CHUNK + k)], 0.0)

    @_ijit
    def _lsum_v(mtab, um, ol, r, Wz, k):
        """_lsum of the road normals in ``Wz``."""
        return _lsum(mtab, um, ol, r, Wz[U(k)], Wz[U(CHUNK + k)], Wz[U(2 * CHUNK + k)], Wz[U(3 * CHUNK + k)], 0.0)

    # one state row each (r literal at the call site: after inlining all offsets are constants)
    @_rjit
    def _row_a(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, r, split, end):
        """A row with airfoil, residual-lift and noise terms: the car and road (0-3, columns
        0-9 summed as 0-``split`` + ``split``-``end``) and its road-holding filter (9-12)."""
        for k in range(k0, k1):
            t = (_fdot(mtab, um, O_AD + r * NS, F, lo, 0, split, k, 0.0)
                 + _fdot(mtab, um, O_AD + r * NS, F, lo, split, end, k, 0.0))
            g = _gsum_v(mtab, um, og, r, Wr, k)
            q = _lsum_v(mtab, um, ol, r, Wz, k)
            Wo[U(r * CHUNK + k)] = ((t + Wc[U(k)] * mtab[um, U(O_BU + r)]) + g) + q

    @_rjit
    def _row_s(mtab, um, F, Wc, Wo, lo, k0, k1, r):
        """Servo and lift-lag rows 5-8."""
        for k in range(k0, k1):
            t = _fdot(mtab, um, O_AD + r * NS, F, lo, 5, 9, k, 0.0)
            Wo[U(r * CHUNK + k)] = t + Wc[U(k)] * mtab[um, U(O_BU + r)]

    @_rjit
    def _row_c(mtab, um, og, ol, F, Wc, Wz, Wr, Wo, lo, k0, k1, r):
        """Comfort weight filter rows 13-16."""
        for k in range(k0, k1):
            t = _fdot(mtab, um, O_AD + r * NS, F, lo, 0, 6, k, 0.0)
            t = t + _fdot(mtab, um, O_AD + r * NS, F, lo, 13, 17, k, _fdot(mtab, um, O_AD + r * NS, F, lo, 6, 9, k, 0.0))
            g = _gsum_v(mtab, um, og, r, Wr, k)
            q = _lsum_v(mtab, um, ol, r, Wz, k)
            Wo[U(r * CHUNK + k)] = ((t + Wc[U(k)] * mtab[um, U(O_BU + r)]) + g) + q

    @_rjit
    def _row_p(mtab, um, ol, F, Wz, Wo, lo, k0, k1, r):
        """Passive-twin rows 17-20."""
        for k in range(k0, k1):
            t = _fdot(mtab, um, O_AD + r * NS, F, lo, 4, 5, k, 0.0)
            t = _fdot(mtab, um, O_AD + r * NS, F, lo, 17, 21, k, t)
            Wo[U(r * CHUNK + k)] = t + _lsum_v(mtab, um, ol, r, Wz, k)

    @_rjit
    def _row_fr(mtab, um, ol, F, Wz, Wo, lo, k0, k1, r):
        """Twin road-holding filter rows 21-24: the car's rows 9-12 (``_row_a``) with the twin's
        columns and without the airfoil terms, in the same order (a passive policy: same bits)."""
        for k in range(k0, k1):
            t = _fdot(mtab, um, O_AD + r * NS, F, lo, 4, 5, k, _fdot(mtab, um, O_AD + r * NS, F, lo, 17, 21, k, 0.0))
            t = t + _fdot(mtab, um, O_AD + r * NS, F, lo, 21, 25, k, 0.0)
            Wo[U(r * CHUNK + k)] = t + _lsum_v(mtab, um, ol, r, Wz, k)

    @_rjit
    def _row_fc(mtab, um, ol, F, Wz, Wo, lo, k0, k1, r):
        """Twin comfort filter rows 25-28: the car's rows 13-16 (``_row_c``), as ``_row_fr``."""
        for k in range(k0, k1):
            t = _fdot(mtab, um, O_AD + r * NS, F, lo, 4, 5, k, _fdot(mtab, um, O_AD + r * NS, F, lo, 17, 21, k, 0.0))
            t = t + _fdot(mtab, um, O_AD + r * NS, F, lo, 25, 29, k, 0.0)
            Wo[U(r * CHUNK + k)] = t + _lsum_v(mtab, um, ol, r, Wz, k)

    @_ijit
    def _dv(mtab, um, off, Wn, c0, c1, k, s):
        """s + sum_c Wn[c] C[c] over columns c0..c1 of an output row (as ``_dot``)."""
        for c in range(c0, c1):
            s += Wn[U(c * CHUNK + k)] * mtab[um, U(off + c)]
        return s

    @_kjit
    def _outputs_v(mtab, um, Wn, Wy, Wc, k0, k1, ext):
        """Outputs (``STREAM_OUTPUT_NAMES`` rows of ``Wy``) of the new state ``Wn`` and command
        ``Wc`` over the block structure (``C_SUPPORT``); one loop per group of outputs, so that
        each group's coefficients stay in registers."""
        for k in range(k0, k1):
            Wy[U(Y_TD * CHUNK + k)] = _dv(mtab, um, O_C + Y_TD * NS, Wn, 4, 5, k, _dv(mtab, um, O_C + Y_TD * NS, Wn, 2, 3, k, 0.0))
            Wy[U(Y_PTD * CHUNK + k)] = _dv(mtab, um, O_C + Y_PTD * NS, Wn, 19, 20, k, _dv(mtab, um, O_C + Y_PTD * NS, Wn, 4, 5, k, 0.0))
            Wy[U(Y_SD * CHUNK + k)] = _dv(mtab, um, O_C + Y_SD * NS, Wn, 2, 3, k, _dv(mtab, um, O_C + Y_SD * NS, Wn, 0, 1, k, 0.0))
            Wy[U(Y_SV * CHUNK + k)] = _dv(mtab, um, O_C + Y_SV * NS, Wn, 3, 4, k, _dv(mtab, um, O_C + Y_SV * NS, Wn, 1, 2, k, 0.0))
            Wy[U(Y_ZR * CHUNK + k)] = _dv(mtab, um, O_C + Y_ZR * NS, Wn, 4, 5, k, 0.0)
            Wy[U(Y_WV * CHUNK + k)] = _dv(mtab, um, O_C + Y_WV * NS, Wn, 3, 4, k, 0.0)
            Wy[U(Y_CV * CHUNK + k)] = _dv(mtab, um, O_C + Y_CV * NS, Wn, 1, 2, k, 0.0)
            Wy[U(Y_PSD * CHUNK + k)] = _dv(mtab, um, O_C + Y_PSD * NS, Wn, 19, 20, k, _dv(mtab, um, O_C + Y_PSD * NS, Wn, 17, 18, k, 0.0))
        for k in range(k0, k1):
            Wy[U(Y_CA * CHUNK + k)] = _dv(mtab, um, O_C + Y_CA * NS, Wn, 0, 4, k, 0.0)
            Wy[U(Y_PCA * CHUNK + k)] = _dv(mtab, um, O_C + Y_PCA * NS, Wn, 17, 21, k, 0.0)
            Wy[U(Y_WAL * CHUNK + k)] = _dv(mtab, um, O_C + Y_WAL * NS, Wn, 0, 9, k, 0.0)
        for k in range(k0, k1):
            Wy[U(Y_ALPHA * CHUNK + k)] = _dv(mtab, um, O_C + Y_ALPHA * NS, Wn, 5, 9, k, 0.0)
            Wy[U(Y_ARATE * CHUNK + k)] = _dv(mtab, um, O_C + Y_ARATE * NS, Wn, 5, 9, k, 0.0)
            Wy[U(Y_AEFF * CHUNK + k)] = _dv(mtab, um, O_C + Y_AEFF * NS, Wn, 5, 9, k, 0.0)
            Wy[U(Y_AACC * CHUNK + k)] = _dv(mtab, um, O_C + Y_AACC * NS, Wn, 5, 9, k, 0.0) + Wc[U(k)] * mtab[um, U(O_DU + Y_AACC)]
            Wy[U(Y_RH * CHUNK + k)] = _dv(mtab, um, O_C + Y_RH * NS, Wn, 9, 13, k, 0.0)
            Wy[U(Y_CS * CHUNK + k)] = _dv(mtab, um, O_C + Y_CS * NS, Wn, 13, 17, k, 0.0)
        if ext:
            for k in range(k0, k1):
                Wy[U(Y_PRH * CHUNK + k)] = _dv(mtab, um, O_C + Y_PRH * NS, Wn, 21, 25, k, 0.0)
                Wy[U(Y_PCS * CHUNK + k)] = _dv(mtab, um, O_C + Y_PCS * NS, Wn, 25, 29, k, 0.0)

    @_kjit
    def _sensors_v(mtab, um, Wy, Wact, Wo, k0, k1, kv, cla, a_s, three_as2, cubic):
        """The "sensors" observation (8 rows of ``Wo``) from the outputs ``Wy`` and the action."""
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
            ae = Wy[U(Y_AEFF * CHUNK + k)]
            res = kv * (_cl(ae, cla, a_s, three_as2, cubic) - cla * ae)
            Wo[U(k)] = Wy[U(Y_TD * CHUNK + k)] * s0
            Wo[U(CHUNK + k)] = Wy[U(Y_SD * CHUNK + k)] * s1
            Wo[U(2 * CHUNK + k)] = Wy[U(Y_SV * CHUNK + k)] * s2
            Wo[U(3 * CHUNK + k)] = Wy[U(Y_CA * CHUNK + k)] * s3
            Wo[U(4 * CHUNK + k)] = (Wy[U(Y_WAL * CHUNK + k)] + res * m_u) * s4
            Wo[U(5 * CHUNK + k)] = Wy[U(Y_ALPHA * CHUNK + k)] * s5
            Wo[U(6 * CHUNK + k)] = Wy[U(Y_ARATE * CHUNK + k)] * s6
            Wo[U(7 * CHUNK + k)] = Wact[U(k)] * s7

    @_kjit
    def _road_reward_v(Wsig, Wnorm, Wroad, Wrew, k0, k1):
        """Road-holding term -y^2 / normaliser, also the reward (comfort / effort terms add on)."""
        for k in range(k0, k1):
            y = Wsig[U(k)]
            road = -(y * y) / Wnorm[U(k)]
            Wroad[U(k)] = road
            Wrew[U(k)] = road

    @_kjit
    def _power_v(Wy, Wpw, k0, k1, inertia, hk, cd0, cd_den, cla, a_s, three_as2, cubic):
        """Actuator mechanical power (I alpha_ddot - M_aero) alpha_dot [W]."""
        for k in range(k0, k1):
            ae = Wy[U(Y_AEFF * CHUNK + k)]
            cl = _cl(ae, cla, a_s, three_as2, cubic)
            cd = cd0 + cl * cl * cd_den
            cs, sn = _cossin(ae)
            cn = cl * cs + cd * sn
            Wpw[U(k)] = (inertia * Wy[U(Y_AACC * CHUNK + k)] - hk * cn) * Wy[U(Y_ARATE * CHUNK + k)]

    @_kjit
    def _fused_update(mtab, um, meta, F, Wc, Wz, Wr, Wo, lo, k0, k1, kv, cla, a_s, inv3as2):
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
        for k in range(k0, k1):
            cmd = Wc[U(k)]
            x5 = F[U(5), U(lo + k)]
            x6 = F[U(6), U(lo + k)]
            x7 = F[U(7), U(lo + k)]
            x8 = F[U(8), U(lo + k)]
            Wr[U(k)] = _res(mtab[um, U(oe)], mtab[um, U(oe + 1)], mtab[um, U(oe + 2)], mtab[um, U(oe + 3)],
                            mtab[um, U(oe + 4)], x5, x6, x7, x8, cmd, kv, cla, a_s, inv3as2)
            Wr[U(CHUNK + k)] = _res(mtab[um, U(oe + 5)], mtab[um, U(oe + 6)], mtab[um, U(oe + 7)],
                                    mtab[um, U(oe + 8)], mtab[um, U(oe + 9)], x5, x6, x7, x8, cmd,
                                    kv, cla, a_s, inv3as2)
            Wr[U(2 * CHUNK + k)] = _res(mtab[um, U(oe + 10)], mtab[um, U(oe + 11)], mtab[um, U(oe + 12)],
                                        mtab[um, U(oe + 13)], mtab[um, U(oe + 14)], x5, x6, x7, x8, cmd,
                                        kv, cla, a_s, inv3as2)
            Wr[U(3 * CHUNK + k)] = _res(mtab[um, U(oe + 15)], mtab[um, U(oe + 16)], mtab[um, U(oe + 17)],
                                        mtab[um, U(oe + 18)], mtab[um, U(oe + 19)], x5, x6, x7, x8, cmd,
                                        kv, cla, a_s, inv3as2)
            Wr[U(4 * CHUNK + k)] = _res(mtab[um, U(oe + 20)], mtab[um, U(oe + 21)], mtab[um, U(oe + 22)],
                                        mtab[um, U(oe + 23)], mtab[um, U(oe + 24)], x5, x6, x7, x8, cmd,
                                        kv, cla, a_s, inv3as2)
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

    @_kjit
    def _run(mtab, m, meta, F, W, ws, I, slopes, lo, k0, k1):
        """One step of the chunk's cars k0..k1 (scratch columns), which share model row m."""
        S = meta[M_S]
        M = meta[M_M]
        R = meta[M_R]
        D = meta[M_D]
        T = meta[M_T]
        cubic = meta[M_CUBIC] != 0
        ext = S == NS
        um = U(m)
        wv = W[ws]  # this slot's scratch; its row views are the noalias arguments of the helpers
        kv = mtab[um, U(O_K + K_KV)]
        cla = mtab[um, U(O_K + K_CLA)]
        a_s = mtab[um, U(O_K + K_AS)]
        three_as2 = mtab[um, U(O_K + K_INV3AS2)]  # (the kernel multiplies by reciprocals)
        amax = mtab[um, U(O_K + K_AMAX)]
        # action -> command
        for k in range(k0, k1):
            a = W[ws, U(W_ACT * CHUNK + k)]
            a = a if a > -1.0 else -1.0
            a = a if a < 1.0 else 1.0
            W[ws, U(W_ACT * CHUNK + k)] = a
            W[ws, U(W_CMD * CHUNK + k)] = a * amax
        # road normals, times sigma
        if R > 0:
            _normals(W, ws, I, I_NKEY, lo, k0, k1, R, WZ, W_SIG, 1.0)
        fused = cubic and M == 5 and R == 4 and meta[M_PROFILE] == 0
        if fused:
            _fused_update(mtab, um, meta, F, wv[W_CMD * CHUNK:(W_CMD + 1) * CHUNK], wv[WZ * CHUNK:(WZ + 4) * CHUNK],
                          wv[WRES * CHUNK:(WRES + 5) * CHUNK], wv[WN * CHUNK:(WN + NS) * CHUNK], lo, k0, k1,
                          kv, cla, a_s, three_as2)
        # transition over the block structure, plus the held command
        for k in range(k0, k1 if not fused else k0):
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
        if ext and not fused:  # the twin's filters: as the car's rows 9-16, twin columns, no airfoil
            for k in range(k0, k1):
                for r in range(21, 25):
                    s = _fdot(mtab, um, O_AD + r * NS, F, lo, 17, 21, k, 0.0)
                    s = _fdot(mtab, um, O_AD + r * NS, F, lo, 4, 5, k, s)
                    W[ws, U((WN + r) * CHUNK + k)] = _fdot(mtab, um, O_AD + r * NS, F, lo, 21, 25, k, s)
                for r in range(25, 29):
                    s = _fdot(mtab, um, O_AD + r * NS, F, lo, 17, 21, k, 0.0)
                    s = _fdot(mtab, um, O_AD + r * NS, F, lo, 4, 5, k, s)
                    W[ws, U((WN + r) * CHUNK + k)] = _fdot(mtab, um, O_AD + r * NS, F, lo, 25, 29, k, s)
        # lift residual held over each sub-step, evaluated at its midpoint (start-of-step chain)
        if cubic and not fused:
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
                    res = kv * (_cl(am, cla, a_s, three_as2, True) - cla * am)
                    W[ws, U(W_PW * CHUNK + k)] = res
                    for r in range(0, 4):
                        W[ws, U((WN + r) * CHUNK + k)] += res * mtab[um, U(gj + r)]
                    for r in range(9, 17):
                        W[ws, U((WN + r) * CHUNK + k)] += res * mtab[um, U(gj + r)]
        # road noise
        ol = meta[M_O_L]
        for q in range(R if not fused else 0):
            # the current direction in a fixed row, so that LLVM sees constant row distances
            for k in range(k0, k1):
                W[ws, U(W_ZQ * CHUNK + k)] = W[ws, U((WZ + q) * CHUNK + k)]
            for k in range(k0, k1):
                z = W[ws, U(W_ZQ * CHUNK + k)]
                for r in range(0, 5):
                    W[ws, U((WN + r) * CHUNK + k)] += z * mtab[um, U(ol + q * NS + r)]
                for r in range(9, S):
                    W[ws, U((WN + r) * CHUNK + k)] += z * mtab[um, U(ol + q * NS + r)]
        # road slope (profile roads)
        if meta[M_PROFILE] != 0:
            ogs = meta[M_O_GS]
            for j in range(M):
                gj = ogs + j * NS
                for k in range(k0, k1):
                    b = lo + k
                    tb = I[I_T, U(b)]
                    sl = slopes[U(b), U(tb if tb < T - 1 else T - 1), U(j)]
                    for r in range(0, 5):
                        W[ws, U((WN + r) * CHUNK + k)] += sl * mtab[um, U(gj + r)]
                    for r in range(9, S):
                        W[ws, U((WN + r) * CHUNK + k)] += sl * mtab[um, U(gj + r)]
        # outputs of the new state (noalias scratch views: vector loops without overlap checks)
        _outputs_v(mtab, um, wv[WN * CHUNK:(WN + NS) * CHUNK], wv[WY * CHUNK:(WY + NP) * CHUNK],
                   wv[W_CMD * CHUNK:(W_CMD + 1) * CHUNK], k0, k1, ext)
        # observation
        sensor_noise = meta[M_SENSOR_NOISE] != 0
        if sensor_noise:
            _normals(W, ws, I, I_SKEY, lo, k0, k1, D, WSN, -1, mtab[um, U(O_K + K_NSTD)])
        if meta[M_OBS_FULL] != 0:
            for i in range(D - 1):
                sc = mtab[um, U(O_ISC + i)]
                for k in range(k0, k1):
                    W[ws, U((WO + i) * CHUNK + k)] = W[ws, U((WN + i) * CHUNK + k)] * sc
            sc = mtab[um, U(O_ISC + D - 1)]
            for k in range(k0, k1):
                W[ws, U((WO + D - 1) * CHUNK + k)] = W[ws, U(W_ACT * CHUNK + k)] * sc
        else:
            _sensors_v(mtab, um, wv[WY * CHUNK:(WY + NP) * CHUNK], wv[W_ACT * CHUNK:(W_ACT + 1) * CHUNK],
                       wv[WO * CHUNK:(WO + 8) * CHUNK], k0, k1, kv, cla, a_s, three_as2, cubic)
        if sensor_noise:
            for i in range(D):
                for k in range(k0, k1):
                    W[ws, U((WO + i) * CHUNK + k)] = W[ws, U((WO + i) * CHUNK + k)] + W[ws, U((WSN + i) * CHUNK + k)]
        # reward
        if meta[M_REWARD_VAR] != 0:
            _road_reward_v(wv[(WY + Y_TD) * CHUNK:(WY + Y_TD + 1) * CHUNK], wv[W_VN * CHUNK:(W_VN + 1) * CHUNK],
                           wv[W_TROAD * CHUNK:(W_TROAD + 1) * CHUNK], wv[W_REW * CHUNK:(W_REW + 1) * CHUNK], k0, k1)
        else:
            _road_reward_v(wv[(WY + Y_RH) * CHUNK:(WY + Y_RH + 1) * CHUNK], wv[W_RHN * CHUNK:(W_RHN + 1) * CHUNK],
                           wv[W_TROAD * CHUNK:(W_TROAD + 1) * CHUNK], wv[W_REW * CHUNK:(W_REW + 1) * CHUNK], k0, k1)
        if meta[M_COMFORT] != 0:
            wc = mtab[um, U(O_K + K_WC)]
            for k in range(k0, k1):
                y = W[ws, U((WY + Y_CS) * CHUNK + k)]
                c = -wc * (y * y) / W[ws, U(W_CN * CHUNK + k)]
                W[ws, U(W_TCOMF * CHUNK + k)] = c
                W[ws, U(W_REW * CHUNK + k)] = W[ws, U(W_REW * CHUNK + k)] + c
        if meta[M_EFFORT] != 0:
            we = mtab[um, U(O_K + K_WE)]
            for k in range(k0, k1):
                a = W[ws, U(W_ACT * CHUNK + k)]
                e = -we * (a * a)
                W[ws, U(W_TEFF * CHUNK + k)] = e
                W[ws, U(W_REW * CHUNK + k)] = W[ws, U(W_REW * CHUNK + k)] + e
        # actuator power (recorded signals only)
        if meta[M_RECORD] != RECORD_NONE:
            inertia = mtab[um, U(O_K + K_INERTIA)]
            hk = mtab[um, U(O_K + K_HK)]
            cd0 = mtab[um, U(O_K + K_CD0)]
            cd_den = mtab[um, U(O_K + K_INVCDDEN)]
            _power_v(wv[WY * CHUNK:(WY + NP) * CHUNK], wv[W_PW * CHUNK:(W_PW + 1) * CHUNK], k0, k1,
                     inertia, hk, cd0, cd_den, cla, a_s, three_as2, cubic)

    @_kjit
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

    @_kjit
    def _chunk(mtab, meta, F, I, rec, slopes, W, obs, ws, lo, hi):
        n = hi - lo
        S = meta[M_S]
        P = meta[M_P]
        D = meta[M_D]
        T = meta[M_T]
        ab = meta[M_ABASE]
        yb = meta[M_YBASE]
        sb = meta[M_STBASE]
        mode = meta[M_RECORD]
        # load (the state is read from F in place)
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
        # runs of equal model
        k0 = 0
        while k0 < n:
            m = I[I_MODEL, U(lo + k0)]
            k1 = k0 + 1
            while k1 < n and I[I_MODEL, U(lo + k1)] == m:
                k1 += 1
            _run(mtab, m, meta, F, W, ws, I, slopes, lo, k0, k1)
            k0 = k1
        # store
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
        if D == 8:  # the default observation: constant columns, which LLVM stores as a transpose
            wv = W[ws]
            _obs8(wv[WO * CHUNK:(WO + 8) * CHUNK], obs, lo, n)
        else:
            for k in range(n):
                for i in range(D):
                    obs[U(lo + k), U(i)] = np.float32(W[ws, U((WO + i) * CHUNK + k)])
        if mode == RECORD_WELCH:
            t0 = I[I_T, U(lo)]
            same = True
            for k in range(n):
                same = same and I[I_T, U(lo + k)] == t0
            if same:
                ti = U(min(t0, T - 1))
                for s in range(8):
                    row = _REC_ROWS[s]
                    for k in range(n):
                        rec[U(s), ti, U(lo + k)] = W[ws, U(row * CHUNK + k)]
            else:
                for k in range(n):
                    ti = U(min(I[I_T, U(lo + k)], T - 1))
                    for s in range(8):
                        rec[U(s), ti, U(lo + k)] = W[ws, U(_REC_ROWS[s] * CHUNK + k)]
        elif mode == RECORD_STREAMING:
            # one loop per sum: each touches a single row of F (vectorisable)
            for q in range(10):
                row = _ST_ROWS[q]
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
        for k in range(n):
            I[I_T, U(lo + k)] += 1

    @_kjit
    def _car0(meta, F, I):
        ab = meta[M_ABASE]
        yb = meta[M_YBASE]
        if meta[M_STORE_Y] == 0:
            return (F[ab + A_REW, 0], F[ab + A_REW, 0], 0.0, 0.0, 0.0, 0.0, I[I_T, 0])
        return (F[ab + A_REW, 0], F[ab + A_TROAD, 0], F[ab + A_TCOMF, 0], F[ab + A_TEFF, 0],
                F[yb + Y_TD, 0], F[ab + A_CMD, 0], I[I_T, 0])

    @_kjit
    def step_serial(mtab, meta, F, I, rec, slopes, W, obs):
        """One step of every car on the calling thread; returns car 0's
        (reward, road term, comfort term, effort term, tyre deflection, command, steps).

        ``W`` is the scratch, (slots, ``W_ROWS * CHUNK``) float64 (slot 0 is used)."""
        N = meta[M_N]
        for lo in range(0, N, CHUNK):
            _chunk(mtab, meta, F, I, rec, slopes, W, obs, U(0), lo, min(lo + CHUNK, N))
        return _car0(meta, F, I)

    @njit(cache=True, parallel=True, error_model="numpy")
    def step_parallel(mtab, meta, F, I, rec, slopes, W, obs):
        """As :func:`step_serial`, with one scratch slot per block of chunks; blocks are
        spread over numba's threads (W needs ``n_blocks(N)`` slots)."""
        N = meta[M_N]
        nch = (N + CHUNK - 1) // CHUNK
        nblk = (nch + PARALLEL_BLOCK_CHUNKS - 1) // PARALLEL_BLOCK_CHUNKS
        for bi in prange(nblk):
            for c in range(bi * PARALLEL_BLOCK_CHUNKS, min((bi + 1) * PARALLEL_BLOCK_CHUNKS, nch)):
                lo = c * CHUNK
                _chunk(mtab, meta, F, I, rec, slopes, W, obs, U(bi), lo, min(lo + CHUNK, N))
        return _car0(meta, F, I)

    @_kjit
    def normals_kernel(keys, t, r):
        """Kernel normals of (key, counter) pairs, (len(keys), r): for tests against numpy."""
        n = keys.size
        out = np.empty((n, r))
        W = np.empty((1, W_ROWS * CHUNK))
        I = np.zeros((4, n), dtype=np.int64)
        for i in range(n):
            I[I_NKEY, i] = keys[i]
            I[I_T, i] = t[i]
        for lo in range(0, n, CHUNK):
            hi = min(lo + CHUNK, n)
            _normals(W, U(0), I, I_NKEY, lo, 0, hi - lo, r, WZ, -1, 1.0)
            for j in range(r):
                for k in range(hi - lo):
                    out[lo + k, j] = W[0, (WZ + j) * CHUNK + k]
        return out


# ---------------------------------------------------------------- step prologue / epilogue
_FMAX = float(np.finfo(np.float64).max)


def _load_actions_py(a, dst):
    if not (math.isfinite(a.max()) and math.isfinite(a.min())):  # max / min propagate NaN
        return False
    dst[:] = a
    return True


def _finish_step_py(src, t, limit, reward, truncated):
    reward[:] = src
    np.greater_equal(t, limit, out=truncated)
    return int(np.count_nonzero(truncated))


if HAVE_NUMBA:
    @njit(cache=True, error_model="numpy")
    def _load_actions_nb(a, dst):
        ok = True
        for i in range(a.size):  # an and-reduction (vectorised; no early exit)
            ok = ok & (abs(np.float64(a[i])) <= _FMAX)  # False for NaN and +-inf
        if ok:
            for i in range(a.size):
                dst[i] = a[i]
        return ok

    @njit(cache=True, error_model="numpy")
    def _finish_step_nb(src, t, limit, reward, truncated):
        c = 0
        for i in range(src.size):
            reward[i] = src[i]
            e = t[i] >= limit
            truncated[i] = e
            c += np.int64(e)
        return c


def load_actions(a: np.ndarray, dst: np.ndarray, backend: str = "numba") -> bool:
    """Copy the actions ``a`` (1-D float32 or float64, one per car) into ``dst`` (the kernel's
    action row); False (nothing copied) if any is NaN or infinite.  One compiled pass instead of
    numpy's conversion, max, min and copy (the vector env's step prologue)."""
    if backend == "numba" and HAVE_NUMBA:
        return bool(_load_actions_nb(a, dst))
    return _load_actions_py(a, dst)


def finish_step(src: np.ndarray, t: np.ndarray, limit: int, reward: np.ndarray, truncated: np.ndarray,
                backend: str = "numba") -> int:
    """Epilogue of a vector step: the rewards ``src`` into ``reward`` (fresh, (N,)), the
    truncation flags (step counters ``t`` >= ``limit``) into ``truncated``; returns how many
    cars end their episode."""
    if backend == "numba" and HAVE_NUMBA:
        return int(_finish_step_nb(src, t, limit, reward, truncated))
    return _finish_step_py(src, t, limit, reward, truncated)


# ---------------------------------------------------------------- numpy backend
def _unpack(lay: Layout, row: np.ndarray) -> dict:
    """Dense matrices of a packed model row (numpy backend)."""
    S, M, R, P = lay.S, lay.M, lay.R, lay.P
    Rp = max(R, 1)
    return {
        "Ad_T": row[O_AD:O_AD + NS * NS].reshape(NS, NS)[:S, :S].T.copy(), "Bu": row[O_BU:O_BU + S].copy(),
        "G_res": row[lay.o_gres:lay.o_gres + M * NS].reshape(M, NS)[:, :S].copy(),
        "G_slope": row[lay.o_gs:lay.o_gs + M * NS].reshape(M, NS)[:, :S].copy(),
        "L_T": row[lay.o_l:lay.o_l + NS * Rp].reshape(Rp, NS)[:R, :S].copy(),
        "E_mid_T": row[lay.o_e:lay.o_e + M * 5].reshape(M, 5).T.copy(),
        "C_T": row[O_C:O_C + NP * NS].reshape(NP, NS)[:P, :S].T.copy(), "D_u": row[O_DU:O_DU + P].copy(),
        "scales": row[O_SC:O_SC + lay.D].copy(), "k": row[O_K:O_K + N_K].copy(),
    }


def counter_normals_rows(keys: np.ndarray, t: np.ndarray, r: int) -> np.ndarray:
    """:func:`aero_env.dynamics.counter_normals` with a per-car counter, shape (N, r)."""
    from aero_env.dynamics import counter_normals

    out = np.empty((keys.size, r))
    for tv in np.unique(t):
        sel = t == tv
        out[sel] = counter_normals(keys[sel], int(tv), r)
    return out


def _lift_coef_np(a, cla, a_s, cubic):
    if not cubic:
        return cla * a
    c = np.clip(a, -a_s, a_s)
    return cla * c * (1.0 - c * c / (3.0 * a_s * a_s))


def step_numpy(lay: Layout, unpacked: list, meta, F, I, rec, slopes, obs):
    """The numpy implementation of the kernel contract (dense matrix products)."""
    n = int(meta[M_N])
    models = I[I_MODEL, :n]
    groups = [np.arange(n)] if len(unpacked) == 1 else [np.flatnonzero(models == m) for m in np.unique(models)]
    for g in groups:
        u = unpacked[int(models[g[0]])] if len(unpacked) > 1 else unpacked[0]
        _step_numpy_group(lay, u, meta, F, I, obs, rec, slopes, g)
    ab = int(meta[M_ABASE])
    yb = int(meta[M_YBASE])
    if not meta[M_STORE_Y]:
        return (float(F[ab + A_REW, 0]), float(F[ab + A_REW, 0]), 0.0, 0.0, 0.0, 0.0, int(I[I_T, 0]))
    return (float(F[ab + A_REW, 0]), float(F[ab + A_TROAD, 0]), float(F[ab + A_TCOMF, 0]),
            float(F[ab + A_TEFF, 0]), float(F[yb + Y_TD, 0]), float(F[ab + A_CMD, 0]), int(I[I_T, 0]))


def _step_numpy_group(lay, u, meta, F, I, obs, rec, slopes, g):
    S, M, R, P, D = lay.S, lay.M, lay.R, lay.P, lay.D
    ab, yb, sb = int(meta[M_ABASE]), int(meta[M_YBASE]), int(meta[M_STBASE])
    cubic = bool(meta[M_CUBIC])
    k = u["k"]
    kv, cla, a_s = k[K_KV], k[K_CLA], k[K_AS]
    t = I[I_T, g]
    x = F[:S, g].T
    a = np.clip(F[ab + A_ACT, g], -1.0, 1.0)
    command = a * k[K_AMAX]
    x_next = x @ u["Ad_T"]
    x_next += command[:, None] * u["Bu"]
    if cubic:
        chain = np.concatenate([x[:, 5:9], command[:, None]], axis=1)
        a_mid = chain @ u["E_mid_T"]
        res = kv * (_lift_coef_np(a_mid, cla, a_s, True) - cla * a_mid)
        x_next += res @ u["G_res"]
    if R > 0:
        noise = counter_normals_rows(I[I_NKEY, g].view(np.uint64), t, R)
        noise *= F[ab + A_SIGMA, g][:, None]
        x_next += noise @ u["L_T"]
    T = int(meta[M_T])
    if meta[M_PROFILE]:
        x_next += slopes[g, np.minimum(t, T - 1)] @ u["G_slope"]
    y = x_next @ u["C_T"] + command[:, None] * u["D_u"]
    F[:S, g] = x_next.T
    if meta[M_STORE_Y]:
        F[yb:yb + P, g] = y.T
        F[ab + A_CMD, g] = command
    ae = y[:, Y_AEFF]
    wa = y[:, Y_WAL] + kv * (_lift_coef_np(ae, cla, a_s, cubic) - cla * ae) / k[K_MU]
    if meta[M_OBS_FULL]:
        raw = np.concatenate([x_next[:, :D - 1], a[:, None]], axis=1)
    else:
        raw = np.stack([y[:, Y_TD], y[:, Y_SD], y[:, Y_SV], y[:, Y_CA], wa, y[:, Y_ALPHA], y[:, Y_ARATE], a], axis=1)
    o = raw / u["scales"]
    if meta[M_SENSOR_NOISE]:
        o = o + counter_normals_rows(I[I_SKEY, g].view(np.uint64), t, D) * k[K_NSTD]
    obs[g] = o.astype(np.float32)
    if meta[M_REWARD_VAR]:
        road = -(y[:, Y_TD] ** 2) / F[ab + A_VN, g]
    else:
        road = -(y[:, Y_RH] ** 2) / F[ab + A_RHN, g]
    total = road.copy()
    F[ab + A_TROAD, g] = road
    if meta[M_COMFORT]:
        c = -k[K_WC] * y[:, Y_CS] ** 2 / F[ab + A_CN, g]
        F[ab + A_TCOMF, g] = c
        total += c
    if meta[M_EFFORT]:
        e = -k[K_WE] * a**2
        F[ab + A_TEFF, g] = e
        total += e
    F[ab + A_REW, g] = total
    mode = int(meta[M_RECORD])
    if mode != RECORD_NONE:
        cl = _lift_coef_np(ae, cla, a_s, cubic)
        cd = k[K_CD0] + cl * cl / k[K_CDDEN]
        cn = cl * np.cos(ae) + cd * np.sin(ae)
        pw = (k[K_INERTIA] * y[:, Y_AACC] - k[K_HK] * cn) * y[:, Y_ARATE]
        if mode == RECORD_WELCH:
            ti = np.minimum(t, T - 1)
            for j, sig in enumerate((y[:, Y_TD], y[:, Y_PTD], y[:, Y_CA], y[:, Y_PCA], y[:, Y_ZR], y[:, Y_ALPHA],
                                     command, pw)):
                rec[j, ti, g] = sig
        else:
            for row, sig in ((ST_RH, y[:, Y_RH]), (ST_RHP, y[:, Y_PRH]), (ST_C, y[:, Y_CS]), (ST_CP, y[:, Y_PCS]),
                             (ST_TD, y[:, Y_TD]), (ST_PTD, y[:, Y_PTD]), (ST_CA, y[:, Y_CA]),
                             (ST_PCA, y[:, Y_PCA]), (ST_ZR, y[:, Y_ZR]), (ST_PW, pw)):
                F[sb + row, g] += sig * sig
            F[sb + ST_SAT, g] += np.abs(command) >= k[K_SAT]
            F[sb + ST_LIFT, g] += y[:, Y_TD] >= k[K_STATIC]
            F[sb + ST_PLIFT, g] += y[:, Y_PTD] >= k[K_STATIC]
    I[I_T, g] += 1


def warm_up(parallel: bool = False) -> float:
    """Compile (or load from numba's on-disk cache) the kernels; returns the seconds it took."""
    import time

    t0 = time.perf_counter()
    if HAVE_NUMBA:
        from aero_env.config import make_config
        from aero_env.core import QuarterCarBatch

        core = QuarterCarBatch(make_config(duration_s=0.5), 2, backend="numba", threads=2 if parallel else 1)
        core.reset_cars(np.arange(2), [np.random.default_rng(i) for i in range(2)])
        core.step(np.zeros(2))
        for dt in (np.float32, np.float64):  # the vector env's prologue, for both action dtypes
            load_actions(np.zeros(2, dtype=dt), core.F[core.action_row])
        finish_step(core.F[core.reward_row], core.t, 1, np.empty(2), np.empty(2, dtype=bool))
    return time.perf_counter() - t0


if __name__ == "__main__":  # python -m aero_env.kernels: compile (or load) the kernels now
    print(f"serial kernel: {warm_up():.1f} s; parallel kernel: {warm_up(parallel=True):.1f} s")
