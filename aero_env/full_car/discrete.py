"""Exact discretisation of the full car's augmented plant over one control period.

As :func:`aero_env.dynamics.build_discrete_model` does for the quarter car: the linear
dynamics by zero-order hold (:func:`aero_env.dynamics.zoh`) at the physics sub-step, the
road noise by Van Loan's method over the control period
(:func:`aero_env.dynamics.van_loan_covariance`, one term per independent noise), both on
the diagonally balanced plant (:func:`aero_env.lyapunov.balancing`; exact powers-of-2 scaling), the
alpha_eff midpoint maps of each corner's chain, and the passive normalisers by Lyapunov
(:func:`passive_mean_squares`).
Entries that are structurally zero (no path in the continuous plant's graph) are set to
exactly 0, and the passive twin's blocks are copies of the active car's (equal in exact
arithmetic), so a passive policy reproduces the twin to round-off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aero_env.arrays import one_blas_thread

from aero_env.dynamics import chain_midpoint_maps, covariance_factor, van_loan_covariance, zoh
from aero_env.full_car.params import CORNERS, FullCarParams, TwoTrackRoadParams
from aero_env.full_car.plant import OUTPUT_NAMES, FullCarPlant, continuous_full_car_plant
from aero_env.linear_model import aero_chain
from aero_env.lyapunov import balancing, reachability, reduced_lyapunov
from aero_env.params import AirfoilParams, ServoParams


#: The body signals recorded for the episode metrics (their RMS: ``<name>_rms``).
BODY_METRICS = ("heave_accel", "pitch_accel", "roll_accel")


@dataclass(frozen=True)
class FullCarDiscreteModel:
    """The full car's discrete model, :class:`aero_env.dynamics.DiscreteModel` with per-corner inputs.

    Attributes
    ----------
    Ad : (n, n) ndarray
        State transition over the control period T.
    Bu : (n, 4) ndarray
        Response to each corner's zero-order-held angle command [per rad].
    G_res : (M, n, 4) ndarray
        Response to a unit residual lift force [N] on corner i held over sub-step j.
    noise_factor : (n, r) ndarray
        L with L L^T the covariance of the road-noise response over T, for sigma = 1 m.
    E_mid : (M, 4, 5) ndarray
        Corner i's alpha_eff at sub-step j's midpoint from [alpha, alpha_rate, x1, x2, command].
    E_power : (M, 4, 2, 5) ndarray
        Corner i's alpha_rate and alpha_accel there (the actuator power's inputs).
    C_out : (p, n) ndarray, D_u : (p, 4) ndarray
        Outputs ``output_names`` at the end of a step (``D_u`` multiplies the commands).
    output_names, state_names : tuple of str
    slices : dict of str to slice
        The state blocks (``plant.FullCarPlant.slices``).
    kv : float
        1/2 rho V^2 S [N].
    rh_norm, comfort_norm : (4,) ndarray
        Stationary mean squares of each corner's road-holding and comfort weighted signals of
        the passive car for sigma = 1 m (Lyapunov).
    delay_s, pade_order, delay_error
        The rear wheels' delay L / V [s], its Pade order and largest error in its band.
    """

    Ad: np.ndarray
    Bu: np.ndarray
    G_res: np.ndarray
    noise_factor: np.ndarray
    E_mid: np.ndarray
    E_power: np.ndarray
    C_out: np.ndarray
    D_u: np.ndarray
    output_names: tuple
    state_names: tuple
    slices: dict
    kv: float
    rh_norm: np.ndarray
    comfort_norm: np.ndarray
    delay_s: float
    pade_order: int
    delay_error: float

    @property
    def n_states(self) -> int:
        return self.Ad.shape[0]

    @property
    def body_sensor_rows(self) -> tuple[int, ...]:
        """Output rows of the body's sensors (``plant.BODY_SENSORS``), observed after the corners'."""
        from aero_env.full_car.plant import BODY_SENSORS

        return tuple(self.out(name) for name in BODY_SENSORS)

    @property
    def body_metric_rows(self) -> tuple[int, ...]:
        """Output rows of the body accelerations whose RMS the episode metrics report (``BODY_METRICS``)."""
        return tuple(self.out(name) for name in BODY_METRICS)

    @property
    def twin_copies(self) -> tuple[tuple[slice, slice], ...]:
        """(twin block, car block) pairs equal in a stationary reset (the streaming model: the twin's
        weight filters too)."""
        pairs = [(self.slices["TWIN"], self.slices["CAR"])]
        if "TWIN_RH" in self.slices:
            sl = self.slices
            pairs += [(sl["TWIN_RH"], sl["RH"]), (sl["TWIN_COMFORT"], sl["COMFORT"])]
        return tuple(pairs)

    @property
    def passive_signal_rows(self) -> tuple[tuple[int, int], ...]:
        """Each corner's output rows of the twin's road-holding and comfort signals (streaming model;
        None without the extension)."""
        if "TWIN_RH" not in self.slices:
            return None
        return tuple((self.out(f"{c}_passive_road_holding_signal"), self.out(f"{c}_passive_comfort_signal"))
                     for c in CORNERS)

    @property
    def chain_states(self) -> tuple[tuple[int, ...], ...]:
        """The states of each corner's airfoil chain (FL, FR, RL, RR)."""
        a = self.slices["AERO"].start
        return tuple(tuple(range(a + 4 * i, a + 4 * i + 4)) for i in range(4))

    def out(self, name: str) -> int:
        """Row of output ``name`` in ``C_out``."""
        return self.output_names.index(name)


