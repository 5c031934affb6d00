"""Batched, exactly discretised dynamics of the car, its passive twin, the road and the airfoil.

The augmented continuous state (one row per car) is, in order::

    0-3   active car      z, z_dot, z_t, z_t_dot          [m, m/s]
    4     road height     z_r                             [m]
    5-8   airfoil chain   alpha, alpha_rate, x1, x2       [rad, rad/s, rad s, rad s]
    9-12  road-holding weight filter (input z_t - z_r)
    13-16 comfort weight filter (input z)
    17-20 passive twin    z, z_dot, z_t, z_t_dot          (same road, alpha = 0)

Everything is linear except the static lift map.  The lift is split into its linear part
k_v C_La alpha_eff, which is inside the state matrix and so integrated exactly, and the
residual k_v (C_L(alpha_eff) - C_La alpha_eff), held over each physics sub-step and
evaluated at the sub-step's midpoint.  The airfoil chain does not depend on the car, so
alpha_eff at every sub-step midpoint is a linear function of the chain's state and the
(zero-order-held) command: one control step is a handful of matrix products, with no loop
over sub-steps or cars.  The road noise is discretised with Van Loan's method over the
control period; on the eq. (6) road, linear results do not depend on ``physics_hz``
(profile and ISO 8608 roads are sampled, and linearly interpolated, at ``physics_hz``).

Randomness: each car's road noise and sensor noise are pure functions of a 64-bit key
(drawn from the environment's ``np_random`` at reset) and the step counter
(:func:`aero_env.rng.counter_normals`), so a batch of N cars reproduces N single environments bit for
bit without a per-car generator in the hot path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from aero_env.airfoil import dynamic_pressure_area
from aero_env.arrays import one_blas_thread
from aero_env.linear_model import aero_chain, band_weight_filter, quarter_car
from aero_env.lyapunov import reduced_lyapunov
from aero_env.params import AirfoilParams, QuarterCarParams, ServoParams

N_STATES = 21
CAR = slice(0, 4)
ROAD = 4
AERO = slice(5, 9)
RH_FILTER = slice(9, 13)
COMFORT_FILTER = slice(13, 17)
TWIN = slice(17, 21)

OUTPUT_NAMES = (
    "tire_deflection", "passive_tire_deflection", "suspension_deflection", "suspension_velocity",
    "chassis_accel", "passive_chassis_accel", "wheel_accel_linear", "road_height", "alpha",
    "alpha_rate", "alpha_eff", "alpha_accel", "road_holding_signal", "comfort_signal",
    "wheel_velocity", "chassis_velocity", "passive_suspension_deflection",
)
OUT = {name: i for i, name in enumerate(OUTPUT_NAMES)}


@dataclass(frozen=True)
class DiscreteModel:
    """Exact discretisation of the augmented plant over one control period.

    Attributes
    ----------
    Ad : (n, n) ndarray
        State transition over the control period T.
    Bu : (n,) ndarray
        Response to the zero-order-held angle command [per rad].
    G_res : (M, n) ndarray
        Response to a unit residual lift force [N] held over sub-step j.
    G_slope : (M, n) ndarray
        Response to a unit road slope rate dz_r/dt [m/s] held over sub-step j (profile roads).
    noise_factor : (n, r) ndarray
        L with L L^T the covariance of the road-noise response over T, for sigma = 1 m.
    E_mid : (M, 5) ndarray
        alpha_eff at the sub-step midpoints from [alpha, alpha_rate, x1, x2, command].
    E_power : (M, 2, 5) ndarray
        alpha_rate and alpha_accel at the sub-step midpoints from the same vector: with
        ``E_mid`` the inputs of the actuator power at every physics sample (the step's power
        RMS is the midpoint rule for its mean square).
    C_out : (p, n) ndarray, D_u : (p,) ndarray
        Linear outputs ``OUTPUT_NAMES`` at the end of a step (``D_u`` multiplies the command).
    kv : float
        1/2 rho V^2 S [N].
    rh_norm, comfort_norm : float
        Stationary mean squares of the road-holding and comfort weighted signals of the
        passive car for sigma = 1 m (eq. 6 road only; 0 for profile roads).
    chain_states : tuple of tuple of int
        The states of each corner's airfoil chain (one corner: ``AERO``).
    """

    Ad: np.ndarray
    Bu: np.ndarray
    G_res: np.ndarray
    G_slope: np.ndarray
    noise_factor: np.ndarray
    E_mid: np.ndarray
    E_power: np.ndarray
    C_out: np.ndarray
    D_u: np.ndarray
    kv: float
    rh_norm: float
    comfort_norm: float
    #: The states of each corner's airfoil chain [alpha, alpha_rate, x1, x2] (one corner).
    chain_states: tuple = (tuple(range(AERO.start, AERO.stop)),)

    @property
    def twin_copies(self) -> tuple[tuple[slice, slice], ...]:
        """(twin block, car block) pairs equal in a stationary reset: the passive twin and, in the
        streaming model, its weight filters start where the car's are."""
        if self.Ad.shape[0] == N_STREAM_STATES:
            return ((TWIN, CAR), (TWIN_RH_FILTER, RH_FILTER), (TWIN_COMFORT_FILTER, COMFORT_FILTER))
        return ((TWIN, CAR),)


