"""Road profiles and the International Roughness Index (IRI).

Contents
--------
* :func:`iri` -- IRI of a sampled profile by the golden quarter car of ASTM E1926 /
  Sayers (state-transition algorithm, 250 mm moving average, 11 m initialisation).
* :func:`iri_per_sigma_analytic`, :func:`iri_per_sigma_monte_carlo`,
  :func:`sigma_for_iri` -- calibration of the paper's eq. (6) road, a first-order
  process in *space* ``dz/dx = -alpha_r z + w`` of stationary variance ``sigma^2``
  (``docs/model_notes.md`` §3.1), by the standard IRI (eq. (7) of the paper is a typo:
  the IRI accumulates the suspension *velocity*, ``docs/model_notes.md`` §3.2).
* :func:`shaped_road_profile` -- exact samples of the eq. (6) road.
* :func:`iso8608_gd_n0`, :func:`iso8608_profile` -- ISO 8608 class roads by spectral
  synthesis.
* :func:`load_profile_csv`, :func:`validate_profile`, :func:`profile_on_grid` --
  measured profiles.

All functions are pure (random numbers only from a caller-supplied
``numpy.random.Generator``) and use numpy / scipy only.

Golden car in slope form
------------------------
ASTM E1926 writes the golden car (masses normalised by the sprung mass ``m_s``) with
the state ``Z = d/dx [z_s, dz_s/dt, z_u, dz_u/dt]`` driven by the smoothed profile
*slope*.  Because the car is linear and time invariant, differentiating its equations
with respect to distance leaves the matrices unchanged, and ``Z_3 - Z_1 =
(dz_u/dt - dz_s/dt) / v``: the rectified slope ``|Z_3 - Z_1|`` [m/m] is the rectified
suspension velocity divided by the speed, and its mean over distance times 1000 is
the IRI [m/km].
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
import scipy.linalg
import scipy.signal

from aero_env.arrays import one_blas_thread

from .params import ISO8608_CLASSES

# --- ASTM E1926 / Sayers golden quarter car ------------------------------------------
IRI_SPEED_MPS = 80.0 / 3.6  # m/s, simulated speed of the golden car (80 km/h)
IRI_BASE_LENGTH_M = 0.25  # m, base length of the moving average that smooths the profile
IRI_INIT_LENGTH_M = 11.0  # m, the initial state is set from the slope over the first 11 m
GOLDEN_C = 6.0  # 1/s, c / m_s, suspension damping over sprung mass
GOLDEN_KT = 653.0  # 1/s^2, k_t / m_s, tyre stiffness over sprung mass
GOLDEN_KS = 63.3  # 1/s^2, k_s / m_s, suspension stiffness over sprung mass
GOLDEN_MU = 0.15  # -, m_u / m_s, unsprung over sprung mass

DEFAULT_ALPHA_R = 0.15  # 1/m, spatial pole of eq. (6) for standard asphalt (paper, Sec. II-C)

# --- ISO 8608 ------------------------------------------------------------------------
ISO8608_N0 = 0.1  # cycles/m, reference spatial frequency n0
#: Geometric-mean displacement PSD Gd(n0) of each ISO 8608 class [m^3].
ISO8608_GD_N0_M3 = {
    "A": 16e-6,
    "B": 64e-6,
    "C": 256e-6,
    "D": 1024e-6,
    "E": 4096e-6,
    "F": 16384e-6,
    "G": 65536e-6,
    "H": 262144e-6,
}
assert tuple(ISO8608_GD_N0_M3) == tuple(ISO8608_CLASSES)

#: Default Monte-Carlo calibration: 32 roads of 100 km sampled at 0.25 m (3.2e3 km).
MC_DEFAULT_DX_M = 0.25  # m
MC_DEFAULT_LENGTH_M = 100_000.0  # m, length of each road
MC_DEFAULT_N_ROADS = 32  # -


# =====================================================================================
# small validation helpers
# =====================================================================================
def _positive_finite(name: str, value: float) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}") from None
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return x


def _nonnegative_finite(name: str, value: float) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a non-negative finite number, got {value!r}") from None
    if not (math.isfinite(x) and x >= 0.0):
        raise ValueError(f"{name} must be a non-negative finite number, got {value!r}")
    return x


def _positive_int(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _require_generator(rng: object) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"rng must be a numpy.random.Generator (e.g. numpy.random.default_rng(seed)), "
            f"got {type(rng).__name__}"
        )
    return rng


def _first_nonfinite(name: str, arr: np.ndarray) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = np.unravel_index(int(np.flatnonzero(bad)[0]), arr.shape)
        where = f"index {idx[0]}" if arr.ndim == 1 else f"row {idx[0]}, index {idx[1]}"
        raise ValueError(f"{name} contains a non-finite value ({arr[idx]!r}) at {where}")


# =====================================================================================
# golden car
# =====================================================================================
def _golden_car_matrices() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous golden car ``dZ/dt = A Z + B y'`` and output ``C Z = Z_3 - Z_1``."""
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-GOLDEN_KS, -GOLDEN_C, GOLDEN_KS, GOLDEN_C],
            [0.0, 0.0, 0.0, 1.0],
            [
                GOLDEN_KS / GOLDEN_MU,
                GOLDEN_C / GOLDEN_MU,
                -(GOLDEN_KT + GOLDEN_KS) / GOLDEN_MU,
                -GOLDEN_C / GOLDEN_MU,
            ],
        ]
    )
    b = np.array([0.0, 0.0, 0.0, GOLDEN_KT / GOLDEN_MU])
    c = np.array([-1.0, 0.0, 1.0, 0.0])
    return a, b, c