def _sub_step_responses(cp: FullCarPlant, h: float, substeps: int, t: np.ndarray):
    """Ad, Bu (n, 4), G_res (M, n, 4) from the sub-step zoh (on the balanced plant)."""
    n = cp.A.shape[0]
    Ab = cp.A / t[:, None] * t[None, :]
    Phi_b, Gam_b = zoh(Ab, np.hstack([cp.b_u, cp.b_res]) / t[:, None], h)
    Phi_h, Gam_h = Phi_b * t[:, None] / t[None, :], Gam_b * t[:, None]
    powers = [np.eye(n)]
    for _ in range(substeps):
        powers.append(Phi_h @ powers[-1])
    Bu = sum(powers[substeps - 1 - j] @ Gam_h[:, :4] for j in range(substeps))
    G_res = np.stack([powers[substeps - 1 - j] @ Gam_h[:, 4:] for j in range(substeps)])
    return powers[substeps], Bu, G_res


def _noise_covariances(cp: FullCarPlant, road_pole: float, T: float, t: np.ndarray) -> list[np.ndarray]:
    """Van Loan covariance of each road white noise's response over T for sigma = 1 (balanced)."""
    Ab = cp.A / t[:, None] * t[None, :]
    return [van_loan_covariance(Ab, cp.b_noise[:, k] / t, 2.0 * road_pole, T) * np.outer(t, t)
            for k in range(cp.b_noise.shape[1])]


def per_input_factor(covariances: list[np.ndarray], width: int | None = None, rel_tol: float = 1e-13) -> np.ndarray:
    """[L_1 ... L_q] with L_k L_k^T = Q_k (``covariance_factor``, canonical signs), each ``width`` columns
    if given (:func:`noise_factor_of_rank`): a factor of sum_k Q_k that, unlike one of the sum, is
    unique up to round-off.  The two tracks' noises are mirror images, so the sum's eigenvalues come in
    pairs and its eigenvectors are any rotation within each pair: LAPACK's choice changes with the BLAS
    thread count, and with it the road a seed gives."""
    parts = [covariance_factor(Q, rel_tol) for Q in covariances]
    if width is not None:
        parts = [noise_factor_of_rank(L, width) for L in parts]
    return np.concatenate(parts, axis=1)


def _midpoint_maps(airfoil, servo, speed_mps: float, h: float, substeps: int):
    """E_mid (M, 4, 5) and E_power (M, 4, 2, 5): every corner's chain is the quarter car's
    (:func:`aero_env.dynamics.chain_midpoint_maps`)."""
    e, p = chain_midpoint_maps(aero_chain(airfoil, servo, speed_mps), substeps, h)
    return np.repeat(e[:, None], 4, axis=1), np.repeat(p[:, None], 4, axis=1)


