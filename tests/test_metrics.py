"""Tests of aero_env.metrics (spectral indexes of eqs. 8-11 and episode metrics)."""

from __future__ import annotations


import numpy as np
import pytest
from scipy import signal

from aero_env.metrics import (
    METRIC_CONVENTIONS,
    comfort_index,
    episode_metrics,
    performance_index,
    road_acceleration,
    road_holding_index,
    welch_nperseg,
    welch_psd,
)

FS = 200.0


def _resonance(fn=10.0, zeta=0.15, fs=FS):
    """2nd-order low-pass resonance at fn, bilinear-discretised at fs."""
    wn = 2 * np.pi * fn
    return signal.bilinear([wn**2], [1.0, 2 * zeta * wn, wn**2], fs)


def _episode(n=3, t=2000, seed=0):
    """Road, passive twin and active car from two linear filters (a cheap stand-in)."""
    rng = np.random.default_rng(seed)
    bu, au = signal.butter(1, 2.0, fs=FS)
    road = signal.lfilter(bu, au, rng.standard_normal((n, t)), axis=-1) * 1e-3
    b, a = _resonance(12.0, 0.2)
    passive_def = signal.lfilter(b, a, road, axis=-1) - road
    passive_acc = signal.lfilter(*_resonance(1.5, 0.3), road, axis=-1) * 50.0
    return rng, road, passive_def, passive_acc


# ---------------------------------------------------------------- Welch settings
def test_welch_segment_length_and_resolution():
    # 10 s at 200 Hz -> 2 s segments (0.5 Hz bins); 3 s -> T // 4 = 150 samples
    assert welch_nperseg(2000, FS) == 400
    assert welch_nperseg(600, FS) == 150
    f, p = welch_psd(np.zeros((2, 2000)), FS)
    assert f[1] == pytest.approx(0.5) and f[-1] == pytest.approx(100.0)
    assert p.shape == (2, 201)
    with pytest.raises(ValueError, match="too short"):
        welch_nperseg(20, FS)


def test_welch_psd_integrates_to_variance():
    x = np.random.default_rng(1).standard_normal((2, 40000)) * 3.0
    f, p = welch_psd(x, FS)
    np.testing.assert_allclose(np.trapezoid(p, f, axis=-1), 9.0, rtol=0.03)


@pytest.mark.parametrize("shape, axis", [((2000,), -1), ((3, 2000), -1), ((2, 3, 1998), -1), ((604, 2), 0),
                                         ((5, 2001), 1)])
def test_welch_psd_is_scipy_welch(shape, axis):
    # the one-FFT estimate equals scipy.signal.welch with the documented settings to round-off, for
    # even and odd segments (604 samples: T // 4 = 151), any batch shape and time axis
    x = np.random.default_rng(7).standard_normal(shape) * 2.5 + 0.3
    n = x.shape[axis]
    nperseg = welch_nperseg(n, FS)
    f_ref, p_ref = signal.welch(x, fs=FS, window="hann", nperseg=nperseg, noverlap=nperseg // 2, nfft=nperseg,
                                detrend="constant", return_onesided=True, scaling="density", axis=axis,
                                average="mean")
    f, p = welch_psd(x, FS, axis=axis)
    np.testing.assert_array_equal(f, f_ref)
    assert p.shape == p_ref.shape
    np.testing.assert_allclose(p, p_ref, rtol=1e-12, atol=1e-15 * np.abs(p_ref).max())


# ---------------------------------------------------------------- J_RH identities
def test_passive_against_itself_is_exactly_one():
    _, road, pdef, pacc = _episode()
    for conv in METRIC_CONVENTIONS:
        assert np.all(road_holding_index(pdef, pdef, road, FS, conv) == 1.0)
        assert np.all(comfort_index(pacc, pacc, road, FS, conv) == 1.0)


@pytest.mark.parametrize("conv, expected", [("H2", 1.21), ("psd_ratio_squared", 1.4641)])
def test_scaled_tire_deflection(conv, expected):
    _, road, pdef, pacc = _episode()
    np.testing.assert_allclose(road_holding_index(1.1 * pdef, pdef, road, FS, conv), expected,
                               rtol=1e-12)
    np.testing.assert_allclose(comfort_index(1.1 * pacc, pacc, road, FS, conv), expected,
                               rtol=1e-12)


def test_unit_ratio_integrates_band_width():
    # out == inp -> F == 1 on every bin: "hold" integrates exactly [f_lo, f_hi],
    # "bins" starts at the first positive bin (0.5 Hz) and stops at the last bin <= f_hi.
    u = np.random.default_rng(2).standard_normal((2, 2000))
    np.testing.assert_allclose(performance_index(u, u, FS, 0.0, 20.0), 20.0, rtol=1e-12)
    np.testing.assert_allclose(performance_index(u, u, FS, 0.3, 19.7), 19.4, rtol=1e-12)
    np.testing.assert_allclose(performance_index(u, u, FS, 0.0, 20.0, band_edges="bins"),
                               19.5, rtol=1e-12)
    np.testing.assert_allclose(performance_index(u, u, FS, 0.3, 19.7, band_edges="bins"),
                               19.0, rtol=1e-12)


