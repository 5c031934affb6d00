"""User lift curves (issue 10, item 2): ``airfoil={"lift_curve": TABLE}``.

A table of (angle [deg], C_L) -- an array or a CSV file -- becomes the static lift map: PCHIP
through the points, evaluated on a uniform grid, extended as an odd function when it starts at
0 deg, held at its end values beyond it (stall), with C_La (the slope the exact discretisation
integrates) the PCHIP's slope at 0.  Bad tables are refused when the environment is made.
"""

from __future__ import annotations

import math
import os
import pickle
import re
import threading

import gymnasium as gym
import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

import aero_env  # noqa: F401  (registers the envs)
from aero_env import airfoil, lift_table
from aero_env import kernels as kn
from aero_env.lift_table import LiftTable
from aero_env.params import AirfoilParams

ENV_ID = "AeroQuarterCar-v0"
NUMBA = pytest.mark.skipif(not kn.HAVE_NUMBA, reason="numba is not installed")
BACKENDS = ["numpy", pytest.param("numba", marks=NUMBA)]
DEFAULT = AirfoilParams()
A_S = DEFAULT.stall_angle

#: A stalling polar, positive angles only (extended oddly): peak at 12 deg, falling beyond.
STALL = [(0.0, 0.0), (2.0, 0.21), (4.0, 0.42), (6.0, 0.62), (8.0, 0.8), (10.0, 0.93), (12.0, 1.0),
         (14.0, 0.95), (16.0, 0.82), (20.0, 0.7)]
#: A cambered polar (negative angles given: used as is), C_L(0) = 0.25.
CAMBERED = [(-12.0, -0.9), (-4.0, -0.2), (0.0, 0.25), (6.0, 0.85), (14.0, 1.3), (18.0, 1.1)]
CUBIC_STEP_DEG = 0.25
_cubic_deg = np.arange(0.0, 20.0 + 1e-9, CUBIC_STEP_DEG)
#: The default cubic sampled every 0.25 deg from 0 to 20 deg (its plateau from 15 deg on).
CUBIC_TABLE = np.column_stack([_cubic_deg, airfoil.lift_coefficient(np.radians(_cubic_deg), DEFAULT)])
_lin_deg = np.linspace(0.0, 90.0, 19)
#: C_La a over 0-90 deg with the default C_La (the ``"linear"`` curve's slope).
LINEAR_TABLE = np.column_stack([_lin_deg, DEFAULT.lift_slope * np.radians(_lin_deg)])


def _cl(alpha, curve):
    return airfoil.lift_coefficient(np.asarray(alpha, dtype=float), AirfoilParams(lift_curve=curve))


def _sweep(lo_deg=-100.0, hi_deg=100.0, n=40001):
    return np.radians(np.linspace(lo_deg, hi_deg, n))


def _write(path, text: str | bytes):
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


# ---------------------------------------------------------------- reading a table
def test_array_list_and_csv_give_the_same_curve(tmp_path):
    """An array, a list of pairs and CSV files (header line, comments, blank lines, comma /
    semicolon / whitespace separators, a byte-order mark) hold the same points and give the
    same C_L everywhere."""
    rows = "\n".join(f"{a:.17g}, {c:.17g}" for a, c in STALL)
    csvs = {
        "commas.csv": "# my polar, Re = 1e6\nalpha_deg, CL\n" + rows + "\n\n# end\n",
        "semicolons.csv": "alpha;CL\n" + rows.replace(", ", ";") + "\n",
        "spaces.txt": "alpha CL   # degrees\n" + rows.replace(", ", " \t ") + "  # last\n",
        "bom.csv": "\ufeff" + rows + "\n",  # spreadsheets write one; the first row must survive it
    }
    ref = LiftTable.from_any(np.array(STALL))
    a = _sweep()
    want = _cl(a, np.array(STALL))
    assert ref.source == "array"
    for value in [STALL, [list(r) for r in STALL], ref, *[_write(tmp_path / n, t) for n, t in csvs.items()]]:
        t = LiftTable.from_any(value) if not isinstance(value, os.PathLike) else LiftTable.from_any(str(value))
        assert (t.angles_deg, t.cl) == (ref.angles_deg, ref.cl), value
        np.testing.assert_array_equal(_cl(a, t), want)
    assert LiftTable.from_any(tmp_path / "commas.csv").source == "commas.csv"  # os.PathLike too