@lru_cache(maxsize=64)
@one_blas_thread
def _golden_car_discrete(dx_m: float) -> tuple[np.ndarray, np.ndarray]:
    """State-transition matrix ``ST = expm(A dt)`` and ``PR = A^-1 (ST - I) B``, dt = dx / v.

    This is the exact (zero-order hold on the slope, i.e. linear interpolation of the
    elevation between samples) discretisation used by ASTM E1926.
    """
    a, b, _ = _golden_car_matrices()
    dt = dx_m / IRI_SPEED_MPS
    m = np.zeros((5, 5))
    m[:4, :4] = a * dt
    m[:4, 4] = b * dt
    e = scipy.linalg.expm(m)
    return e[:4, :4].copy(), e[:4, 4].copy()


@lru_cache(maxsize=64)
@one_blas_thread
def _iri_sections(dx_m: float) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """Parallel real second-order sections from smoothed slope to ``Z_3 - Z_1``.

    The recursion ``Z[j+1] = ST Z[j] + PR s[j]``, ``y[j] = C Z[j+1]`` is split into the
    golden car's two complex-conjugate mode pairs (eigen-decomposition of the continuous
    ``A``, discretised mode by mode with ``exp`` / ``expm1``: exact and well conditioned
    even for very small ``dx``); each pair is a real second-order IIR filter, and
    ``y`` is the sum of their outputs.
    """
    a, b, c = _golden_car_matrices()
    lam, vec = np.linalg.eig(a)
    upper = np.flatnonzero(lam.imag > 0.0)
    if upper.size != 2:  # pragma: no cover - fixed constants: two oscillatory modes
        raise RuntimeError(f"golden car eigenvalues are not two complex pairs: {lam}")
    bm = np.linalg.solve(vec, b.astype(complex))
    cm = c @ vec
    dt = dx_m / IRI_SPEED_MPS
    sections = []
    for i in upper:
        pole = np.exp(lam[i] * dt)
        residue = cm[i] * bm[i] * np.expm1(lam[i] * dt) / lam[i]
        num = np.array([2.0 * residue.real, -2.0 * (residue * np.conj(pole)).real])
        den = np.array([1.0, -2.0 * pole.real, abs(pole) ** 2])
        sections.append((num, den))
    return tuple(sections)


def _iri_base_samples(dx_m: float) -> int:
    """Samples in the 250 mm moving-average base: ``max(1, round(0.25 / dx))`` (ASTM E1926)."""
    return max(1, int(round(IRI_BASE_LENGTH_M / dx_m)))


def _iri_init_samples(dx_m: float) -> int:
    """Index of the sample at 11 m, ``max(1, round(11 / dx))`` (ASTM E1926 / Sayers)."""
    return max(1, int(round(IRI_INIT_LENGTH_M / dx_m)))


def iri_min_points(dx_m: float) -> int:
    """Fewest profile samples :func:`iri` accepts at spacing ``dx_m``.

    Parameters
    ----------
    dx_m : float
        Sample spacing [m].

    Returns
    -------
    int
        ``round(11 / dx) + round(0.25 / dx) + 1`` samples (at least 3): the 11 m
        initialisation length plus one 250 mm moving-average base.
    """
    dx = _positive_finite("dx_m", dx_m)
    return _iri_init_samples(dx) + _iri_base_samples(dx) + 1