def test_zero_input_gives_nan_per_car():
    u = np.random.default_rng(3).standard_normal((2, 2000))
    u[1] = 0.0
    c = performance_index(u, u, FS)
    assert c[0] == pytest.approx(20.0) and np.isnan(c[1])


# ---------------------------------------------------------------- known LTI system
@pytest.mark.parametrize("colored", [False, True])
def test_performance_index_matches_h2_of_known_filter(colored):
    b, a = _resonance(10.0, 0.15)
    rng = np.random.default_rng(4)
    u = rng.standard_normal((4, 40000))  # 200 s per car
    if colored:
        u = signal.lfilter(*signal.butter(1, 2.0, fs=FS), u, axis=-1)
    y = signal.lfilter(b, a, u, axis=-1)
    fg = np.linspace(0.0, 20.0, 20001)
    _, h = signal.freqz(b, a, worN=fg, fs=FS)
    ref2 = np.trapezoid(np.abs(h) ** 2, fg)
    ref4 = np.trapezoid(np.abs(h) ** 4, fg)
    assert ref2 > 5.0  # the resonance dominates: a wrong band or scaling shows
    np.testing.assert_allclose(performance_index(y, u, FS, 0, 20, "H2"), ref2, rtol=0.02)
    # the literal reading estimates the integral of |H|^4 (Welch smoothing biases it low)
    np.testing.assert_allclose(performance_index(y, u, FS, 0, 20, "psd_ratio_squared"), ref4,
                               rtol=0.06)


# ---------------------------------------------------------------- policies
def test_worse_policy_gets_j_rh_above_one_and_better_below():
    rng, road, pdef, pacc = _episode()
    b, a = _resonance(12.0, 0.1)
    worse = pdef + 0.5 * signal.lfilter(b, a, pdef, axis=-1)  # amplifies wheel hop
    j_worse = road_holding_index(worse, pdef, road, FS)
    assert np.all(j_worse > 1.2)
    j_better = road_holding_index(0.8 * pdef, pdef, road, FS)
    np.testing.assert_allclose(j_better, 0.64, rtol=1e-12)

    sig = dict(tire_deflection=worse, passive_tire_deflection=pdef, chassis_accel=pacc,
               passive_chassis_accel=pacc, road_height=road,
               alpha_command=np.zeros_like(road), power=np.zeros_like(road))
    m = episode_metrics(sig, FS, 0.017, 0.26)
    assert np.all(m["road_holding_improvement_pct"] < -20.0)
    np.testing.assert_allclose(m["road_holding_improvement_pct"], 100 * (1 - j_worse))
    np.testing.assert_array_equal(m["J_C"], 1.0)
    np.testing.assert_array_equal(m["comfort_improvement_pct"], 0.0)


def test_episode_metrics_hand_built_counts():
    n, t = 2, 400
    _, road, pdef, pacc = _episode(n, t, seed=5)
    static = 0.017
    assert np.max(np.abs(pdef)) < 0.3 * static  # the random part never lifts off
    limit = np.deg2rad(15.0)
    alpha = np.zeros((n, t))
    alpha[0, :10] = limit            # saturated
    alpha[0, 10:15] = -limit         # saturated (|alpha|)
    alpha[0, 15:18] = 0.999 * limit  # not saturated
    alpha[1, 100:140] = limit * (1 - 1e-12)  # within the 1e-9 tolerance: saturated
    tdef = np.zeros((n, t))
    tdef[0, :7] = static             # exactly at lift-off: counts
    tdef[0, 7:9] = 2 * static        # counts
    tdef[0, 9:12] = 0.99 * static    # not lifted off
    tdef[1, :] = -0.001
    ptdef = pdef.copy()
    ptdef[1, 50:70] = 1.5 * static   # 20 samples
    power = np.zeros((n, t))
    power[0] = 3.0                   # RMS about zero is 3 (its std is 0)
    power[1, ::2], power[1, 1::2] = 2.0, -2.0
    sig = dict(tire_deflection=tdef, passive_tire_deflection=ptdef,
               chassis_accel=pacc, passive_chassis_accel=pacc, road_height=road,
               alpha_command=alpha, power=power, alpha=alpha)
    m = episode_metrics(sig, FS, np.array([static, static]), limit, convention="H2")
    np.testing.assert_array_equal(m["alpha_saturation_fraction"], [15 / t, 40 / t])
    np.testing.assert_array_equal(m["wheel_liftoff_fraction"], [9 / t, 0.0])
    np.testing.assert_array_equal(m["passive_wheel_liftoff_fraction"], [0.0, 20 / t])
    np.testing.assert_allclose(m["power_rms_w"], [3.0, 2.0], rtol=1e-14)
    np.testing.assert_allclose(m["tire_deflection_rms_m"],
                               [np.sqrt((7 + 2 * 2.0**2 + 3 * 0.99**2) / t) * static, 0.001])
    np.testing.assert_allclose(m["road_height_rms_m"], np.sqrt(np.mean(road**2, axis=-1)))
    np.testing.assert_array_equal(m["J_C"], [1.0, 1.0])
    assert np.all(np.isfinite(m["J_RH"]))
    assert m["metric_convention"] == "H2"
    for key in ("J_RH", "J_C", "road_holding_improvement_pct", "comfort_improvement_pct",
                "chassis_accel_rms_mps2", "passive_tire_deflection_rms_m",
                "passive_chassis_accel_rms_mps2"):
        assert m[key].shape == (n,)