def test_xfoil_polar_file_loads_with_its_header_and_extra_columns(tmp_path):
    """XFOIL's polar file (a 12-line header, then alpha, CL, CD, CDp, CM, ...): the first two
    columns are the table."""
    header = (" \n       XFOIL         Version 6.99\n \n Calculated polar for: NACA 0012\n \n"
              " 1 1 Reynolds number fixed          Mach number fixed\n \n"
              " xtrf =   1.000 (top)        1.000 (bottom)\n"
              " Mach =   0.000     Re =     1.000 e 6     Ncrit =   9.000\n \n"
              "   alpha    CL        CD       CDp       CM     Top_Xtr  Bot_Xtr\n"
              "  ------ -------- --------- --------- -------- -------- --------\n")
    body = "".join(f"  {a:7.3f}  {c:7.4f}   0.00540   0.00000   0.0000   0.8   0.8\n" for a, c in STALL)
    t = LiftTable.from_any(_write(tmp_path / "naca0012.pol", header + body))
    assert t.angles_deg == LiftTable.from_any(STALL).angles_deg
    np.testing.assert_allclose(t.cl, LiftTable.from_any(STALL).cl, rtol=0, atol=5e-5)  # 4 printed decimals


# ---------------------------------------------------------------- the curve
def test_positive_angle_table_is_extended_as_an_odd_function():
    """A table starting at 0 deg is a symmetric foil: C_L(-a) = -C_L(a) (to round-off), at
    every angle including beyond the table; a table with negative angles is used as given."""
    t = LiftTable.from_any(STALL)
    assert t.angles_deg == tuple(-a for a, _ in STALL[:0:-1]) + tuple(a for a, _ in STALL)
    assert t.cl == tuple(-c for _, c in STALL[:0:-1]) + tuple(c for _, c in STALL)
    a = _sweep(0.0, 120.0, 24001)
    np.testing.assert_allclose(_cl(-a, STALL), -_cl(a, STALL), rtol=0, atol=1e-14)
    assert abs(_cl(0.0, STALL)) < 1e-15
    # cambered: as given (not odd), C_L(0) the table's 0.25
    assert LiftTable.from_any(CAMBERED).angles_deg == tuple(a for a, _ in CAMBERED)
    assert _cl(0.0, CAMBERED) == pytest.approx(0.25, abs=1e-6)  # (0 deg is not a knot of its uniform grid)
    assert _cl(math.radians(-6.0), CAMBERED) != pytest.approx(-_cl(math.radians(6.0), CAMBERED), abs=0.1)


@pytest.mark.parametrize("table", ["stall", "cambered"])
def test_lift_is_held_at_the_end_values_beyond_the_table(table):
    """Stall: beyond the last angle (and below the first) C_L stays at the table's end value,
    whatever the angle (to +-90 deg and beyond); the residual C_L - C_La a then carries the
    whole departure from the linear part."""
    pts = STALL if table == "stall" else CAMBERED
    t = LiftTable.from_any(pts)
    lo, hi = math.radians(t.angles_deg[0]), math.radians(t.angles_deg[-1])
    above = np.concatenate([np.radians(np.linspace(t.angles_deg[-1], 90.0, 500)), [math.pi, 1e3, 1e12]])
    below = np.concatenate([np.radians(np.linspace(-90.0, t.angles_deg[0], 500)), [-math.pi, -1e3, -1e12]])
    c_hi, c_lo = _cl(above, t), _cl(below, t)
    assert np.all(c_hi == c_hi[0]) and np.all(c_lo == c_lo[0])
    assert c_hi[0] == pytest.approx(t.cl[-1], abs=1e-12) and c_lo[0] == pytest.approx(t.cl[0], abs=1e-12)
    # just inside the table, C_L moves
    assert _cl(hi - 1e-3, t) != c_hi[0] and _cl(lo + 1e-3, t) != c_lo[0]
    af = AirfoilParams(lift_curve=t)
    np.testing.assert_allclose(airfoil.lift_residual(above, af), c_hi - af.lift_slope * above, rtol=1e-15)


