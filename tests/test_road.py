"""Tests of aero_env.road: IRI (ASTM E1926), eq. (6) calibration, ISO 8608, profiles."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import integrate, linalg, signal

from aero_env.params import ISO8608_CLASSES
from aero_env.road import (
    iri,
    iri_min_points,
    iri_per_sigma_analytic,
    iri_per_sigma_monte_carlo,
    iso8608_band_variance,
    iso8608_gd_n0,
    iso8608_profile,
    load_profile_csv,
    profile_on_grid,
    shaped_road_profile,
    sigma_for_iri,
    validate_profile,
)

# Golden car written out again here (ASTM E1926), independently of the module.
C_MS, KT_MS, KS_MS, MU = 6.0, 653.0, 63.3, 0.15
V_IRI = 80.0 / 3.6  # m/s
BASE = 0.25  # m


def _suspension_velocity_per_elevation(omega: float) -> complex:
    """(dz_u/dt - dz_s/dt) / y at angular frequency omega [rad/s] for the golden car."""
    s = 1j * omega
    m = np.array(
        [[s * s + C_MS * s + KS_MS, -(C_MS * s + KS_MS)],
         [-(C_MS * s + KS_MS), MU * s * s + C_MS * s + KS_MS + KT_MS]]
    )
    zs, zu = np.linalg.solve(m, np.array([0.0, KT_MS]))
    return s * (zu - zs)


def _reference_iri_loop(y: np.ndarray, dx: float) -> float:
    """ASTM E1926 recursion written literally, one sample at a time."""
    a = np.array([[0, 1, 0, 0], [-KS_MS, -C_MS, KS_MS, C_MS], [0, 0, 0, 1],
                  [KS_MS / MU, C_MS / MU, -(KT_MS + KS_MS) / MU, -C_MS / MU]], dtype=float)
    b = np.array([0, 0, 0, KT_MS / MU])
    st = linalg.expm(a * dx / V_IRI)
    pr = np.linalg.solve(a, (st - np.eye(4)) @ b)
    k = max(1, round(BASE / dx))
    i11 = round(11.0 / dx)
    s0 = (y[i11] - y[0]) / (i11 * dx)
    z = np.array([s0, 0.0, s0, 0.0])
    total = 0.0
    count = 0
    for j in range(len(y) - k):
        slope = (y[j + k] - y[j]) / (k * dx)
        z = st @ z + pr * slope
        total += abs(z[2] - z[0])
        count += 1
    return 1000.0 * total / count


# --------------------------------------------------------------------------- IRI
@pytest.mark.parametrize("dx", [0.25, 0.05, 0.01])
def test_iri_matches_literal_astm_recursion(dx):
    rng = np.random.default_rng(7)
    n = int(round(40.0 / dx)) + 1
    y = np.cumsum(rng.standard_normal(n)) * 1e-3 * math.sqrt(dx) + 0.02 * dx * np.arange(n)
    ref = _reference_iri_loop(y, dx)
    assert ref > 0.1
    assert iri(y, dx) == pytest.approx(ref, rel=1e-9)


def test_iri_batch_equals_rows():
    rng = np.random.default_rng(1)
    y = shaped_road_profile(0.005, 0.15, 0.1, 3000, rng)
    batch = np.stack([y, 2.0 * y, y[::-1]])
    out = iri(batch, 0.1)
    assert out.shape == (3,)
    np.testing.assert_allclose(out, [iri(y, 0.1), 2.0 * iri(y, 0.1), iri(y[::-1], 0.1)], rtol=1e-12)


@pytest.mark.parametrize("wavelength", [1.0, 2.0, 5.0, 20.0])
def test_iri_sinusoid_closed_form(wavelength):
    dx, amp, length = 0.05, 0.002, 2000.0
    x = np.arange(int(round(length / dx)) + 1) * dx
    y = amp * np.sin(2.0 * np.pi * x / wavelength)
    omega = 2.0 * np.pi * V_IRI / wavelength
    # moving average of a sinusoid: gain sinc(B/L); mean |A sin| = 2A/pi; m/m -> m/km
    expected = (1000.0 * 2.0 / np.pi * amp * abs(_suspension_velocity_per_elevation(omega))
                * abs(np.sinc(BASE / wavelength)) / V_IRI)
    assert iri(y, dx) == pytest.approx(expected, rel=0.01)


def test_flat_and_tilted_roads_have_zero_iri():
    dx = 0.1
    n = 1000
    assert iri(np.zeros(n), dx) == 0.0
    assert iri(np.full(n, 3.0), dx) == 0.0
    # constant grade: the 11 m initialisation puts the car in steady state
    assert iri(0.05 * dx * np.arange(n), dx) < 1e-9
    # and a non-flat profile is not zero
    assert iri(1e-3 * np.sin(2 * np.pi * dx * np.arange(n) / 3.0), dx) > 0.5


def test_iri_input_validation():
    dx = 0.25
    y = np.zeros(200)
    y[57] = np.nan
    with pytest.raises(ValueError, match=r"elevation_m.*index 57"):
        iri(y, dx)
    yy = np.zeros((2, 200))
    yy[1, 9] = np.inf
    with pytest.raises(ValueError, match=r"elevation_m.*row 1, index 9"):
        iri(yy, dx)
    need = iri_min_points(dx)
    assert need == 44 + 1 + 1
    with pytest.raises(ValueError, match=rf"at least {need} samples"):
        iri(np.zeros(need - 1), dx)
    assert iri(np.zeros(need), dx) == 0.0
    with pytest.raises(ValueError, match="dx_m"):
        iri(np.zeros(200), 0.0)
    with pytest.raises(ValueError, match="elevation_m"):
        iri(np.zeros((2, 2, 200)), dx)


# ------------------------------------------------------------------ calibration
def test_analytic_matches_spectral_quadrature():
    alpha = 0.15

    def integrand(nu):  # nu in rad/m; two-sided PSD of unit-variance eq. (6) road
        sz = 2.0 * alpha / (nu**2 + alpha**2)
        h = abs(_suspension_velocity_per_elevation(nu * V_IRI)) / V_IRI
        return h**2 * np.sinc(nu * BASE / (2 * np.pi)) ** 2 * sz / np.pi

    edges = [0.0, 0.1, 1.0, 3.0, 10.0, 30.0, 100.0, 1e3, 1e4, 1e5]
    var = sum(integrate.quad(integrand, a, b, limit=400)[0] for a, b in itertools.pairwise(edges))
    expected = 1000.0 * math.sqrt(2.0 / math.pi * var)
    assert iri_per_sigma_analytic(alpha) == pytest.approx(expected, rel=1e-6)
    assert 600.0 < expected < 700.0


def test_analytic_sampled_converges_to_continuous():
    cont = iri_per_sigma_analytic(0.15)
    assert iri_per_sigma_analytic(0.15, dx_m=0.01) == pytest.approx(cont, rel=1e-5)
    coarse = iri_per_sigma_analytic(0.15, dx_m=0.25)
    assert coarse == pytest.approx(cont, rel=3e-3)
    assert abs(coarse / cont - 1.0) > 5e-4  # the 0.25 m sampling does change it


def test_monte_carlo_agrees_with_analytic():
    dx = 0.25
    mean, se = iri_per_sigma_monte_carlo(0.15, dx_m=dx, length_m=50_000.0, n_roads=48, seed=0)
    analytic = iri_per_sigma_analytic(0.15, dx_m=dx)
    assert se / mean < 1e-3  # the 0.5 % tolerance below is > 5 standard errors
    assert mean == pytest.approx(analytic, rel=5e-3)
    assert abs(mean - analytic) < 4.5 * se


def test_sigma_for_iri_linear_and_consistent():
    s35 = sigma_for_iri(3.5)
    assert sigma_for_iri(7.0) == pytest.approx(2.0 * s35, rel=1e-12)
    assert sigma_for_iri(0.0) == 0.0
    assert s35 * iri_per_sigma_analytic(0.15) == pytest.approx(3.5, rel=1e-12)
    assert 4e-3 < s35 < 7e-3  # m
    # a larger alpha_r (shorter correlation length) needs a smaller sigma
    assert sigma_for_iri(3.5, alpha_r=0.5) < s35
    with pytest.raises(ValueError, match="method"):
        sigma_for_iri(3.5, method="guess")


def test_generated_road_has_target_iri():
    dx = 0.05
    sigma = sigma_for_iri(3.5, dx_m=dx)
    rng = np.random.default_rng(11)
    n = int(20_000 / dx) + 1
    roads = np.stack([shaped_road_profile(sigma, 0.15, dx, n, rng) for _ in range(3)])
    assert float(np.mean(iri(roads, dx))) == pytest.approx(3.5, rel=0.02)


def test_sigma_for_iri_monte_carlo_method():
    s_mc = sigma_for_iri(3.5, method="monte_carlo", dx_m=0.25, length_m=20_000.0, n_roads=4)
    assert s_mc == pytest.approx(sigma_for_iri(3.5, dx_m=0.25), rel=0.015)


def test_shaped_road_statistics():
    rng = np.random.default_rng(5)
    sigma, alpha, dx = 0.004, 0.15, 0.25
    z = shaped_road_profile(sigma, alpha, dx, 200_000, rng)
    assert z.var() == pytest.approx(sigma**2, rel=0.08)
    lag1 = np.corrcoef(z[:-1], z[1:])[0, 1]
    assert lag1 == pytest.approx(math.exp(-alpha * dx), abs=5e-3)
    lag40 = np.corrcoef(z[:-40], z[40:])[0, 1]
    assert lag40 == pytest.approx(math.exp(-alpha * dx * 40), abs=0.04)
    # stationary start: the first sample already has variance sigma^2
    first = np.array([shaped_road_profile(sigma, alpha, dx, 2, rng)[0] for _ in range(3000)])
    assert first.var() == pytest.approx(sigma**2, rel=0.1)
    assert np.all(shaped_road_profile(0.0, alpha, dx, 10, rng) == 0.0)


# ----------------------------------------------------------------------- ISO 8608
def test_iso8608_gd_values_and_unknown_class():
    assert tuple(ISO8608_CLASSES) == ("A", "B", "C", "D", "E", "F", "G", "H")
    assert iso8608_gd_n0("A") == pytest.approx(16e-6)
    assert iso8608_gd_n0("C") == pytest.approx(256e-6)
    assert iso8608_gd_n0("H") == pytest.approx(262144e-6)
    for lo, hi in itertools.pairwise(ISO8608_CLASSES):
        assert iso8608_gd_n0(hi) == pytest.approx(4.0 * iso8608_gd_n0(lo))
    with pytest.raises(ValueError, match=r"iso_class.*'A'.*'H'.*'Z'"):
        iso8608_gd_n0("Z")
    with pytest.raises(ValueError, match="iso_class"):
        iso8608_profile("Z", 100.0, 0.1, np.random.default_rng(0))


def test_iso8608_profile_variance_and_slope():
    dx, length = 0.05, 2000.0
    z = iso8608_profile("C", length, dx, np.random.default_rng(3))
    assert z.shape == (int(length / dx) + 1,)
    band = iso8608_band_variance(256e-6, 0.011, 0.5 / dx)
    # closed form of the band integral for w = 2
    assert band == pytest.approx(256e-6 * 0.1**2 * (1 / 0.011 - 1 / (0.5 / dx)), rel=1e-12)
    assert z.var() == pytest.approx(band, rel=1e-6)
    f, p = signal.welch(z, fs=1.0 / dx, nperseg=8192)
    sel = (f >= 0.05) & (f <= 2.0)
    slope, intercept = np.polyfit(np.log(f[sel]), np.log(p[sel]), 1)
    assert slope == pytest.approx(-2.0, abs=0.1)
    assert math.exp(slope * math.log(0.1) + intercept) == pytest.approx(256e-6, rel=0.15)


def test_iso8608_band_limits_and_classes():
    rng = np.random.default_rng(4)
    z = iso8608_profile("B", 1000.0, 0.1, rng, n_min=0.05, n_max=1.0, waviness=2.5)
    assert z.var() == pytest.approx(iso8608_band_variance(64e-6, 0.05, 1.0, 2.5), rel=1e-6)
    f, p = signal.welch(z, fs=10.0, nperseg=4096)
    assert np.max(p[f > 1.5]) < 1e-6 * np.max(p)  # nothing above n_max
    zc = iso8608_profile("C", 500.0, 0.1, np.random.default_rng(9))
    zd = iso8608_profile("D", 500.0, 0.1, np.random.default_rng(9))
    np.testing.assert_allclose(zd, 2.0 * zc, rtol=1e-12, atol=1e-15)  # same phases, 4x PSD
    with pytest.raises(ValueError, match="n_max"):
        iso8608_profile("C", 100.0, 0.1, rng, n_max=6.0)


# ----------------------------------------------------------------- measured data
def test_load_profile_csv(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text("distance_m,elevation_m\n0.0,0.001\n0.5, 0.002\n\n1.0,-0.003\n")
    d, z = load_profile_csv(path)
    np.testing.assert_array_equal(d, [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(z, [0.001, 0.002, -0.003])
    assert d.dtype == np.float64
    bad = tmp_path / "bad.csv"
    bad.write_text("x,z\n0,0\n1,abc\n")
    with pytest.raises(ValueError, match=r"line 3.*elevation_m.*'abc'"):
        load_profile_csv(bad)
    with pytest.raises(FileNotFoundError, match="missing.csv"):
        load_profile_csv(tmp_path / "missing.csv")


def test_validate_profile_errors_name_field():
    d = np.arange(6.0)
    z = np.zeros(6)
    out_d, out_z = validate_profile(list(d), list(z), required_length_m=5.0)
    assert out_d.dtype == np.float64 and out_z.shape == (6,)
    zz = z.copy()
    zz[3] = np.nan
    with pytest.raises(ValueError, match=r"profile_elevation_m.*index 3"):
        validate_profile(d, zz)
    dd = d.copy()
    dd[4] = np.inf
    with pytest.raises(ValueError, match=r"profile_distance_m.*index 4"):
        validate_profile(dd, z)
    dd = d.copy()
    dd[2] = 1.0
    with pytest.raises(ValueError, match=r"profile_distance_m.*strictly increasing.*index 2.*1\.0.*index 1"):
        validate_profile(dd, z)
    with pytest.raises(ValueError, match=r"profile_distance_m has 6.*profile_elevation_m has 5"):
        validate_profile(d, z[:5])
    with pytest.raises(ValueError, match=r"profile_distance_m.*at least 2"):
        validate_profile([0.0], [0.0])
    with pytest.raises(ValueError, match=r"spans 5 m.*required 12 m"):
        validate_profile(d, z, required_length_m=12.0)


def test_profile_on_grid():
    d = np.array([0.0, 1.0, 3.0, 4.0])
    z = np.array([0.0, 1.0, -1.0, 0.0])
    got = profile_on_grid(d, z, 0.5, 0.5, 7)
    np.testing.assert_allclose(got, [0.5, 1.0, 0.5, 0.0, -0.5, -1.0, -0.5])
    with pytest.raises(ValueError, match="outside"):
        profile_on_grid(d, z, 1.0, 0.5, 8)
    with pytest.raises(ValueError, match="profile_distance_m"):
        profile_on_grid(d[::-1], z, 0.0, 0.5, 2)
