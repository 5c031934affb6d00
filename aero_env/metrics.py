"""Episode metrics: the spectral performance indexes of eqs. (8)-(11) and RMS / event counts.

Everything here is a pure function of recorded signals of shape ``(N, T)`` (``N`` cars,
``T`` samples at the sampling rate ``fs``, normally the control rate).  All functions
are vectorised over the leading (batch) axes; the time axis is the last one.  Any
leading shape ``(...)`` works (a single car may be passed as shape ``(T,)``).

Performance index (Corno et al., Sec. II-D)
-------------------------------------------
Eq. (8) forms the "approximate frequency response" ``F(f) = G_out(f) / G_in(f)``
from two power spectral densities (PSDs) and eq. (9) integrates ``|F(f)|^2`` over
0-20 Hz.  ``docs/model_notes.md`` (§4.1) records that this can be read in
two ways, both supported and selected by a named ``convention``:

``"H2"`` (default)
    ``F = G_out / G_in`` already estimates ``|H(f)|^2``; ``C = integral of G_out/G_in``.
``"psd_ratio_squared"``
    The literal text: ``C = integral of (G_out/G_in)^2`` (that is ``|H|^4``).

``J_RH`` (eq. 10) and ``J_C`` (eq. 11) divide the index of the active car by that of
the nominal car, which is the passive twin (alpha = 0) driven over the *same* road
realisation; the input PSD ``G_in`` is therefore the same in numerator and
denominator.  For ``J_C`` the input is the road *acceleration*: its PSD is estimated
from the road-acceleration signal itself (second difference of the road height),
not as ``(2 pi f)^4 G_zr`` (biased by Welch leakage, see ``docs/model_notes.md`` §4.3).

Spectral estimation choices (all named parameters, see :func:`welch_psd` and
:func:`performance_index`):

* Welch, Hann window, 50 % overlap, ``detrend="constant"``, one-sided density,
  mean averaging; segment length ``min(round(segment_s * fs), T // 4)`` samples with
  ``segment_s = DEFAULT_SEGMENT_S = 2.0`` s (0.5 Hz resolution; a 10 s episode at
  200 Hz gives 9 averaged segments; shorter episodes get at least 7 segments).
* The f = 0 bin is never used (constant detrending removes the mean, so the DC bin
  holds only leakage and ``G_in`` there can be ~0).  By default
  (``band_edges="hold"``) the integrand is the piecewise-linear interpolant of the
  bin values on ``f > 0``, held constant beyond the outermost used bins, and it is
  integrated exactly over ``[f_lo, f_hi]`` (trapezoid rule); so the gap
  ``[0, f_1]`` below the first positive bin contributes ``F(f_1) * f_1``.
  ``band_edges="bins"`` instead applies the plain trapezoid rule to the positive
  bins with ``f_lo <= f <= f_hi`` only.
* A car whose input PSD is not positive at a bin that contributes to the integral
  (e.g. a perfectly flat road) gets ``NaN`` for that index.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping

import numpy as np
from scipy import signal as _signal
from scipy.integrate import trapezoid as _trapezoid


__all__ = [
    "METRIC_CONVENTIONS",
    "BAND_EDGE_RULES",
    "DEFAULT_SEGMENT_S",
    "MIN_SEGMENT_SAMPLES",
    "PAPER_F_LO_HZ",
    "PAPER_F_HI_HZ",
    "welch_nperseg",
    "welch_psd",
    "road_acceleration",
    "performance_index",
    "road_holding_index",
    "comfort_index",
    "rms",
    "episode_metrics",
]

METRIC_CONVENTIONS: tuple[str, ...] = ("H2", "psd_ratio_squared")
"""Readings of eqs. (8)-(9): integrate ``G_out/G_in`` ("H2") or ``(G_out/G_in)^2``."""

BAND_EDGE_RULES: tuple[str, ...] = ("hold", "bins")
"""How the band ``[f_lo, f_hi]`` is integrated, see :func:`performance_index`."""

DEFAULT_SEGMENT_S: float = 2.0
"""Default Welch segment length [s] (0.5 Hz bin spacing)."""

MIN_SEGMENT_SAMPLES: int = 8
"""Shortest Welch segment accepted [samples]; shorter signals raise ``ValueError``."""

PAPER_F_LO_HZ: float = 0.0
"""Lower band limit of eqs. (10)-(11) [Hz]."""

PAPER_F_HI_HZ: float = 20.0
"""Upper band limit of eqs. (10)-(11) [Hz]."""

REQUIRED_SIGNALS: tuple[str, ...] = (
    "tire_deflection",
    "passive_tire_deflection",
    "chassis_accel",
    "passive_chassis_accel",
    "road_height",
    "alpha_command",
    "power",
)
"""Keys :func:`episode_metrics` needs in its ``signals`` mapping."""


# --------------------------------------------------------------------------- checks
def _check_convention(convention: str) -> None:
    if convention not in METRIC_CONVENTIONS:
        raise ValueError(
            f"convention must be one of {METRIC_CONVENTIONS}, got {convention!r}"
        )


def _check_band_edges(band_edges: str) -> None:
    if band_edges not in BAND_EDGE_RULES:
        raise ValueError(
            f"band_edges must be one of {BAND_EDGE_RULES}, got {band_edges!r}"
        )


def _check_fs(fs: float) -> float:
    fs = float(fs)
    if not (np.isfinite(fs) and fs > 0):
        raise ValueError(f"fs must be a positive finite sampling rate [Hz], got {fs!r}")
    return fs


def _as_signal(x, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim < 1:
        raise ValueError(f"{name} must have a time axis (shape (N, T) or (T,)), got a scalar")
    return arr


def _check_same_shape(**arrays: np.ndarray) -> None:
    items = list(arrays.items())
    name0, a0 = items[0]
    for name, a in items[1:]:
        if a.shape != a0.shape:
            raise ValueError(
                f"shape mismatch: {name} has shape {a.shape} but {name0} has shape {a0.shape}"
            )


# --------------------------------------------------------------------------- spectra
def welch_nperseg(n_samples: int, fs: float, segment_s: float = DEFAULT_SEGMENT_S) -> int:
    """Welch segment length used by :func:`welch_psd`.

    Parameters
    ----------
    n_samples : int
        Signal length ``T`` [samples].
    fs : float
        Sampling rate [Hz].
    segment_s : float, optional
        Requested segment length [s] (default :data:`DEFAULT_SEGMENT_S` = 2 s).

    Returns
    -------
    int
        ``min(round(segment_s * fs), n_samples // 4)``, so that with 50 % overlap
        at least 7 segments are averaged however short the signal.

    Raises
    ------
    ValueError
        If ``segment_s`` or ``fs`` is not positive, or the resulting segment is
        shorter than :data:`MIN_SEGMENT_SAMPLES`.
    """
    fs = _check_fs(fs)
    segment_s = float(segment_s)
    if not (np.isfinite(segment_s) and segment_s > 0):
        raise ValueError(f"segment_s must be a positive finite length [s], got {segment_s!r}")
    nperseg = min(int(round(segment_s * fs)), int(n_samples) // 4)
    if nperseg < MIN_SEGMENT_SAMPLES:
        raise ValueError(
            f"signal too short for a Welch estimate: {n_samples} samples at fs={fs} Hz with "
            f"segment_s={segment_s} gives a {nperseg}-sample segment "
            f"(< MIN_SEGMENT_SAMPLES={MIN_SEGMENT_SAMPLES})"
        )
    return nperseg


def welch_psd(x, fs: float, segment_s: float = DEFAULT_SEGMENT_S, axis: int = -1):
    """One-sided Welch power spectral density.

    Settings: Hann window, segment length :func:`welch_nperseg` (``min(round(segment_s
    * fs), T // 4)`` samples: 2 s by default, i.e. 0.5 Hz bins, 9 segments for a 10 s
    episode), 50 % overlap (``noverlap = nperseg // 2``), ``detrend="constant"`` (the
    mean of every segment is removed), ``scaling="density"`` and mean averaging, no
    zero padding (``nfft = nperseg``).

    Parameters
    ----------
    x : array_like
        Signal(s); time along ``axis``, any other axes are batch axes.
    fs : float
        Sampling rate [Hz].
    segment_s : float, optional
        Requested segment length [s].
    axis : int, optional
        Time axis (default last).

    Returns
    -------
    f : ndarray, shape (nperseg // 2 + 1,)
        Frequencies [Hz], ``0 .. fs/2`` in steps of ``fs / nperseg``.
    Pxx : ndarray
        PSD [unit^2 / Hz], shape of ``x`` with the time axis replaced by ``f``.
        ``integral of Pxx df`` approximates the variance of ``x``.
    """
    fs = _check_fs(fs)
    x = np.moveaxis(_as_signal(x, "x"), axis, -1)
    nperseg = welch_nperseg(x.shape[-1], fs, segment_s)
    step = nperseg - nperseg // 2
    n_seg = (x.shape[-1] - nperseg) // step + 1
    seg = np.lib.stride_tricks.sliding_window_view(x, nperseg, axis=-1)[..., :(n_seg - 1) * step + 1:step, :]
    win = _hann(nperseg)
    spec = np.fft.rfft((seg - seg.mean(axis=-1, keepdims=True)) * win, axis=-1)
    pxx = (spec.real * spec.real + spec.imag * spec.imag) * (1.0 / (fs * np.dot(win, win)))
    pxx[..., 1:(nperseg + 1) // 2] *= 2.0  # one-sided: every bin but DC (and Nyquist for an even nperseg)
    return np.fft.rfftfreq(nperseg, 1.0 / fs), np.moveaxis(pxx.mean(axis=-2), -1, axis)


@functools.lru_cache(maxsize=16)
def _hann(n: int) -> np.ndarray:
    """The periodic Hann window of ``n`` samples (``scipy.signal.get_window("hann", n)``), read-only."""
    w = _signal.get_window("hann", n)
    w.flags.writeable = False
    return w


def road_acceleration(road_height, fs: float) -> np.ndarray:
    """Road vertical acceleration by a central second difference.

    ``a[..., k-1] = (z_r[k+1] - 2 z_r[k] + z_r[k-1]) * fs^2`` for ``k = 1 .. T-2``.

    Parameters
    ----------
    road_height : array_like, shape (..., T)
        Road height under the tyre [m], sampled at ``fs``.
    fs : float
        Sampling rate [Hz].

    Returns
    -------
    ndarray, shape (..., T - 2)
        Road acceleration [m/s^2].  Sample ``j`` belongs to time sample ``j + 1`` of
        the input (the stencil is centred, so there is no delay): align another
        signal ``y`` with it as ``y[..., 1:-1]``.  Its frequency response is
        ``(2 fs sin(pi f / fs))^2``, i.e. ``(2 pi f)^2`` times
        ``sinc^2(f / fs)`` (-3.3 % at 20 Hz for fs = 200 Hz).
    """
    fs = _check_fs(fs)
    z = _as_signal(road_height, "road_height")
    if z.shape[-1] < 3:
        raise ValueError(f"road_height needs at least 3 samples, got shape {z.shape}")
    return (z[..., 2:] - 2.0 * z[..., 1:-1] + z[..., :-2]) * fs**2


def _interp_last(fq: float, fx: np.ndarray, g: np.ndarray):
    """Linear interpolation of ``g(..., K)`` at ``fq``, held constant outside ``fx``.

    Returns the value (shape ``g.shape[:-1]``) and the two bin indices used.
    """
    k = fx.size
    i1 = int(np.clip(np.searchsorted(fx, fq), 1, k - 1))
    i0 = i1 - 1
    w = float(np.clip((fq - fx[i0]) / (fx[i1] - fx[i0]), 0.0, 1.0))
    return (1.0 - w) * g[..., i0] + w * g[..., i1], (i0, i1)


def _band_integral(f, g_out, g_in, f_lo, f_hi, convention, band_edges):
    """Integral over ``[f_lo, f_hi]`` of ``g_out/g_in`` or its square; see performance_index."""
    _check_convention(convention)
    _check_band_edges(band_edges)
    f_lo = float(f_lo)
    f_hi = float(f_hi)
    nyquist = float(f[-1])
    if not (np.isfinite(f_lo) and np.isfinite(f_hi) and 0.0 <= f_lo < f_hi <= nyquist):
        raise ValueError(
            f"need 0 <= f_lo < f_hi <= fs/2 = {nyquist} Hz, got f_lo={f_lo}, f_hi={f_hi}"
        )
    pos = f > 0.0  # the DC bin is never used
    fx = f[pos]
    gi = g_in[..., pos]
    go = g_out[..., pos]
    if fx.size < 2:
        raise ValueError("Welch estimate has fewer than two positive-frequency bins")
    ratio = np.divide(go, gi, out=np.full(np.broadcast_shapes(go.shape, gi.shape), np.nan),
                      where=gi > 0.0)
    integrand = ratio if convention == "H2" else ratio**2

    if band_edges == "hold":
        inner = np.flatnonzero((fx > f_lo) & (fx < f_hi))
        v_lo, used_lo = _interp_last(f_lo, fx, integrand)
        v_hi, used_hi = _interp_last(f_hi, fx, integrand)
        nodes = np.concatenate(([f_lo], fx[inner], [f_hi]))
        values = np.concatenate(
            (v_lo[..., None], integrand[..., inner], v_hi[..., None]), axis=-1
        )
        used = np.unique(np.concatenate((inner, used_lo, used_hi)))
    else:
        used = np.flatnonzero((fx >= f_lo) & (fx <= f_hi))
        if used.size < 2:
            raise ValueError(
                f"band [{f_lo}, {f_hi}] Hz holds fewer than two positive Welch bins "
                f"(bin spacing {fx[0]} Hz); widen it or use band_edges='hold'"
            )
        nodes = fx[used]
        values = integrand[..., used]
    # Interpolation weights can be exactly zero on a bin; a non-positive input PSD on
    # any bin that takes part still makes the index undefined for that car.
    bad = np.any(~(gi[..., used] > 0.0), axis=-1)
    result = _trapezoid(np.where(bad[..., None], 0.0, values), nodes, axis=-1)
    return np.where(bad, np.nan, result)


def performance_index(
    out,
    inp,
    fs: float,
    f_lo: float = PAPER_F_LO_HZ,
    f_hi: float = PAPER_F_HI_HZ,
    convention: str = "H2",
    *,
    segment_s: float = DEFAULT_SEGMENT_S,
    band_edges: str = "hold",
) -> np.ndarray:
    """Spectral performance index ``C(F, f_lo, f_hi)`` of eq. (9), ``F = G_out/G_in`` (eq. 8).

    Parameters
    ----------
    out, inp : array_like, shape (..., T)
        Output and input signals sampled at ``fs``, same shape.  Their PSDs
        ``G_out``, ``G_in`` are :func:`welch_psd` estimates with identical settings.
    fs : float
        Sampling rate [Hz].
    f_lo, f_hi : float, optional
        Band [Hz], ``0 <= f_lo < f_hi <= fs/2`` (paper: 0 and 20 Hz).
    convention : {"H2", "psd_ratio_squared"}, optional
        ``"H2"`` (default): integrate ``G_out/G_in`` (an estimate of ``|H(f)|^2``).
        ``"psd_ratio_squared"``: integrate ``(G_out/G_in)^2`` (the literal eq. 9).
    segment_s : float, optional
        Welch segment length [s], see :func:`welch_nperseg`.
    band_edges : {"hold", "bins"}, optional
        The DC bin is never used (constant detrending leaves only leakage there, and
        ``G_in`` can be ~0).  ``"hold"`` (default): integrate, by the trapezoid rule,
        the piecewise-linear interpolant of the positive-frequency bin values over
        exactly ``[f_lo, f_hi]``, holding it constant beyond the outermost bins (the
        gap below the first positive bin ``f_1`` contributes ``F(f_1) (f_1 - f_lo)``
        when ``f_lo < f_1``).  ``"bins"``: plain trapezoid rule over the positive
        bins with ``f_lo <= f <= f_hi``.

    Returns
    -------
    ndarray, shape (...)
        The index per car.  ``NaN`` where ``G_in`` is not positive on a bin that
        takes part in the integral (e.g. zero input).  Units: ``[out/inp]^2 Hz``
        ("H2") or ``[out/inp]^4 Hz``; only ratios of indexes are meaningful.

    Raises
    ------
    ValueError
        Unknown ``convention`` or ``band_edges``, shape mismatch between ``out`` and
        ``inp``, invalid band, or a signal too short for Welch.
    """
    _check_convention(convention)
    _check_band_edges(band_edges)
    out = _as_signal(out, "out")
    inp = _as_signal(inp, "inp")
    _check_same_shape(out=out, inp=inp)
    f, g_out = welch_psd(out, fs, segment_s)
    _, g_in = welch_psd(inp, fs, segment_s)
    return _band_integral(f, g_out, g_in, f_lo, f_hi, convention, band_edges)


def _index_ratio(active, passive, inp, fs, f_lo, f_hi, convention, segment_s, band_edges):
    f, g = welch_psd(np.stack((inp, active, passive)), fs, segment_s)  # (one batch: the same bins)
    c = _band_integral(f, g[1:], g[0], f_lo, f_hi, convention, band_edges)
    c_act, c_pas = c[0], c[1]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(c_pas > 0.0, c_act / np.where(c_pas > 0.0, c_pas, 1.0), np.nan)


def road_holding_index(
    tire_deflection,
    passive_tire_deflection,
    road_height,
    fs: float,
    convention: str = "H2",
    *,
    f_lo: float = PAPER_F_LO_HZ,
    f_hi: float = PAPER_F_HI_HZ,
    segment_s: float = DEFAULT_SEGMENT_S,
    band_edges: str = "hold",
) -> np.ndarray:
    """Road-holding index ``J_RH`` of eq. (10).

    ``J_RH = C(F_zdef, 0, 20) / C(F_zdef^nom, 0, 20)`` with ``F = G_zdef / G_zr``; the
    nominal car is the passive twin on the same road, so both use the same ``G_zr``.
    ``J_RH < 1`` is an improvement.

    Parameters
    ----------
    tire_deflection, passive_tire_deflection : array_like, shape (..., T)
        Tyre deflection ``z_t - z_r`` [m] of the active car and of its passive twin.
    road_height : array_like, shape (..., T)
        Road height ``z_r`` [m] under the tyre.
    fs : float
        Sampling rate [Hz].
    convention : {"H2", "psd_ratio_squared"}, optional
        See :func:`performance_index`.
    f_lo, f_hi, segment_s, band_edges
        See :func:`performance_index`.

    Returns
    -------
    ndarray, shape (...)
        ``J_RH`` per car (``NaN`` if the nominal index is zero or undefined).
    """
    _check_convention(convention)
    _check_band_edges(band_edges)
    act = _as_signal(tire_deflection, "tire_deflection")
    pas = _as_signal(passive_tire_deflection, "passive_tire_deflection")
    road = _as_signal(road_height, "road_height")
    _check_same_shape(tire_deflection=act, passive_tire_deflection=pas, road_height=road)
    return _index_ratio(act, pas, road, fs, f_lo, f_hi, convention, segment_s, band_edges)


def comfort_index(
    chassis_accel,
    passive_chassis_accel,
    road_height,
    fs: float,
    convention: str = "H2",
    *,
    f_lo: float = PAPER_F_LO_HZ,
    f_hi: float = PAPER_F_HI_HZ,
    segment_s: float = DEFAULT_SEGMENT_S,
    band_edges: str = "hold",
) -> np.ndarray:
    """Comfort index ``J_C`` of eq. (11).

    ``J_C = C(F_c, 0, 20) / C(F_c^nom, 0, 20)`` with ``F_c = G_zc / G_ar``, where
    ``G_ar`` is the Welch PSD of the road-acceleration *signal*
    (:func:`road_acceleration`, central second difference times ``fs^2``), not
    ``(2 pi f)^4 G_zr``.  Alignment: the second difference has ``T - 2`` samples
    centred on input samples ``1 .. T-2``, so both chassis accelerations are trimmed
    to ``[..., 1:-1]`` before their PSDs are taken.  ``J_C < 1`` is an improvement.

    Parameters
    ----------
    chassis_accel, passive_chassis_accel : array_like, shape (..., T)
        Chassis vertical acceleration [m/s^2] of the active car and its passive twin.
    road_height : array_like, shape (..., T)
        Road height [m] under the tyre.
    fs : float
        Sampling rate [Hz].
    convention : {"H2", "psd_ratio_squared"}, optional
        See :func:`performance_index`.
    f_lo, f_hi, segment_s, band_edges
        See :func:`performance_index`.

    Returns
    -------
    ndarray, shape (...)
        ``J_C`` per car (``NaN`` if the nominal index is zero or undefined).
    """
    _check_convention(convention)
    _check_band_edges(band_edges)
    act = _as_signal(chassis_accel, "chassis_accel")
    pas = _as_signal(passive_chassis_accel, "passive_chassis_accel")
    road = _as_signal(road_height, "road_height")
    _check_same_shape(chassis_accel=act, passive_chassis_accel=pas, road_height=road)
    a_road = road_acceleration(road, fs)
    return _index_ratio(
        act[..., 1:-1], pas[..., 1:-1], a_road, fs, f_lo, f_hi, convention, segment_s, band_edges
    )


def rms(x, axis: int = -1) -> np.ndarray:
    """Root mean square about zero, ``sqrt(mean(x^2))`` (the mean is *not* removed).

    Parameters
    ----------
    x : array_like
        Signal(s).
    axis : int, optional
        Time axis (default last).

    Returns
    -------
    ndarray
    """
    x = np.asarray(x, dtype=float)
    return np.sqrt(np.mean(np.square(x), axis=axis))


def _per_car_param(value, batch_shape: tuple[int, ...], name: str) -> np.ndarray:
    """Scalar or per-car parameter, returned broadcastable against ``(..., T)``."""
    arr = np.asarray(value, dtype=float)
    try:
        arr = np.broadcast_to(arr, batch_shape)
    except ValueError:
        raise ValueError(
            f"{name} must be a scalar or have the batch shape {batch_shape}, "
            f"got shape {arr.shape}"
        ) from None
    return arr[..., None]


def episode_metrics(
    signals: Mapping[str, np.ndarray],
    fs: float,
    static_tire_compression,
    alpha_limit,
    convention: str = "H2",
    *,
    f_lo: float = PAPER_F_LO_HZ,
    f_hi: float = PAPER_F_HI_HZ,
    segment_s: float = DEFAULT_SEGMENT_S,
    band_edges: str = "hold",
) -> dict[str, np.ndarray | str]:
    """All per-car metrics of one recorded episode.

    Parameters
    ----------
    signals : mapping of str to array_like, each shape (..., T)
        Must contain (same shape for all): ``tire_deflection`` and
        ``passive_tire_deflection`` (``z_t - z_r`` [m]), ``chassis_accel`` and
        ``passive_chassis_accel`` [m/s^2], ``road_height`` [m], ``alpha_command``
        (airfoil angle command after saturation [rad]) and ``power`` (actuator
        mechanical power [W]).  Other keys (e.g. ``alpha``) are ignored.  All
        signals are deviations from static equilibrium.
    fs : float
        Sampling rate of the records [Hz] (the control rate).
    static_tire_compression : float or array_like, shape (...)
        Static tyre compression ``(M + m) g / k_t`` [m]; scalar or per car.
    alpha_limit : float or array_like, shape (...)
        Saturation limit of ``|alpha_command|`` [rad]; scalar or per car.
    convention : {"H2", "psd_ratio_squared"}, optional
        Reading of eqs. (8)-(9) used for ``J_RH`` and ``J_C``.
    f_lo, f_hi, segment_s, band_edges
        See :func:`performance_index` (defaults: the paper's 0-20 Hz band).

    Returns
    -------
    dict
        Per-car ``float64`` arrays of shape ``(...)``:

        ``J_RH``, ``J_C``
            Eqs. (10), (11), nominal = passive twin; < 1 is better.
        ``road_holding_improvement_pct``, ``comfort_improvement_pct``
            ``100 (1 - J)``: positive = improvement (sign of Tables II-VII).
        ``power_rms_w``, ``tire_deflection_rms_m``, ``passive_tire_deflection_rms_m``,
        ``chassis_accel_rms_mps2``, ``passive_chassis_accel_rms_mps2``, ``road_height_rms_m``
            Root mean square about **zero** (the signals are deviations from static
            equilibrium; the mean is not removed).
        ``alpha_saturation_fraction``
            Fraction of samples with ``|alpha_command| >= alpha_limit (1 - 1e-9)``.
        ``wheel_liftoff_fraction``, ``passive_wheel_liftoff_fraction``
            Fraction of samples with ``tire_deflection >= static_tire_compression``
            (tyre force at or below zero).

        and ``metric_convention``: the ``convention`` string (a ``str``, not an array).

    Raises
    ------
    KeyError
        If a required signal is missing (the message lists all missing keys).
    ValueError
        Unknown ``convention``, shape mismatch (naming the arrays), bad
        ``static_tire_compression`` / ``alpha_limit`` shape, or too short a record.
    """
    _check_convention(convention)
    _check_band_edges(band_edges)
    missing = [k for k in REQUIRED_SIGNALS if k not in signals]
    if missing:
        raise KeyError(f"episode_metrics: signals is missing {missing}")
    s = {k: _as_signal(signals[k], k) for k in REQUIRED_SIGNALS}
    _check_same_shape(**s)
    batch = s["tire_deflection"].shape[:-1]

    j_rh = road_holding_index(
        s["tire_deflection"], s["passive_tire_deflection"], s["road_height"], fs, convention,
        f_lo=f_lo, f_hi=f_hi, segment_s=segment_s, band_edges=band_edges,
    )
    j_c = comfort_index(
        s["chassis_accel"], s["passive_chassis_accel"], s["road_height"], fs, convention,
        f_lo=f_lo, f_hi=f_hi, segment_s=segment_s, band_edges=band_edges,
    )
    static = _per_car_param(static_tire_compression, batch, "static_tire_compression")
    limit = _per_car_param(alpha_limit, batch, "alpha_limit")
    if np.any(~(limit > 0)):
        raise ValueError(f"alpha_limit must be positive, got {alpha_limit!r}")

    saturated = np.abs(s["alpha_command"]) >= limit * (1.0 - 1e-9)
    return {
        "J_RH": j_rh,
        "J_C": j_c,
        "road_holding_improvement_pct": 100.0 * (1.0 - j_rh),
        "comfort_improvement_pct": 100.0 * (1.0 - j_c),
        "power_rms_w": rms(s["power"]),
        "tire_deflection_rms_m": rms(s["tire_deflection"]),
        "passive_tire_deflection_rms_m": rms(s["passive_tire_deflection"]),
        "chassis_accel_rms_mps2": rms(s["chassis_accel"]),
        "passive_chassis_accel_rms_mps2": rms(s["passive_chassis_accel"]),
        "road_height_rms_m": rms(s["road_height"]),
        "alpha_saturation_fraction": np.mean(saturated, axis=-1),
        "wheel_liftoff_fraction": np.mean(s["tire_deflection"] >= static, axis=-1),
        "passive_wheel_liftoff_fraction": np.mean(
            s["passive_tire_deflection"] >= static, axis=-1
        ),
        "metric_convention": convention,
    }