def test_interpolation_reproduces_a_smooth_curve_and_the_table_points():
    """C_L = 0.66 sin 3a sampled every 0.25 deg from 0 to 25 deg (h = 4.4e-3 rad): between
    the samples the table's curve is within 1e-6 of the function (PCHIP's O(h^3) error with
    its secant-based slopes: h^3 max|f'''| = 1.5e-6 bounds it; the uniform grid adds less than
    1e-7), and within 1e-6 of scipy's PCHIP itself (the module's promise for smooth polars);
    at the table's points, within 1e-7 of the tabulated values."""
    deg = np.arange(0.0, 25.0 + 1e-9, 0.25)

    def f(a):
        return 0.66 * np.sin(3.0 * a)

    t = LiftTable.from_any(np.column_stack([deg, f(np.radians(deg))]))
    a = _sweep(-25.0, 25.0, 100001)
    got = _cl(a, t)
    assert np.abs(got - f(a)).max() < 1e-6
    pchip = PchipInterpolator(np.radians(t.angles_deg), np.asarray(t.cl))
    assert np.abs(got - pchip(a)).max() < 1e-6
    np.testing.assert_allclose(_cl(np.radians(t.angles_deg), t), t.cl, rtol=0, atol=1e-7)
    # the default cubic sampled every 0.25 deg: within 5e-5 of C_L,max everywhere (the cubic's
    # curvature jumps at the stall angle, where PCHIP rounds the corner), 1e-6 below 12 deg
    a = _sweep(-30.0, 30.0, 60001)
    err = np.abs(_cl(a, CUBIC_TABLE) - _cl(a, "cubic"))
    assert err.max() < 5e-5 * DEFAULT.cl_max
    assert err[np.abs(a) < math.radians(12.0)].max() < 1e-6


@pytest.mark.parametrize("points", ["stall", "cambered", "cubic"])
def test_lift_slope_is_the_pchip_slope_at_zero(points):
    """C_La of a table (``AirfoilParams.lift_slope``, the packed p[0]) is the slope at 0 of the
    PCHIP through the (extended) points, computed here with scipy.  It is also the slope at 0
    of the evaluated curve (central difference): to 1e-6 for an odd-extended table, whose
    uniform grid has a knot at 0 carrying the PCHIP's slope; to 1e-3 for a table given with
    negative angles, where 0 falls inside a grid cell and the cubic Hermite of that cell does
    not follow the PCHIP's curvature jump at the 0 deg point (8e-4 for this coarse polar;
    harmless: C_La only splits the lift between the exactly integrated linear part and the
    held residual).  For the sampled cubic C_La is the secant C_La (1 - h^2 / (3 a_s^2)) of
    the first cell: PCHIP's slope at a knot between two equal secants is that secant."""
    pts = {"stall": np.array(STALL), "cambered": np.array(CAMBERED), "cubic": CUBIC_TABLE}[points]
    ang, cl = pts[:, 0], pts[:, 1]
    if ang[0] == 0.0:
        ang, cl = np.concatenate([-ang[:0:-1], ang]), np.concatenate([-cl[:0:-1], cl])
    want = float(PchipInterpolator(np.radians(ang), cl).derivative()(0.0))
    af = AirfoilParams(lift_curve=pts)
    assert af.lift_slope == pytest.approx(want, rel=1e-14)
    kind, p = airfoil.lift_params(af)
    assert kind == airfoil.LIFT_TABLE and p[0] == af.lift_slope
    d = 1e-5
    odd = pts[0, 0] == 0.0
    assert (_cl(d, pts) - _cl(-d, pts)) / (2 * d) == pytest.approx(af.lift_slope, rel=1e-6 if odd else 1e-3)
    if points == "cubic":
        h = math.radians(CUBIC_STEP_DEG)
        assert af.lift_slope == pytest.approx(DEFAULT.lift_slope * (1 - h * h / (3 * A_S * A_S)), rel=1e-12)


