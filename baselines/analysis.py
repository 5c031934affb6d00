"""Linear theory of the sampled closed loops: stability and predicted J_RH, J_C.

Every linear baseline exposes ``linear_controller()``: a discrete LTI map, at the control
rate, from measurements ``m_k = Cm x_k`` of the simulator state (21 states,
:mod:`aero_env.dynamics`) to the angle command ``u_k`` [rad],

    xk_{k+1} = Ak xk_k + Bk m_k,   u_k = Ck xk_k + Dk m_k .

With the simulator's exact discretisation (``build_discrete_model``: ZOH command, Van Loan
road noise, linear lift slope) the closed loop at the sampling instants is a discrete LTI
system driven by white noise, so the power spectral densities of the sampled signals the
metrics use are exact (no saturation, no cubic lift residual):

    S_y(f) = | C_y (e^{j 2 pi f T} I - A_cl)^{-1} B_w |^2 .

The predicted indices are those of the metric's H2 reading: J_RH = int_0^20 S_zdef / S_zr df
over the same for the passive twin, J_C = int_0^20 S_acc / S_zr'' df likewise, with S_zr''
the PSD of the second difference of the sampled road height (as :mod:`aero_env.metrics`
forms it).  Both the active car and its passive twin are in the same closed loop.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from aero_env import dynamics as dyn
from aero_env.dynamics import OUT
from aero_env.params import AirfoilParams, QuarterCarParams, ServoParams


def plant_model(control_hz: float = 200.0, speed_kmh: float = 200.0, airfoil_area: float = 0.1,
                alpha_r: float = 0.15, physics_hz: float = 1000.0) -> dyn.DiscreteModel:
    from aero_env.params import replace_checked

    af = replace_checked(AirfoilParams(), {"area": airfoil_area})
    substeps = max(1, int(round(physics_hz / control_hz)))
    return dyn.build_discrete_model(QuarterCarParams(), af, ServoParams(), speed_kmh / 3.6, alpha_r,
                                    1.0 / control_hz, substeps)


def closed_loop(ctrl: dict[str, np.ndarray], model: dyn.DiscreteModel) -> dict[str, np.ndarray]:
    """(A_cl, B_w, C_y) of plant + controller; C_y rows are the outputs ``OUTPUT_NAMES``."""
    Ad, Bu = model.Ad, model.Bu[:, None]
    Ak, Bk, Ck, Dk, Cm = (np.atleast_2d(ctrl[k]) for k in ("Ak", "Bk", "Ck", "Dk", "Cm"))
    n, nk = Ad.shape[0], ctrl["Ak"].shape[0]
    A = np.zeros((n + nk, n + nk))
    A[:n, :n] = Ad + Bu @ Dk @ Cm
    if nk:
        A[:n, n:] = Bu @ Ck
        A[n:, :n] = Bk @ Cm
        A[n:, n:] = Ak
    Bw = np.zeros((n + nk, model.noise_factor.shape[1]))
    Bw[:n] = model.noise_factor
    Cy = np.zeros((model.C_out.shape[0], n + nk))
    Cy[:, :n] = model.C_out + model.D_u[:, None] @ (Dk @ Cm)
    if nk:
        Cy[:, n:] = model.D_u[:, None] @ Ck
    return {"A": A, "Bw": Bw, "C": Cy}


def spectral_radius(policy) -> float:
    """Largest |eigenvalue| of the sampled closed loop (< 1: the linear loop is stable)."""
    ctrl = policy.linear_controller()
    cl = closed_loop(ctrl, plant_model(policy.control_hz))
    return float(np.abs(np.linalg.eigvals(cl["A"])).max())


def output_psd(
    cl: dict[str, np.ndarray], outputs: list[str], freq_hz: np.ndarray, control_hz: float
) -> dict[str, np.ndarray]:
    """PSD (up to a common constant) of the sampled outputs at ``freq_hz``."""
    T = 1.0 / control_hz
    A, Bw = cl["A"], cl["Bw"]
    rows = np.array([cl["C"][OUT[o]] for o in outputs])
    eye = np.eye(A.shape[0])
    out = np.zeros((len(outputs), len(freq_hz)))
    for i, f in enumerate(freq_hz):
        z = np.exp(2j * math.pi * f * T)
        H = rows @ np.linalg.solve(z * eye - A, Bw)
        out[:, i] = np.sum(np.abs(H) ** 2, axis=1)
    return {o: out[k] for k, o in enumerate(outputs)}


def _autocovariances(cl: dict[str, np.ndarray], outputs: list[str], max_lag: int) -> np.ndarray:
    """r_i(tau) = c_i A^tau P c_i^T, tau = 0..max_lag, of the stationary sampled outputs."""
    import scipy.linalg

    # balance first: the states span ~1e-11 .. 1 (weight filters), which ruins the Lyapunov solve
    _, (d, _) = scipy.linalg.matrix_balance(cl["A"], permute=False, separate=True)
    A = cl["A"] * (1.0 / d)[:, None] * d[None, :]
    Bw = cl["Bw"] / d[:, None]
    P = scipy.linalg.solve_discrete_lyapunov(A, Bw @ Bw.T)
    C = np.array([cl["C"][OUT[o]] for o in outputs]) * d[None, :]
    M = P @ C.T
    r = np.empty((len(outputs), max_lag + 1))
    for tau in range(max_lag + 1):
        r[:, tau] = np.einsum("ij,ji->i", C, M)
        M = A @ M
    return r


def _expected_welch(r: np.ndarray, nperseg: int, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """Expected Welch PSD (Hann, constant detrend, no overlap effect on the mean) from the
    autocovariance r (lags 0..nperseg-1), up to the common density scaling."""
    import scipy.linalg
    import scipy.signal

    w = scipy.signal.get_window("hann", nperseg)
    n = np.arange(nperseg)
    k = np.arange(nperseg // 2 + 1)
    E = np.exp(-2j * math.pi * np.outer(k, n) / nperseg) * w  # (K, N)
    G = E - E.sum(axis=1, keepdims=True) / nperseg  # segment mean removed before windowing
    out = np.empty((r.shape[0], k.size))
    for i in range(r.shape[0]):
        R = scipy.linalg.toeplitz(r[i, :nperseg])
        out[i] = np.real(np.einsum("kn,nm,km->k", G.conj(), R, G))
    return k * fs / nperseg, out


def predicted_indices(policy, method: str = "welch", f_hi: float = 20.0, speed_kmh: float = 200.0,
                      airfoil_area: float = 0.1, duration_s: float = 60.0) -> dict[str, float]:
    """Linear-theory J_RH and J_C (H2 reading) of ``policy``'s sampled closed loop.

    ``method="welch"`` (default): what the metric's estimator converges to -- the expected
    Welch PSD of each sampled signal (Hann window, segment mean removed, the segment length
    of :func:`aero_env.metrics.welch_nperseg` for ``duration_s``) computed exactly from the
    closed loop's autocovariances, the road acceleration by the same central second
    difference, integrated with the metric's ``band_edges="hold"`` rule on its bins.  The
    leakage of the 0.5 Hz bins is then the same in prediction and estimate (it moves J_C by
    ~2-5 % against the exact integral, J_RH by ~0.2 %).
    ``method="exact"``: the exact PSDs on a fine grid from the first bin (0.5 Hz) to ``f_hi``,
    held constant below it (below, the sampled spectra have a discrete-noise floor and the
    J_C integrand diverges like f^-4, which the metric never sees).

    Independent of the road roughness (linear, no saturation).
    """
    from aero_env.metrics import DEFAULT_SEGMENT_S, welch_nperseg

    hz = policy.control_hz
    cl = closed_loop(policy.linear_controller(), plant_model(hz, speed_kmh, airfoil_area))
    names = ["tire_deflection", "passive_tire_deflection", "chassis_accel", "passive_chassis_accel", "road_height"]
    if method == "welch":
        N = welch_nperseg(int(round(duration_s * hz)), hz)
        r = _autocovariances(cl, names, N + 2)
        rz = r[-1]
        lag = np.arange(N)
        rr = lambda t: rz[np.abs(t)]  # noqa: E731
        r_acc = hz**4 * (6.0 * rr(lag) - 4.0 * rr(lag - 1) - 4.0 * rr(lag + 1) + rr(lag - 2) + rr(lag + 2))
        f, S = _expected_welch(np.vstack([r[:, :N], r_acc[None, :]]), N, hz)
        S = dict(zip(names + ["road_accel"], S, strict=True))
        pos = (f > 0) & (f <= f_hi + 1e-9)
        f = f[pos]
        S = {k: v[pos] for k, v in S.items()}
        s_rdd = S["road_accel"]
        f1 = f[0]
    elif method == "exact":
        f1 = 1.0 / DEFAULT_SEGMENT_S
        f = np.linspace(f1, f_hi, 2000)
        S = output_psd(cl, names, f, hz)
        theta = 2.0 * math.pi * f / hz
        s_rdd = (2.0 * (1.0 - np.cos(theta))) ** 2 * hz**4 * S["road_height"]
    else:
        raise ValueError(f"method must be 'welch' or 'exact', got {method!r}")

    def integral(g: np.ndarray) -> float:
        return float(np.trapezoid(g, f) + g[0] * f1)

    jrh = integral(S["tire_deflection"] / S["road_height"]) / integral(S["passive_tire_deflection"] / S["road_height"])
    jc = integral(S["chassis_accel"] / s_rdd) / integral(S["passive_chassis_accel"] / s_rdd)
    return {"J_RH": jrh, "J_C": jc}


def continuous_hinf_indices(K: dict[str, Any], f_hi: float = 20.0, n_freq: int = 4000) -> dict[str, float]:
    """J_RH, J_C of the continuous H-infinity loop (eqs. 15-16, no sampling), for the docs."""
    from baselines.hinf import closed_loop_responses

    f = np.linspace(1e-3, f_hi, n_freq)
    d = closed_loop_responses(K, f)
    return {
        "J_RH": float(np.trapezoid(np.abs(d["H1CL"]) ** 2, f) / np.trapezoid(np.abs(d["H1OL"]) ** 2, f)),
        "J_C": float(np.trapezoid(np.abs(d["H2CL"]) ** 2, f) / np.trapezoid(np.abs(d["H2OL"]) ** 2, f)),
    }