def test_episode_metrics_exact_liftoff_counts():
    n, t = 1, 400
    _, road, pdef, pacc = _episode(n, t, seed=6)
    static = 0.02
    tdef = np.full((n, t), -0.005)
    tdef[0, [3, 50, 51, 399]] = static          # 4 samples exactly at the threshold
    tdef[0, [100, 101, 102]] = 0.03             # 3 above
    tdef[0, [200, 201]] = static - 1e-9         # 2 just below: not counted
    ptdef = np.full((n, t), -0.005)
    ptdef[0, :25] = 0.05                        # 25 samples
    sig = dict(tire_deflection=tdef, passive_tire_deflection=ptdef, chassis_accel=pacc,
               passive_chassis_accel=pacc, road_height=road,
               alpha_command=np.zeros((n, t)), power=np.zeros((n, t)))
    m = episode_metrics(sig, FS, static, 0.26)
    assert m["wheel_liftoff_fraction"][0] == 7 / 400
    assert m["passive_wheel_liftoff_fraction"][0] == 25 / 400
    np.testing.assert_allclose(m["tire_deflection_rms_m"], np.sqrt(np.mean(tdef**2)))


# ---------------------------------------------------------------- road acceleration
def test_road_acceleration_alignment():
    t = np.arange(50) / FS
    np.testing.assert_allclose(road_acceleration(0.5 * 3.0 * t**2, FS), 3.0, rtol=1e-9)
    f0 = 5.0
    z = np.sin(2 * np.pi * f0 * t)
    acc = road_acceleration(z, FS)
    assert acc.shape == (48,)
    # centred stencil: sample j is time sample j+1, gain (2 fs sin(pi f0/fs))^2
    gain = (2 * FS * np.sin(np.pi * f0 / FS)) ** 2
    np.testing.assert_allclose(acc, -gain * z[1:-1], atol=1e-9)


def test_comfort_index_uses_road_acceleration_signal():
    # A car whose chassis acceleration *is* the road acceleration has F_c == 1; the
    # passive twin with twice that has F_c == 4: J_C must be 1/4 (any other input
    # PSD, e.g. (2 pi f)^4 G_zr, or a misalignment in length, breaks the exact ratio).
    _, road, _, _ = _episode(2, 2000, seed=7)
    acc = np.zeros_like(road)
    acc[:, 1:-1] = road_acceleration(road, FS)
    np.testing.assert_allclose(comfort_index(acc, 2 * acc, road, FS), 0.25, rtol=1e-12)
    np.testing.assert_allclose(performance_index(acc[:, 1:-1], road_acceleration(road, FS),
                                                 FS), 20.0, rtol=1e-12)


# ---------------------------------------------------------------- errors
def test_unknown_convention_raises_with_name():
    _, road, pdef, pacc = _episode(1, 400)
    with pytest.raises(ValueError, match="convention.*'H3'"):
        performance_index(pdef, road, FS, convention="H3")
    with pytest.raises(ValueError, match="convention"):
        road_holding_index(pdef, pdef, road, FS, convention="psd_ratio")
    with pytest.raises(ValueError, match="convention"):
        comfort_index(pacc, pacc, road, FS, convention="h2")
    sig = dict(tire_deflection=pdef, passive_tire_deflection=pdef, chassis_accel=pacc,
               passive_chassis_accel=pacc, road_height=road,
               alpha_command=np.zeros_like(road), power=np.zeros_like(road))
    with pytest.raises(ValueError, match="convention"):
        episode_metrics(sig, FS, 0.017, 0.26, convention="literal")


def test_shape_mismatch_names_arrays():
    _, road, pdef, pacc = _episode(2, 400)
    with pytest.raises(ValueError, match="passive_tire_deflection"):
        road_holding_index(pdef, pdef[:, :-1], road, FS)
    with pytest.raises(ValueError, match="road_height"):
        comfort_index(pacc, pacc, road[:1], FS)
    with pytest.raises(ValueError, match="inp"):
        performance_index(pdef, road[:, :300], FS)
    sig = dict(tire_deflection=pdef, passive_tire_deflection=pdef, chassis_accel=pacc,
               passive_chassis_accel=pacc, road_height=road,
               alpha_command=np.zeros((2, 399)), power=np.zeros_like(road))
    with pytest.raises(ValueError, match="alpha_command"):
        episode_metrics(sig, FS, 0.017, 0.26)
    sig["alpha_command"] = np.zeros_like(road)
    with pytest.raises(ValueError, match="static_tire_compression"):
        episode_metrics(sig, FS, np.array([0.01, 0.02, 0.03]), 0.26)
    del sig["power"]
    with pytest.raises(KeyError, match="power"):
        episode_metrics(sig, FS, 0.017, 0.26)