# ---------------------------------------------------------------- in the environment
STEPS = 400  # 2 s at 200 Hz
METRIC_KEYS = ("J_RH", "J_C", "road_holding_improvement_pct", "power_rms_w", "tire_deflection_rms_m",
               "chassis_accel_rms_mps2", "alpha_saturation_fraction")


def _episode(backend: str, curve, start_from=None, metrics="welch"):
    """A seeded 2 s episode with saturating pseudo-random actions; ``start_from`` the result of
    an episode whose initial state this one is given (same seed, hence the same noise keys)."""
    env = gym.make(ENV_ID, backend=backend, duration_s=STEPS / 200.0, metrics=metrics,
                   airfoil=None if curve is None else {"lift_curve": curve})
    env.reset(seed=11)
    core = env.unwrapped.core
    keys = (core.noise_keys.copy(), core.sensor_keys.copy())
    if start_from is not None:
        assert all((k == k0).all() for k, k0 in zip(keys, start_from["keys"], strict=True))
        core.F[:core.S, 0] = start_from["start"]
    start = core.F[:core.S, 0].copy()
    actions = np.random.default_rng(12).uniform(-1.5, 1.5, (STEPS, 1)).astype(np.float32)
    rewards, obs = [], []
    for act in actions:
        o, r, _, truncated, info = env.step(act)
        rewards.append(r)
        obs.append(o)
    assert truncated
    m = info["metrics"]
    assert m["alpha_saturation_fraction"] > 0.1
    return env, {"rewards": np.array(rewards), "obs": np.array(obs), "start": start, "keys": keys,
                 "metrics": np.array([m[k] for k in METRIC_KEYS])}


@NUMBA
@pytest.mark.parametrize("source", ["array", "csv"])
def test_table_env_runs_on_both_backends_alike(source, tmp_path):
    """A table (array, or CSV path) in ``gym.make``: both backends use it -- the lift differs
    from the default cubic's -- and agree to round-off (rewards 1e-9 relative, observations to
    float32 resolution, metrics 1e-9).  The configuration pickles (vector envs, subprocesses)."""
    curve = STALL
    if source == "csv":
        curve = str(_write(tmp_path / "stall.csv", "alpha,CL\n" + "\n".join(f"{a},{c}" for a, c in STALL)))
    env_a, a = _episode("numba", curve)
    _, b = _episode("numpy", curve)
    _, d = _episode("numpy", None)
    assert isinstance(env_a.unwrapped.config.airfoil.lift_curve, LiftTable)
    assert env_a.unwrapped.core.backend == "numba"
    assert np.abs(a["rewards"] - b["rewards"]).max() <= 1e-9 * np.abs(b["rewards"]).max()
    np.testing.assert_allclose(a["obs"], b["obs"], rtol=2.0**-22, atol=1e-12)
    np.testing.assert_allclose(a["metrics"], b["metrics"], rtol=1e-9, atol=1e-12)
    assert not np.allclose(b["obs"], d["obs"], rtol=1e-3, atol=1e-3)
    cfg = env_a.unwrapped.config
    assert pickle.loads(pickle.dumps(cfg)) == cfg