#: Columns of the noise factor per road white noise (the factor's numerical rank, 6-7 per noise over the
#: speed grid, varies with the condition; a fixed width keeps the counter normals a car draws the same
#: in any batch, so the vector env reproduces single envs at every condition).
NOISE_RANK_PER_INPUT = 8


def noise_factor_of_rank(L: np.ndarray, k: int) -> np.ndarray:
    """``L`` (n, r) with exactly ``k`` columns: zero columns added, or the smallest directions dropped when
    they hold < 1e-12 of the variance (else all kept: a rank above ``k`` is refused)."""
    n, r = L.shape
    if r <= k:
        return np.concatenate([L, np.zeros((n, k - r))], axis=1)
    w = (L * L).sum(axis=0)
    if w[k:].sum() > 1e-12 * w.sum():
        raise ValueError(f"the road noise's response has rank {r} > {k} columns (NOISE_RANK_PER_INPUT)")
    return L[:, :k].copy()


def _structural_zeros(cp: FullCarPlant, Ad, Bu, G_res, L) -> None:
    """Zero what no path reaches; copy the twin's blocks from the car's (in place)."""
    R = reachability(cp.A)
    Ad[~R] = 0.0
    Bu[~(R @ (cp.b_u != 0))] = 0.0
    G_res[:, ~(R @ (cp.b_res != 0))] = 0.0
    L[~(R @ (cp.b_noise != 0)).any(axis=1)] = 0.0
    car, road, twin = cp.slices["CAR"], cp.slices["ROAD"], cp.slices["TWIN"]
    Ad[twin, twin] = Ad[car, car]
    Ad[twin, road] = Ad[car, road]
    L[twin] = L[car]


def passive_output_covariance(cp: FullCarPlant, rows: np.ndarray, road_pole: float, sigma: float = 1.0) -> np.ndarray:
    """Stationary covariance (k, k) of the outputs ``rows @ x`` of the passive car (continuous Lyapunov).

    The Lyapunov equation is solved on the states the noise reaches and the rows depend on
    (for a car signal: the road and the car, not the airfoil chains nor the twin, whose
    eigenvalues repeat the car's), after diagonal balancing of A: the weight filters' output
    gains are ~1e9 (a Butterworth at 20 Hz in zpk2ss form), and on the whole ~100-state plant
    the solution loses up to 5e-4 relative; so reduced, the corners of a symmetric car agree
    to ~1e-10.

    Parameters
    ----------
    rows : (k, n) ndarray
        Output rows over the augmented state.
    road_pole : float
        alpha_r V [1/s] (the noises' intensity is 2 alpha_r V sigma^2).
    """
    return reduced_lyapunov(cp.A, cp.b_noise, rows, 2.0 * road_pole * sigma**2)


def passive_mean_squares(cp: FullCarPlant, rows: np.ndarray, road_pole: float, sigma: float = 1.0) -> np.ndarray:
    """Stationary mean square of each output row separately (:func:`passive_output_covariance`)."""
    return np.array([passive_output_covariance(cp, r, road_pole, sigma)[0, 0] for r in np.atleast_2d(rows)])


@one_blas_thread
def build_full_car_discrete_model(
    car: FullCarParams,
    road: TwoTrackRoadParams,
    airfoil: AirfoilParams,
    servo: ServoParams,
    speed_mps: float,
    alpha_r: float,
    control_dt: float,
    substeps: int,
    band_hz: float = 20.0,
) -> FullCarDiscreteModel:
    """Discretise the full car's augmented plant exactly over one control period (module doc)."""
    a_t = alpha_r * speed_mps
    cp = continuous_full_car_plant(car, road, airfoil, servo, speed_mps, alpha_r, band_hz)
    h = control_dt / substeps
    t = balancing(cp.A)
    Ad, Bu, G_res = _sub_step_responses(cp, h, substeps, t)
    L = per_input_factor(_noise_covariances(cp, a_t, control_dt, t), NOISE_RANK_PER_INPUT)
    _structural_zeros(cp, Ad, Bu, G_res, L)
    C = cp.C_out
    rh = np.array([C[OUTPUT_NAMES.index(f"{c}_road_holding_signal")] for c in CORNERS])
    cs = np.array([C[OUTPUT_NAMES.index(f"{c}_comfort_signal")] for c in CORNERS])
    E_mid, E_power = _midpoint_maps(airfoil, servo, speed_mps, h, substeps)
    return FullCarDiscreteModel(
        Ad=Ad, Bu=Bu, G_res=G_res, noise_factor=L, E_mid=E_mid, E_power=E_power, C_out=C, D_u=cp.D_u,
        output_names=OUTPUT_NAMES, state_names=cp.states, slices=cp.slices, kv=cp.kv,
        rh_norm=passive_mean_squares(cp, rh, a_t), comfort_norm=passive_mean_squares(cp, cs, a_t),
        delay_s=cp.road.delay_s, pade_order=cp.road.pade_order, delay_error=cp.road.delay_error,
    )