def continuous_plant(
    car: QuarterCarParams,
    airfoil: AirfoilParams,
    servo: ServoParams,
    speed_mps: float,
    road_pole: float,
    weight_corner: float,
    band_hz: float = 20.0,
) -> dict[str, np.ndarray]:
    """Continuous matrices of the augmented plant.

    Parameters
    ----------
    road_pole : float
        alpha_r V [1/s] for the eq. (6) road; 0 for a profile road (the road state then
        integrates the slope-rate input).
    weight_corner : float
        a in the weight (s + a) of the reward filters [1/s] (alpha_r V).

    Returns
    -------
    dict
        ``A`` (n, n); input columns ``b_u`` (command), ``b_res`` (residual lift force),
        ``b_slope`` (road slope rate), ``b_noise`` (road white noise); ``C_out`` and
        ``D_u`` of the outputs ``OUTPUT_NAMES``; ``c_eff`` (alpha_eff from the chain).
    """
    qc = quarter_car(car)
    ae = aero_chain(airfoil, servo, speed_mps)
    kv = dynamic_pressure_area(airfoil, speed_mps)
    cla = airfoil.lift_slope
    c_eff = ae.C[ae.output_index("alpha_eff")]
    Af, bf, cw = band_weight_filter(weight_corner, band_hz)
    n = N_STATES
    A = np.zeros((n, n))
    for blk in (CAR, TWIN):
        A[blk, blk] = qc.A
        A[blk, ROAD] = qc.B[:, 0]
    A[CAR, AERO] = np.outer(qc.B[:, 1], kv * cla * c_eff)
    A[ROAD, ROAD] = -road_pole
    A[AERO, AERO] = ae.A
    A[RH_FILTER, RH_FILTER] = Af
    A[RH_FILTER, 2] = bf
    A[RH_FILTER, ROAD] = -bf
    A[COMFORT_FILTER, COMFORT_FILTER] = Af
    A[COMFORT_FILTER, 0] = bf
    b_u = np.zeros(n)
    b_u[AERO] = ae.B[:, 0]
    b_res = np.zeros(n)
    b_res[CAR] = qc.B[:, 1]
    b_slope = np.zeros(n)
    b_slope[ROAD] = 1.0
    b_noise = b_slope.copy()

    C = np.zeros((len(OUTPUT_NAMES), n))
    D_u = np.zeros(len(OUTPUT_NAMES))
    C[OUT["tire_deflection"], 2] = 1.0
    C[OUT["tire_deflection"], ROAD] = -1.0
    C[OUT["passive_tire_deflection"], 19] = 1.0
    C[OUT["passive_tire_deflection"], ROAD] = -1.0
    C[OUT["suspension_deflection"], [0, 2]] = [1.0, -1.0]
    C[OUT["passive_suspension_deflection"], [17, 19]] = [1.0, -1.0]
    C[OUT["suspension_velocity"], [1, 3]] = [1.0, -1.0]
    C[OUT["chassis_accel"], CAR] = qc.A[1]
    C[OUT["passive_chassis_accel"], TWIN] = qc.A[1]
    C[OUT["wheel_accel_linear"]] = A[3]
    C[OUT["road_height"], ROAD] = 1.0
    C[OUT["alpha"], AERO] = ae.C[ae.output_index("alpha")]
    C[OUT["alpha_rate"], AERO] = ae.C[ae.output_index("alpha_rate")]
    C[OUT["alpha_eff"], AERO] = c_eff
    C[OUT["alpha_accel"], AERO] = ae.C[ae.output_index("alpha_accel")]
    D_u[OUT["alpha_accel"]] = ae.D[ae.output_index("alpha_accel"), 0]
    C[OUT["road_holding_signal"], RH_FILTER] = cw
    C[OUT["comfort_signal"], COMFORT_FILTER] = cw
    C[OUT["wheel_velocity"], 3] = 1.0
    C[OUT["chassis_velocity"], 1] = 1.0
    return {
        "A": A, "b_u": b_u, "b_res": b_res, "b_slope": b_slope, "b_noise": b_noise,
        "C_out": C, "D_u": D_u, "c_eff": c_eff, "kv": np.float64(kv),
    }


def zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation (matrix exponential of the block matrix)."""
    n, m = A.shape[0], B.shape[1]
    blk = np.zeros((n + m, n + m))
    blk[:n, :n] = A * h
    blk[:n, n:] = B * h
    e = scipy.linalg.expm(blk)
    return e[:n, :n], e[:n, n:]


def van_loan_covariance(A: np.ndarray, g: np.ndarray, intensity: float, T: float) -> np.ndarray:
    """Covariance of int_0^T e^{A s} g w ds for white noise w of intensity ``intensity``."""
    n = A.shape[0]
    Q = intensity * np.outer(g, g)
    blk = np.zeros((2 * n, 2 * n))
    blk[:n, :n] = -A * T
    blk[:n, n:] = Q * T
    blk[n:, n:] = A.T * T
    e = scipy.linalg.expm(blk)
    Qd = e[n:, n:].T @ e[:n, n:]
    return 0.5 * (Qd + Qd.T)


def covariance_factor(Q: np.ndarray, rel_tol: float = 1e-13) -> np.ndarray:
    """L (n, r) with L L^T = Q up to eigenvalues below ``rel_tol`` times the largest.

    Canonical: each column's sign is such that its projection on the fixed direction
    :func:`canonical_direction` is positive, so that the factor does not depend on the sign LAPACK happens to
    give an eigenvector (which changes with the BLAS kernels, i.e. the CPU, and their thread count): the same
    seed then gives the same road and initial state on any machine.  (The quarter car's factors took
    LAPACK's signs before 2026-12-24: its realisations changed once then, CHANGELOG, Unreleased, Fixed.)
    """
    w, V = np.linalg.eigh(Q)
    keep = w > rel_tol * max(w.max(), 0.0)
    if not keep.any():
        return np.zeros((Q.shape[0], 1))
    order = np.argsort(w[keep])[::-1]
    L = V[:, keep][:, order] * np.sqrt(w[keep][order])
    return L * np.where(canonical_direction(L.shape[0]) @ L < 0.0, -1.0, 1.0)


def canonical_direction(n: int) -> np.ndarray:
    """The direction (n,) that fixes a canonical factor's signs: 1 / sqrt(i + 2), positive and with no two
    entries equal or opposite (a column with two equal and opposite entries, such as a mirror pair of
    states, still has a non-zero projection)."""
    return 1.0 / np.sqrt(np.arange(n) + 2.0)


def _mask(n: int, blk: slice) -> np.ndarray:
    m = np.zeros(n, dtype=bool)
    m[blk] = True
    return m


@one_blas_thread
def build_discrete_model(
    car: QuarterCarParams,
    airfoil: AirfoilParams,
    servo: ServoParams,
    speed_mps: float,
    alpha_r: float,
    control_dt: float,
    substeps: int,
    profile_road: bool = False,
    band_hz: float = 20.0,
) -> DiscreteModel:
    """Discretise the augmented plant exactly for one control period (see module doc)."""
    a_t = alpha_r * speed_mps
    cp = continuous_plant(car, airfoil, servo, speed_mps, 0.0 if profile_road else a_t, a_t, band_hz)
    A = cp["A"]
    n = A.shape[0]
    h = control_dt / substeps
    Bcols = np.stack([cp["b_u"], cp["b_res"], cp["b_slope"]], axis=1)
    Phi_h, Gam_h = zoh(A, Bcols, h)
    # transition over the whole period and the per-sub-step input responses
    powers = [np.eye(n)]
    for _ in range(substeps):
        powers.append(Phi_h @ powers[-1])
    Ad = powers[substeps]
    Bu = sum(powers[substeps - 1 - j] @ Gam_h[:, 0] for j in range(substeps))
    G_res = np.stack([powers[substeps - 1 - j] @ Gam_h[:, 1] for j in range(substeps)])
    G_slope = np.stack([powers[substeps - 1 - j] @ Gam_h[:, 2] for j in range(substeps)])
    if profile_road:
        L = np.zeros((n, 1))
    else:
        Qd = van_loan_covariance(A, cp["b_noise"], 2.0 * a_t, control_dt)
        L = covariance_factor(Qd)
    # The twin obeys the same equations as the active car, so its blocks are copied from
    # the active car's (equal in exact arithmetic): a passive policy then reproduces the
    # twin to round-off of the matrix product's summation order (~1e-15 relative).
    # Structural zeros are set exactly (expm leaves round-off there).
    Ad[TWIN, TWIN] = Ad[CAR, CAR]
    Ad[TWIN, ROAD] = Ad[CAR, ROAD]
    L[TWIN] = L[CAR]
    depends = np.zeros((n, n), dtype=bool)
    for rows, cols in ((CAR, (CAR, ROAD, AERO)), (ROAD, (ROAD,)), (AERO, (AERO,)),
                       (RH_FILTER, (RH_FILTER, CAR, ROAD, AERO)),
                       (COMFORT_FILTER, (COMFORT_FILTER, CAR, ROAD, AERO)), (TWIN, (TWIN, ROAD))):
        for c in cols:
            depends[rows, c] = True
    Ad[~depends] = 0.0
    drives_active = np.zeros(n, dtype=bool)
    for blk in (CAR, RH_FILTER, COMFORT_FILTER):
        drives_active[blk] = True
    Bu[~(drives_active | _mask(n, AERO))] = 0.0
    G_res[:, ~drives_active] = 0.0
    G_slope[:, _mask(n, AERO)] = 0.0
    if not profile_road:
        L[AERO] = 0.0
    E_mid, E_power = chain_midpoint_maps(aero_chain(airfoil, servo, speed_mps), substeps, h)
    rh_norm = comfort_norm = 0.0
    if not profile_road:
        C = cp["C_out"]
        rows = C[[OUT["road_holding_signal"], OUT["comfort_signal"]]]
        rh_norm, comfort_norm = (float(v) for v in np.diag(reduced_lyapunov(A, cp["b_noise"][:, None], rows,
                                                                            2.0 * a_t)))
    return DiscreteModel(
        Ad=Ad, Bu=Bu, G_res=G_res, G_slope=G_slope, noise_factor=L, E_mid=E_mid, E_power=E_power,
        C_out=cp["C_out"], D_u=cp["D_u"], kv=float(cp["kv"]), rh_norm=rh_norm, comfort_norm=comfort_norm,
    )


def chain_midpoint_maps(chain, substeps: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    """An airfoil chain's outputs at the sub-step midpoints (j + 1/2) h from [chain state, command].

    Parameters
    ----------
    chain : NamedStateSpace
        ``linear_model.aero_chain`` (states [alpha, alpha_rate, x1, x2], input the command [rad]).

    Returns
    -------
    E_mid : (M, 5) ndarray
        ``alpha_eff`` [rad].
    E_power : (M, 2, 5) ndarray
        ``alpha_rate`` [rad/s] and ``alpha_accel`` [rad/s^2] (the actuator power's inputs).
    """
    E_mid = np.zeros((substeps, 5))
    E_power = np.zeros((substeps, 2, 5))
    rows = [chain.output_index(name) for name in ("alpha_eff", "alpha_rate", "alpha_accel")]
    for j in range(substeps):
        Pa, Ga = zoh(chain.A, chain.B, (j + 0.5) * h)
        for q, r in enumerate(rows):
            row = np.append(chain.C[r] @ Pa, chain.C[r] @ Ga[:, 0] + chain.D[r, 0])
            if q == 0:
                E_mid[j] = row
            else:
                E_power[j, q - 1] = row
    return E_mid, E_power


@one_blas_thread
def stationary_covariance(
    car: QuarterCarParams,
    airfoil: AirfoilParams,
    servo: ServoParams,
    speed_mps: float,
    alpha_r: float,
    sigma: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Stationary covariance of the passive augmented state on the eq. (6) road (Lyapunov).

    Returns (P, C_out): E[x x^T] = P and the output matrix, so E[y y^T] = C P C^T.  Solved balanced
    (:func:`aero_env.lyapunov.reduced_lyapunov`; the states the noise does not reach are 0).
    """
    a_t = alpha_r * speed_mps
    cp = continuous_plant(car, airfoil, servo, speed_mps, a_t, a_t)
    n = cp["A"].shape[0]
    P = reduced_lyapunov(cp["A"], cp["b_noise"][:, None], np.eye(n), 2.0 * a_t * sigma**2)
    return P, cp["C_out"]


# ---------------------------------------------------------------------------------------
# twin weight filters for streaming metrics

#: States of the streaming-metrics extension (after the 21 of the augmented plant):
#: 21-24 the road-holding weight filter of the passive twin (driven by z_t^twin - z_r),
#: 25-28 its comfort weight filter (driven by z^twin): the twin's weighted signals, as rows
#: 9-16 give the active car's.
N_STREAM_STATES = 29
TWIN_RH_FILTER = slice(21, 25)
TWIN_COMFORT_FILTER = slice(25, 29)
STREAM_OUTPUT_NAMES = OUTPUT_NAMES + ("passive_road_holding_signal", "passive_comfort_signal")


def streaming_model(model: DiscreteModel) -> DiscreteModel:
    """``model`` extended by the passive twin's two weight filters (29 states, 19 outputs).

    Rows and columns 0-20 are ``model``'s, unchanged (bit for bit), so the car, its twin and
    every earlier output evolve exactly as without the extension.  The twin is the car without
    the airfoil on the same road, and the weight filters are the same, so the exact discrete
    rows of its filters are the car filters' rows (``model``'s rows 9-16) with the twin's state
    columns in place of the car's, the same road columns, noise and slope responses, and no
    airfoil terms (the car's rows' airfoil-state, command and residual-lift columns are what the
    airfoil adds).  They are copied so, exactly: a passive policy (airfoil at rest) gives the
    twin's signals by the same arithmetic as the car's.  The outputs
    ``passive_road_holding_signal`` and ``passive_comfort_signal`` are c_w f_twin.
    """
    substeps = model.G_res.shape[0]
    n0, n = N_STATES, N_STREAM_STATES
    Ad = np.zeros((n, n))
    Ad[:n0, :n0] = model.Ad
    L = np.zeros((n, model.noise_factor.shape[1]))
    L[:n0] = model.noise_factor
    G_slope = np.zeros((substeps, n))
    G_slope[:, :n0] = model.G_slope
    for src, dst in ((RH_FILTER, TWIN_RH_FILTER), (COMFORT_FILTER, TWIN_COMFORT_FILTER)):
        Ad[dst, TWIN] = model.Ad[src, CAR]
        Ad[dst, ROAD] = model.Ad[src, ROAD]
        Ad[dst, dst] = model.Ad[src, src]
        L[dst] = model.noise_factor[src]
        G_slope[:, dst] = model.G_slope[:, src]
    Bu = np.concatenate([model.Bu, np.zeros(n - n0)])
    G_res = np.concatenate([model.G_res, np.zeros((substeps, n - n0))], axis=1)
    p0 = model.C_out.shape[0]
    C = np.zeros((p0 + 2, n))
    C[:p0, :n0] = model.C_out
    rh, cs = OUT["road_holding_signal"], OUT["comfort_signal"]
    C[p0, TWIN_RH_FILTER] = model.C_out[rh, RH_FILTER]
    C[p0 + 1, TWIN_COMFORT_FILTER] = model.C_out[cs, COMFORT_FILTER]
    D_u = np.concatenate([model.D_u, np.zeros(2)])
    return DiscreteModel(
        Ad=Ad, Bu=Bu, G_res=G_res, G_slope=G_slope, noise_factor=L, E_mid=model.E_mid,
        E_power=model.E_power, C_out=C, D_u=D_u, kv=model.kv, rh_norm=model.rh_norm, comfort_norm=model.comfort_norm,
    )