@pytest.mark.parametrize("backend", BACKENDS)
def test_table_of_the_default_cubic_reproduces_the_default_env(backend):
    """The default cubic sampled every 0.25 deg, from the same initial state and road: the
    episode metrics are within 1e-6 relative of the default env's, the rewards within 1e-4 of
    their scale.  The table's curve is within 1e-6 of the cubic below 12 deg and 3e-5 at the
    stall corner; its C_La -- PCHIP's slope at 0, the secant of the first cell -- is 9.3e-5 low.
    C_La splits the lift between the exactly integrated linear part and the residual held over
    each 1 ms sub-step, so the car's response barely moves (metrics: 3e-8 measured).  The
    rewards move more, 2e-5: their normaliser, the passive car's stationary mean square, is the
    Lyapunov solution of the whole augmented model, airfoil blocks included, and moves by ~1e-5
    relative under any change of C_La (cl_max 0.66 -> 1.0: 7e-6), although the passive car
    carries no lift: the solve's round-off, not physics.

    (Same initial state: the stationary initial state is drawn through an eigendecomposition of
    the covariance, whose eigenvector signs may flip under the 1e-10 change of the covariance
    that the C_La difference makes; with the same seed that is an equally likely but different
    draw.  The test therefore starts the table's car where the default car starts.)"""
    _, ref = _episode(backend, None)
    _, got = _episode(backend, CUBIC_TABLE, start_from=ref)
    np.testing.assert_array_equal(got["start"], ref["start"])
    np.testing.assert_allclose(got["metrics"], ref["metrics"], rtol=1e-6, atol=0)
    assert np.abs(got["rewards"] - ref["rewards"]).max() <= 1e-4 * np.abs(ref["rewards"]).max()
    assert not np.array_equal(got["rewards"], ref["rewards"])  # it is a different curve


@pytest.mark.parametrize("backend", BACKENDS)
def test_linear_table_reproduces_the_linear_curve(backend):
    """C_La a tabulated over 0-90 deg: PCHIP of collinear points is the line, its slope at 0 is
    C_La (exactly), and the episode equals ``lift_curve="linear"`` to round-off (the table's
    residual is ~1e-16 instead of exactly 0): rewards 1e-12 relative, metrics 1e-10."""
    assert AirfoilParams(lift_curve=LINEAR_TABLE).lift_slope == pytest.approx(DEFAULT.lift_slope, rel=1e-15)
    a = _sweep(-90.0, 90.0, 20001)
    np.testing.assert_allclose(_cl(a, LINEAR_TABLE), DEFAULT.lift_slope * a, rtol=0, atol=1e-14)
    _, lin = _episode(backend, "linear")
    _, tab = _episode(backend, LINEAR_TABLE)
    np.testing.assert_array_equal(tab["start"], lin["start"])
    assert np.abs(tab["rewards"] - lin["rewards"]).max() <= 1e-12 * np.abs(lin["rewards"]).max()
    np.testing.assert_allclose(tab["metrics"], lin["metrics"], rtol=1e-10, atol=1e-14)


# ---------------------------------------------------------------- bad tables
def _fifo(tmp_path):
    path = tmp_path / "polar.fifo"
    os.mkfifo(path)
    return path