def full_car_streaming_model(m: FullCarDiscreteModel) -> FullCarDiscreteModel:
    """``m`` extended by the passive twin's weight filters (road holding and comfort, every corner), as
    :func:`aero_env.dynamics.streaming_model` does for the quarter car.

    The twin is the car without the airfoils on the same road, and the filters are the same, so
    the exact discrete rows of its filters are the car filters' rows with the twin's state columns
    in place of the car's, the same road columns and noise, no airfoil terms: they are copied so,
    exactly (a passive policy gives the twin's signals by the same arithmetic as the car's).
    Outputs ``{corner}_passive_road_holding_signal`` / ``_comfort_signal`` are appended.
    """
    sl = m.slices
    n0 = m.Ad.shape[0]
    nf = sl["RH"].stop - sl["RH"].start
    twin_rh, twin_cs = slice(n0, n0 + nf), slice(n0 + nf, n0 + 2 * nf)
    n = n0 + 2 * nf
    Ad = np.zeros((n, n))
    Ad[:n0, :n0] = m.Ad
    L = np.zeros((n, m.noise_factor.shape[1]))
    L[:n0] = m.noise_factor
    for src, dst in ((sl["RH"], twin_rh), (sl["COMFORT"], twin_cs)):
        Ad[dst, sl["TWIN"]] = m.Ad[src, sl["CAR"]]
        Ad[dst, sl["ROAD"]] = m.Ad[src, sl["ROAD"]]
        Ad[dst, dst] = m.Ad[src, src]
        L[dst] = m.noise_factor[src]
    Bu = np.concatenate([m.Bu, np.zeros((n - n0, m.Bu.shape[1]))])
    G_res = np.concatenate([m.G_res, np.zeros((m.G_res.shape[0], n - n0, m.G_res.shape[2]))], axis=1)
    names, p0 = list(m.output_names), m.C_out.shape[0]
    C = np.zeros((p0 + 2 * len(CORNERS), n))
    C[:p0, :n0] = m.C_out
    k = nf // len(CORNERS)  # one corner's filter order
    for i, c in enumerate(CORNERS):
        for j, (kind, blk, dst) in enumerate((("road_holding", "RH", twin_rh), ("comfort", "COMFORT", twin_cs))):
            src_row = m.C_out[m.out(f"{c}_{kind}_signal")]
            C[p0 + 2 * i + j, dst.start + k * i:dst.start + k * (i + 1)] = src_row[sl[blk].start + k * i:
                                                                                 sl[blk].start + k * (i + 1)]
            names.append(f"{c}_passive_{kind}_signal")
    D_u = np.concatenate([m.D_u, np.zeros((2 * len(CORNERS), m.D_u.shape[1]))])
    import dataclasses

    return dataclasses.replace(m, Ad=Ad, Bu=Bu, G_res=G_res, noise_factor=L, C_out=C, D_u=D_u,
                               output_names=tuple(names), slices={**sl, "TWIN_RH": twin_rh, "TWIN_COMFORT": twin_cs})


__all__ = ["FullCarDiscreteModel", "build_full_car_discrete_model", "full_car_streaming_model",
           "passive_output_covariance",
           "passive_mean_squares", "reduced_lyapunov", "reachability",
           "balancing"]