def iri(elevation_m: Sequence[float] | np.ndarray, dx_m: float) -> float | np.ndarray:
    """International Roughness Index of a longitudinal profile (ASTM E1926, Sayers).

    The golden quarter car (c/m_s = 6.0 1/s, k_t/m_s = 653 1/s^2, k_s/m_s = 63.3 1/s^2,
    m_u/m_s = 0.15) is driven at 80 km/h over the profile smoothed by a 250 mm moving
    average; the IRI is the mean over distance of the rectified suspension velocity
    ``|dz_s/dt - dz_u/dt|`` divided by the speed, in m/km.

    Algorithm (the standard's state-transition approach, exact for ``dx``):

    1. Base ``k = max(1, round(0.25 / dx))`` samples; smoothed slope
       ``s[j] = (y[j + k] - y[j]) / (k dx)``, ``j = 0 .. n - k - 1`` (the derivative of
       the moving average; for ``dx >= 0.25 m`` it is the plain slope, ``k = 1``).
    2. Initial state ``Z = [s0, 0, s0, 0]`` with ``s0 = (y[i11] - y[0]) / (i11 dx)``,
       ``i11 = round(11 / dx)``: the slope over the first 11 m (raw profile).
    3. ``Z[j+1] = ST Z[j] + PR s[j]`` with ``ST = expm(A dx / v)``,
       ``PR = A^-1 (ST - I) B`` (zero-order hold on the slope).
    4. ``IRI = 1000 * mean_j |Z_3[j+1] - Z_1[j+1]|`` over the ``n - k`` slopes.

    The recursion is evaluated without a Python loop: ``[s0, 0, s0, 0]`` is the steady
    state of a constant slope ``s0`` (with zero output), so the output is the zero-state
    response to ``s - s0``, computed with ``scipy.signal.lfilter`` on the car's two
    modal second-order sections.

    Parameters
    ----------
    elevation_m : array_like, shape (n,) or (batch, n)
        Profile elevation [m] at the equally spaced distances ``i * dx_m``.  A 2-D array
        is a batch of profiles (one per row), all of the same spacing.
    dx_m : float
        Sample spacing [m], > 0.

    Returns
    -------
    float or numpy.ndarray
        IRI [m/km]; a float for 1-D input, an array of shape (batch,) for 2-D input.

    Raises
    ------
    ValueError
        If ``elevation_m`` is not 1-D/2-D numeric, contains NaN/inf (the message names
        the first bad index), ``dx_m`` is not positive and finite, or the profile has
        fewer than :func:`iri_min_points` samples (the message gives the needed length).
    """
    dx = _positive_finite("dx_m", dx_m)
    try:
        y = np.asarray(elevation_m, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("elevation_m must be a numeric array of elevations [m]") from None
    if y.ndim not in (1, 2):
        raise ValueError(
            f"elevation_m must be 1-D (one profile) or 2-D (batch, n), got shape {y.shape}"
        )
    _first_nonfinite("elevation_m", y)
    n = y.shape[-1]
    need = iri_min_points(dx)
    if n < need:
        raise ValueError(
            f"elevation_m has {n} samples ({max(n - 1, 0) * dx:g} m at dx_m = {dx:g} m); the IRI "
            f"needs at least {need} samples ({(need - 1) * dx:g} m: the {IRI_INIT_LENGTH_M:g} m "
            f"initialisation plus the {IRI_BASE_LENGTH_M:g} m base length)"
        )
    k = _iri_base_samples(dx)
    i11 = _iri_init_samples(dx)
    s0 = (y[..., i11] - y[..., 0]) / (i11 * dx)
    slope = (y[..., k:] - y[..., :-k]) / (k * dx) - s0[..., None]
    rel = np.zeros_like(slope)
    for num, den in _iri_sections(dx):
        rel += scipy.signal.lfilter(num, den, slope, axis=-1)
    value = 1000.0 * np.mean(np.abs(rel), axis=-1)
    return float(value) if y.ndim == 1 else value


# =====================================================================================
# eq. (6) road and its IRI calibration
# =====================================================================================
@lru_cache(maxsize=256)
@one_blas_thread
def _iri_per_sigma_continuous(alpha_r: float) -> float:
    """Expected IRI of a unit-sigma eq. (6) road, continuous profile (dx -> 0) [m/km]."""
    a, b, c = _golden_car_matrices()
    v = IRI_SPEED_MPS
    # augmented state [z_r, u]: u is the golden car driven by the *elevation* z_r (time).
    aa = np.zeros((5, 5))
    aa[0, 0] = -alpha_r * v
    aa[1:, 1:] = a
    aa[1:, 0] = b
    q = np.zeros((5, 5))
    q[0, 0] = 2.0 * alpha_r * v  # white-noise intensity in time, sigma = 1 m
    cov = scipy.linalg.solve_continuous_lyapunov(aa, -q)
    cc = np.concatenate(([0.0], c))
    tau = IRI_BASE_LENGTH_M / v
    r0 = cc @ cov @ cc
    r_tau = cc @ scipy.linalg.expm(aa * tau) @ cov @ cc
    var = 2.0 * (r0 - r_tau) / IRI_BASE_LENGTH_M**2
    return 1000.0 * math.sqrt(2.0 / math.pi * var)


@lru_cache(maxsize=256)
@one_blas_thread
def _iri_per_sigma_sampled(alpha_r: float, dx_m: float) -> float:
    """Expected IRI of a unit-sigma eq. (6) road sampled at dx, as :func:`iri` computes it."""
    st, pr = _golden_car_discrete(dx_m)
    _, _, c = _golden_car_matrices()
    k = _iri_base_samples(dx_m)
    phi = math.exp(-alpha_r * dx_m)
    # augmented state [z[j], U[j]]: U is the ZOH golden car driven by the elevation samples.
    f = np.zeros((5, 5))
    f[0, 0] = phi
    f[1:, 1:] = st
    f[1:, 0] = pr
    q = np.zeros((5, 5))
    q[0, 0] = -math.expm1(-2.0 * alpha_r * dx_m)  # 1 - phi^2, sigma = 1 m
    cov = scipy.linalg.solve_discrete_lyapunov(f, q)
    cc = np.concatenate(([0.0], c))
    r0 = cc @ cov @ cc
    r_k = cc @ np.linalg.matrix_power(f, k) @ cov @ cc
    var = 2.0 * (r0 - r_k) / (k * dx_m) ** 2
    return 1000.0 * math.sqrt(2.0 / math.pi * var)


def iri_per_sigma_analytic(alpha_r: float = DEFAULT_ALPHA_R, dx_m: float | None = None) -> float:
    """Expected IRI of the eq. (6) road per metre of sigma, by Lyapunov equations.

    The road ``dz/dx = -alpha_r z + w`` (white noise of spatial intensity
    ``2 alpha_r sigma^2``, stationary variance ``sigma^2``) is Gaussian and the IRI
    chain is linear, so the rectified slope ``x = Z_3 - Z_1`` is Gaussian with
    ``E|x| = sqrt(2/pi) sd(x)`` and ``IRI = 1000 E|x|`` [m/km] (``x`` is the suspension
    velocity over the speed).  The IRI is proportional to sigma; this returns it for
    sigma = 1 m.

    The moving average is handled exactly as a delay: the smoothed slope is
    ``(z(x) - z(x - B)) / B`` (``B`` the base length), so with ``u`` the golden car
    driven by the elevation itself, ``x = (Cu(x) - Cu(x - B)) / B`` and
    ``var x = 2 (R(0) - R(B)) / B^2`` with ``R`` the stationary autocovariance of ``Cu``
    from one 5-state Lyapunov equation (road filter + car).

    Parameters
    ----------
    alpha_r : float, optional
        Spatial pole of eq. (6) [1/m] (0.15, standard asphalt).
    dx_m : float or None, optional
        ``None`` (default): the continuous profile, i.e. the limit dx -> 0 of the
        standard's algorithm: road filter in time at 80 km/h (pole ``alpha_r v``),
        continuous golden car, ``B = 0.25 m`` exactly, continuous Lyapunov equation and
        a matrix exponential for ``R(B)``.  A float: the exact expectation of what
        :func:`iri` returns (without its start-up transient) for the road sampled at
        ``dx_m`` -- the exact AR(1) road samples, the FIR slope of ``k = max(1,
        round(0.25/dx))`` samples, the zero-order-hold car of ASTM E1926 -- by the
        discrete Lyapunov equation and ``R(k) = C F^k P C^T``.  The two differ by
        -0.13 % at ``dx_m = 0.25`` and by < 1e-5 relative for ``dx_m <= 0.05``.

    Returns
    -------
    float
        IRI per sigma [(m/km) / m].
    """
    alpha = _positive_finite("alpha_r", alpha_r)
    if dx_m is None:
        return _iri_per_sigma_continuous(alpha)
    return _iri_per_sigma_sampled(alpha, _positive_finite("dx_m", dx_m))


def shaped_road_profile(
    sigma: float, alpha_r: float, dx_m: float, n: int, rng: np.random.Generator
) -> np.ndarray:
    """Exact samples of the eq. (6) road, stationary from the first sample.

    ``z[0] = sigma n_0`` and ``z[k+1] = exp(-alpha_r dx) z[k] + sqrt(1 -
    exp(-2 alpha_r dx)) sigma n_{k+1}``, ``n_k`` i.i.d. standard normal from ``rng``:
    the exact sampling of ``dz/dx = -alpha_r z + w`` (spatial intensity
    ``2 alpha_r sigma^2``) at spacing ``dx``, for any ``dx``.

    Parameters
    ----------
    sigma : float
        Stationary standard deviation of the elevation [m], >= 0.
    alpha_r : float
        Spatial pole [1/m], > 0.
    dx_m : float
        Sample spacing [m], > 0.
    n : int
        Number of samples, >= 1.
    rng : numpy.random.Generator
        Source of the normal variates (``n`` of them are drawn).

    Returns
    -------
    numpy.ndarray, shape (n,)
        Elevation [m] at distances ``i * dx_m``.
    """
    s = _nonnegative_finite("sigma", sigma)
    alpha = _positive_finite("alpha_r", alpha_r)
    dx = _positive_finite("dx_m", dx_m)
    count = _positive_int("n", n)
    gen = _require_generator(rng)
    e = gen.standard_normal(count)
    phi = math.exp(-alpha * dx)
    gain = s * math.sqrt(-math.expm1(-2.0 * alpha * dx))
    z = np.empty(count)
    z[0] = s * e[0]
    if count > 1:
        z[1:] = scipy.signal.lfilter([gain], [1.0, -phi], e[1:], zi=[phi * z[0]])[0]
    return z


def iri_per_sigma_monte_carlo(
    alpha_r: float = DEFAULT_ALPHA_R,
    dx_m: float = MC_DEFAULT_DX_M,
    length_m: float = MC_DEFAULT_LENGTH_M,
    n_roads: int = MC_DEFAULT_N_ROADS,
    seed: int = 0,
) -> tuple[float, float]:
    """IRI per sigma of the eq. (6) road by Monte Carlo.

    ``n_roads`` independent unit-sigma roads of length ``length_m`` are sampled exactly
    (:func:`shaped_road_profile`, one ``numpy.random.default_rng(seed)`` used in turn)
    and their IRI computed by :func:`iri`.  The 11 m initialisation transient biases the
    result by O(20 m / length); the default 100 km roads make that negligible.

    Parameters
    ----------
    alpha_r : float, optional
        Spatial pole [1/m].
    dx_m : float, optional
        Sample spacing [m] (0.25 m: one sample per IRI base length).
    length_m : float, optional
        Length of each road [m].
    n_roads : int, optional
        Number of roads (>= 2, for the standard error).
    seed : int, optional
        Seed of the generator.

    Returns
    -------
    mean : float
        Mean IRI per sigma over the roads [(m/km) / m].
    standard_error : float
        Standard error of the mean, ``std(ddof=1) / sqrt(n_roads)`` [(m/km) / m].
    """
    alpha = _positive_finite("alpha_r", alpha_r)
    dx = _positive_finite("dx_m", dx_m)
    length = _positive_finite("length_m", length_m)
    count = _positive_int("n_roads", n_roads)
    if count < 2:
        raise ValueError(f"n_roads must be >= 2 for a standard error, got {n_roads!r}")
    n = int(math.floor(length / dx + 1e-9)) + 1
    need = iri_min_points(dx)
    if n < need:
        raise ValueError(
            f"length_m = {length:g} m is shorter than the {(need - 1) * dx:g} m the IRI needs"
        )
    rng = np.random.default_rng(seed)
    values = np.array(
        [iri(shaped_road_profile(1.0, alpha, dx, n, rng), dx) for _ in range(count)]
    )
    return float(values.mean()), float(values.std(ddof=1) / math.sqrt(count))


def sigma_for_iri(
    iri_m_per_km: float,
    alpha_r: float = DEFAULT_ALPHA_R,
    method: str = "analytic",
    **kw: object,
) -> float:
    """Standard deviation sigma of the eq. (6) road that has a given expected IRI.

    Parameters
    ----------
    iri_m_per_km : float
        Target IRI [m/km], >= 0.
    alpha_r : float, optional
        Spatial pole [1/m].
    method : {"analytic", "monte_carlo"}, optional
        ``"analytic"``: :func:`iri_per_sigma_analytic` (keyword ``dx_m``, default the
        continuous profile); ``"monte_carlo"``: the mean of
        :func:`iri_per_sigma_monte_carlo` (keywords ``dx_m``, ``length_m``,
        ``n_roads``, ``seed``).
    **kw
        Passed to the chosen calibration function.

    Returns
    -------
    float
        sigma [m]; the IRI is linear in sigma.
    """
    target = _nonnegative_finite("iri_m_per_km", iri_m_per_km)
    if method == "analytic":
        per_sigma = iri_per_sigma_analytic(alpha_r, **kw)
    elif method == "monte_carlo":
        per_sigma = iri_per_sigma_monte_carlo(alpha_r, **kw)[0]
    else:
        raise ValueError(f"method must be 'analytic' or 'monte_carlo', got {method!r}")
    return target / per_sigma


# =====================================================================================
# ISO 8608
# =====================================================================================
def iso8608_gd_n0(iso_class: str) -> float:
    """Geometric-mean displacement PSD Gd(n0) of an ISO 8608 road class.

    Parameters
    ----------
    iso_class : str
        Class ``"A"`` .. ``"H"``.

    Returns
    -------
    float
        Gd(n0) at n0 = 0.1 cycles/m [m^3], one-sided: 16e-6 (A) times 4 per class.

    Raises
    ------
    ValueError
        For an unknown class (the message lists the known ones).
    """
    if not isinstance(iso_class, str) or iso_class not in ISO8608_GD_N0_M3:
        raise ValueError(
            f"iso_class must be one of {list(ISO8608_GD_N0_M3)}, got {iso_class!r}"
        )
    return ISO8608_GD_N0_M3[iso_class]


def iso8608_band_variance(
    gd_n0_m3: float, n_lo: float, n_hi: float, waviness: float = 2.0
) -> float:
    """Integral of ``Gd(n) = Gd(n0) (n / n0)^-w`` over ``n_lo <= n <= n_hi`` [m^2].

    Parameters
    ----------
    gd_n0_m3 : float
        Gd(n0) [m^3], n0 = 0.1 cycles/m.
    n_lo, n_hi : float
        Band edges [cycles/m], ``0 < n_lo <= n_hi``.
    waviness : float, optional
        w [-].

    Returns
    -------
    float
        Elevation variance in the band [m^2].
    """
    lo = _positive_finite("n_lo", n_lo)
    hi = _positive_finite("n_hi", n_hi)
    if hi < lo:
        raise ValueError(f"n_hi ({n_hi!r}) must be >= n_lo ({n_lo!r})")
    return float(_psd_integral(float(gd_n0_m3), np.array([lo]), np.array([hi]), float(waviness))[0])


def _psd_integral(gd: float, lo: np.ndarray, hi: np.ndarray, w: float) -> np.ndarray:
    """Vectorised integral of Gd(n0) (n/n0)^-w from lo to hi (lo, hi > 0)."""
    if abs(w - 1.0) < 1e-12:
        return gd * ISO8608_N0 * np.log(hi / lo)
    e = 1.0 - w
    return gd * ISO8608_N0**w * (hi**e - lo**e) / e


def iso8608_profile(
    iso_class: str,
    length_m: float,
    dx_m: float,
    rng: np.random.Generator,
    n_min: float = 0.011,
    n_max: float | None = None,
    waviness: float = 2.0,
) -> np.ndarray:
    """ISO 8608 road profile by spectral synthesis (inverse FFT, random phases).

    The one-sided displacement PSD is ``Gd(n) = Gd(n0) (n / n0)^-w`` for
    ``n_min <= n <= n_max`` and zero elsewhere.  The profile is
    ``z(x) = sum_k A_k cos(2 pi n_k x + phi_k)`` on the FFT grid ``n_k = k / (N dx)``
    (``N`` samples), ``phi_k`` uniform on [0, 2 pi) from ``rng``, and
    ``A_k = sqrt(2 P_k)`` where ``P_k`` is the integral of Gd over the bin
    ``[n_k - dn/2, n_k + dn/2]`` clipped to the band -- so the variance of the returned
    samples equals the band integral of Gd (up to the part of the band below the first
    bin edge ``dn / 2`` and above the last one, ``(N/2 - 1/2) dn`` for even ``N``).  The
    amplitudes are deterministic (no Rayleigh scatter), the usual ISO 8608 synthesis.
    The profile is one period of a periodic signal of period ``N dx``.

    Parameters
    ----------
    iso_class : str
        ISO 8608 class ``"A"`` .. ``"H"``.
    length_m : float
        Profile length [m]; ``N = floor(length_m / dx_m) + 1`` samples.
    dx_m : float
        Sample spacing [m].
    rng : numpy.random.Generator
        Source of the random phases.
    n_min : float, optional
        Lowest spatial frequency [cycles/m] (0.011, the lower end of ISO 8608's range).
    n_max : float or None, optional
        Highest spatial frequency [cycles/m]; ``None`` is the Nyquist frequency
        ``1 / (2 dx)``.  Must not exceed it.
    waviness : float, optional
        Exponent w [-] (2 in ISO 8608).

    Returns
    -------
    numpy.ndarray, shape (N,)
        Elevation [m] at distances ``i * dx_m``, zero mean.

    Raises
    ------
    ValueError
        Unknown ``iso_class`` (known ones listed), non-positive lengths, or a band with
        ``n_min >= n_max`` or ``n_max`` above the Nyquist frequency.
    """
    gd = iso8608_gd_n0(iso_class)
    length = _positive_finite("length_m", length_m)
    dx = _positive_finite("dx_m", dx_m)
    gen = _require_generator(rng)
    w = _positive_finite("waviness", waviness)
    lo = _positive_finite("n_min", n_min)
    nyquist = 0.5 / dx
    hi = nyquist if n_max is None else _positive_finite("n_max", n_max)
    if hi > nyquist * (1.0 + 1e-12):
        raise ValueError(
            f"n_max = {hi:g} cycles/m exceeds the Nyquist frequency 1/(2 dx_m) = {nyquist:g} cycles/m"
        )
    if not lo < hi:
        raise ValueError(f"n_min ({lo:g} cycles/m) must be below n_max ({hi:g} cycles/m)")
    n = int(math.floor(length / dx + 1e-9)) + 1
    if n < 2:
        raise ValueError(f"length_m = {length:g} m is shorter than one sample spacing {dx:g} m")
    dn = 1.0 / (n * dx)
    k = np.arange(1, (n + 1) // 2)  # strictly below Nyquist
    edges_lo = np.maximum((k - 0.5) * dn, lo)
    edges_hi = np.minimum((k + 0.5) * dn, hi)
    power = np.where(
        edges_hi > edges_lo, _psd_integral(gd, edges_lo, np.maximum(edges_hi, edges_lo), w), 0.0
    )
    amplitude = np.sqrt(2.0 * power)
    phase = gen.uniform(0.0, 2.0 * math.pi, size=k.size)
    spectrum = np.zeros(n // 2 + 1, dtype=complex)
    spectrum[k] = 0.5 * n * amplitude * np.exp(1j * phase)
    return np.fft.irfft(spectrum, n=n)


# =====================================================================================
# measured profiles
# =====================================================================================
_SPLIT = re.compile(r"[,;\s]+")


#: Largest measured-profile file read [bytes].
MAX_PROFILE_BYTES = 256 << 20


def load_profile_csv(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a measured profile from a two-column text file.

    Columns: distance [m], elevation [m], separated by commas, semicolons or white
    space.  The first non-blank line may be a header (it is skipped if neither of its
    cells is a number); blank lines and lines starting with ``#`` are ignored.  The
    arrays are returned as read: check them with :func:`validate_profile`.

    Parameters
    ----------
    path : str or os.PathLike
        File to read.

    Returns
    -------
    distance_m, elevation_m : numpy.ndarray
        float64 arrays [m].

    Raises
    ------
    FileNotFoundError
        If the file does not exist (the message names it).
    ValueError
        On a row without exactly two cells or a non-numeric cell (the message names the
        file, the line and the cell), or a file without data rows.
    """
    name = os.fspath(path)
    if not os.path.isfile(name):  # (also a FIFO or a device: not a regular file, never opened)
        raise FileNotFoundError(f"profile file not found (or not a regular file): {name!r}")
    if os.path.getsize(name) > MAX_PROFILE_BYTES:
        raise ValueError(f"profile file {name!r} is {os.path.getsize(name)} bytes, more than {MAX_PROFILE_BYTES}")
    with open(name, "rb") as fh:
        raw = fh.read(MAX_PROFILE_BYTES + 1)
    try:
        content = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"profile file {name!r} is not UTF-8 text (byte {exc.start}: {raw[exc.start:exc.start + 1]!r})"
                         ) from None
    distance: list[float] = []
    elevation: list[float] = []
    first = True
    for lineno, line in enumerate(content.splitlines(), start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        cells = [c for c in _SPLIT.split(text) if c]
        parsed: list[float | None] = []
        for cell in cells:
            try:
                parsed.append(float(cell))
            except ValueError:
                parsed.append(None)
        if first and len(cells) == 2 and all(p is None for p in parsed):
            first = False  # header line
            continue
        first = False
        if len(cells) != 2:
            raise ValueError(
                f"{name}: line {lineno} has {len(cells)} cells, expected 2 "
                f"(distance_m, elevation_m): {text!r}"
            )
        for col, cell, p in zip(("distance_m", "elevation_m"), cells, parsed, strict=True):
            if p is None:
                raise ValueError(
                    f"{name}: line {lineno}: {col} cell {cell!r} is not a number"
                )
        distance.append(parsed[0])
        elevation.append(parsed[1])
    if not distance:
        raise ValueError(f"{name}: no data rows (expected two columns distance_m, elevation_m)")
    return np.asarray(distance, dtype=np.float64), np.asarray(elevation, dtype=np.float64)


def validate_profile(
    distance_m: Sequence[float] | np.ndarray,
    elevation_m: Sequence[float] | np.ndarray,
    required_length_m: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Check a measured profile and return it as float64 arrays.

    Parameters
    ----------
    distance_m : array_like, shape (n,)
        Distances [m], finite and strictly increasing (field ``profile_distance_m``).
    elevation_m : array_like, shape (n,)
        Elevations [m], finite (field ``profile_elevation_m``).
    required_length_m : float or None, optional
        Minimum span ``distance[-1] - distance[0]`` [m].

    Returns
    -------
    distance, elevation : numpy.ndarray
        float64 copies, shape (n,).

    Raises
    ------
    ValueError
        Naming the field (``profile_distance_m`` / ``profile_elevation_m``) and the
        offending index/value for: non-numeric or non-1-D input, fewer than 2 points,
        mismatched lengths, NaN/inf (first bad index), distances not strictly increasing
        (first offending index and both values), a span shorter than
        ``required_length_m`` (both lengths given).
    """
    arrays = []
    for field_name, values in (("profile_distance_m", distance_m), ("profile_elevation_m", elevation_m)):
        try:
            arr = np.array(values, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{field_name} must be a 1-D sequence of numbers [m]") from None
        if arr.ndim != 1:
            raise ValueError(f"{field_name} must be 1-D, got shape {arr.shape}")
        if arr.size < 2:
            raise ValueError(f"{field_name} needs at least 2 points, got {arr.size}")
        arrays.append(arr)
    d, z = arrays
    if d.size != z.size:
        raise ValueError(
            f"profile_distance_m has {d.size} points but profile_elevation_m has {z.size}"
        )
    _first_nonfinite("profile_distance_m", d)
    _first_nonfinite("profile_elevation_m", z)
    step = np.diff(d)
    if np.any(step <= 0.0):
        i = int(np.flatnonzero(step <= 0.0)[0]) + 1
        raise ValueError(
            f"profile_distance_m must be strictly increasing: index {i} has {d[i]!r} m "
            f"after {d[i - 1]!r} m at index {i - 1}"
        )
    if required_length_m is not None:
        need = _nonnegative_finite("required_length_m", required_length_m)
        span = float(d[-1] - d[0])
        if span < need:
            raise ValueError(
                f"profile_distance_m spans {span:g} m ({d[0]:g} to {d[-1]:g} m), shorter than "
                f"the required {need:g} m"
            )
    return d, z


def profile_on_grid(
    distance_m: Sequence[float] | np.ndarray,
    elevation_m: Sequence[float] | np.ndarray,
    start_m: float,
    dx_m: float,
    n: int,
) -> np.ndarray:
    """Elevation of a measured profile at ``start_m + dx_m * i``, ``i = 0 .. n-1``.

    Linear interpolation between the profile's points (``numpy.interp``).  The grid must
    lie within the profile (no extrapolation); the profile is checked with
    :func:`validate_profile`.

    Parameters
    ----------
    distance_m, elevation_m : array_like, shape (m,)
        Measured profile [m].
    start_m : float
        Distance of the first grid point [m].
    dx_m : float
        Grid spacing [m], > 0.
    n : int
        Number of grid points, >= 1.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Elevation [m].

    Raises
    ------
    ValueError
        On an invalid profile or a grid outside ``[distance[0], distance[-1]]``.
    """
    d, z = validate_profile(distance_m, elevation_m)
    try:
        x0 = float(start_m)
    except (TypeError, ValueError):
        raise ValueError(f"start_m must be a finite number, got {start_m!r}") from None
    if not math.isfinite(x0):
        raise ValueError(f"start_m must be a finite number, got {start_m!r}")
    dx = _positive_finite("dx_m", dx_m)
    count = _positive_int("n", n)
    x = x0 + dx * np.arange(count)
    tol = 1e-9 * max(1.0, abs(d[0]), abs(d[-1]))
    if x[0] < d[0] - tol or x[-1] > d[-1] + tol:
        raise ValueError(
            f"grid {x[0]:g} .. {x[-1]:g} m (start_m = {x0:g}, dx_m = {dx:g}, n = {count}) "
            f"is outside the profile's {d[0]:g} .. {d[-1]:g} m"
        )
    return np.interp(x, d, z)


__all__ = [
    "IRI_SPEED_MPS",
    "IRI_BASE_LENGTH_M",
    "IRI_INIT_LENGTH_M",
    "GOLDEN_C",
    "GOLDEN_KT",
    "GOLDEN_KS",
    "GOLDEN_MU",
    "DEFAULT_ALPHA_R",
    "ISO8608_N0",
    "ISO8608_GD_N0_M3",
    "iri",
    "iri_min_points",
    "iri_per_sigma_analytic",
    "iri_per_sigma_monte_carlo",
    "sigma_for_iri",
    "shaped_road_profile",
    "iso8608_gd_n0",
    "iso8608_band_variance",
    "iso8608_profile",
    "load_profile_csv",
    "validate_profile",
    "profile_on_grid",
]