BAD = {  # name: (value or a function of tmp_path, what the message must say besides the field)
    "unsorted": ([(0, 0), (10, 1.0), (5, 0.5)], r"strictly increasing; row 2 \(5\.0 deg\) follows 10\.0"),
    "repeated_angle": ([(0, 0), (5, 0.5), (5, 0.6)], r"strictly increasing; row 2 \(5\.0 deg\) follows 5\.0"),
    "nan": ([(0, 0), (5, float("nan"))], r"non-finite value in row 1: \(5\.0, nan\)"),
    "inf": ([(0, 0), (float("inf"), 1.0)], r"non-finite value in row 1: \(inf, 1\.0\)"),
    "one_point": ([(0, 0)], r"at least 2 points, got 1"),
    "no_points": (np.empty((0, 2)), r"at least 2 points, got 0"),
    "not_covering_zero": ([(2, 0.2), (10, 1.0)], r"must cover 0 deg; its angles run from 2\.0 to 10\.0"),
    "below_zero_only": ([(-10, -1.0), (-2, -0.2)], r"must cover 0 deg"),
    "beyond_90": ([(0, 0), (10, 1.0), (95, 0.3)], r"within \+-90 deg, got 0\.0 \.\. 95\.0"),
    "below_minus_90": ([(-100, -0.3), (0, 0), (10, 1.0)], r"within \+-90 deg, got -100\.0"),
    "odd_with_nonzero_lift_at_0": ([(0, 0.1), (10, 1.0)], r"C_L = 0 there, got 0\.1"),
    "three_columns": ([(0, 0, 0.01), (5, 0.5, 0.01)], r"must have 2 columns .* got shape \(2, 3\)"),
    "one_column": ([0.0, 5.0, 10.0], r"must have 2 columns .* got shape \(3,\)"),
    "ragged": ([(0, 0), (5,)], r"a 2-column table"),
    "not_a_table": ({"alpha": 0}, r"a 2-column table .* got \{'alpha': 0\}"),
    "too_many_points": (np.column_stack([np.linspace(0, 20, lift_table.MAX_POINTS + 1)] * 2),
                        rf"{lift_table.MAX_POINTS + 1} points, more than {lift_table.MAX_POINTS}"),
    "misspelled_curve": ("cubc", r"'cubc' is neither a known curve nor an existing file"),
    "missing_file": (lambda p: str(p / "nope" / "polar.csv"), r"polar\.csv' is neither a known curve"),
    "csv_text_row": (lambda p: _write(p / "t.csv", "alpha,CL\n0,0\n5,0.5\n10,high\n"),
                     r"t\.csv' line 4: not numbers: '10,high'"),
    "csv_one_column_row": (lambda p: _write(p / "c.csv", "0,0\n5\n10,1\n"), r"line 2: needs 2 columns"),
    "csv_bad_table": (lambda p: _write(p / "u.csv", "0,0\n10,1\n5,0.5\n"), r"\(u\.csv\) angles must be strictly"),
    "empty_csv": (lambda p: _write(p / "e.csv", ""), r"e\.csv' holds no \(angle, C_L\) rows"),
    "comments_only_csv": (lambda p: _write(p / "h.csv", "# nothing\nalpha,CL\n\n"), r"holds no \(angle, C_L\) rows"),
    "directory": (lambda p: p, r"is not a regular file"),
    "fifo": (_fifo, r"polar\.fifo' is not a regular file"),
    "too_big": (lambda p: _write(p / "big.csv", "0,0\n" * (lift_table.MAX_FILE_BYTES // 4 + 1)),
                rf"is {4 * (lift_table.MAX_FILE_BYTES // 4 + 1)} bytes, more than {lift_table.MAX_FILE_BYTES}"),
    "not_utf8": (lambda p: _write(p / "l1.csv", b"alpha,CL\n0,0\n5,0.5 # \xb0 latin-1 degree sign\n"),
                 r"l1\.csv' is not UTF-8 text"),
}


def _make_in_thread(value):
    """gym.make in a daemon thread: a table path that blocked (a FIFO opened for reading waits
    for a writer) would otherwise hang the test run."""
    box = {}

    def run():
        try:
            gym.make(ENV_ID, backend="numpy", airfoil={"lift_curve": value})
            box["error"] = None
        except Exception as exc:  # (handed to the test)
            box["error"] = exc

    th = threading.Thread(target=run, daemon=True)
    th.start()
    th.join(60.0)
    if th.is_alive() and isinstance(value, os.PathLike) and os.path.exists(value):
        with open(value, "w"):  # release the blocked reader
            pass
        th.join(10.0)
        pytest.fail(f"gym.make blocked reading {value}")
    return box["error"]


@pytest.mark.parametrize("name", list(BAD))
def test_bad_table_is_refused_when_the_env_is_made(name, tmp_path):
    """ValueError from ``gym.make`` (not at the first step), naming ``airfoil.lift_curve`` and
    what is wrong with the value."""
    value, pattern = BAD[name]
    if callable(value):
        value = value(tmp_path)
    err = _make_in_thread(value)
    assert isinstance(err, ValueError), repr(err)
    msg = str(err)
    assert "airfoil.lift_curve" in msg, msg
    assert re.search(pattern, msg), f"{pattern!r} not in {msg!r}"


def test_decimal_commas_are_refused_not_misread(tmp_path):
    """'0,5;0,3' would split into (0, 5, 0, 3): refused with a message, not read as (0, 5)."""
    f = tmp_path / "polar.csv"
    f.write_text("alpha;cl\n0,0;0,0\n5,0;0,55\n", encoding="utf-8")
    with pytest.raises(ValueError, match="decimal commas"):
        gym.make("AeroQuarterCar-v0", airfoil={"lift_curve": str(f)})
