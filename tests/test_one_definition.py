"""One definition per physical and task function (issue 10, item 1).

The lift curve, drag polar, normal force, actuator power, reward terms, sensor observation
and counter-based noise are written once (``@elementwise`` in :mod:`aero_env.airfoil`,
:mod:`aero_env.reward`, :mod:`aero_env.observation`, :mod:`aero_env.rng`).  The numpy backend
calls them on arrays; the numba kernel compiles the same code objects with its scalar
primitives (:func:`aero_env.kernels.jit.compiled`).  Here:

1. the kernel's versions are the documented code, and agree with the numpy calls over dense
   input sweeps (exactly where the arithmetic is exact, within a stated number of ulps where
   the kernel fuses multiply-adds or uses fdlibm's log / sin / cos);
2. every public parameter that reaches one of those functions changes the simulation, and the
   two backends follow it alike;
3. editing a documented function's source changes both backends (and the numba cache notices).
"""

from __future__ import annotations

import functools
import inspect
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import aero_env
from aero_env import airfoil, observation, reward, rng
from aero_env import kernels as kn
from aero_env.kernels import numpy_step
from aero_env.params import AirfoilParams

NUMBA = pytest.mark.skipif(not kn.HAVE_NUMBA, reason="numba is not installed")
if kn.HAVE_NUMBA:
    import numba

    from aero_env.kernels import numba_step
    from aero_env.kernels.fmath import PRIMITIVES
    from aero_env.kernels.jit import compiled

ENV_ID = "AeroQuarterCar-v0"
EPS = np.finfo(float).eps
REPO = Path(__file__).resolve().parents[1]
MODULES = (airfoil, rng, reward, observation)

#: The kernel's compiled helpers (``aero_env.kernels.numba_step``) and the documented function each is.
KERNEL_HELPERS = {
    "_lift_residual": airfoil.lift_residual_force_of, "_power": airfoil.actuator_power_of,
    "_splitmix64": rng.splitmix64, "_uniform53": rng.uniform53, "_normal_pair": rng.normal_pair,
    "_road_term": reward.road_holding_term, "_comfort_term": reward.comfort_term,
    "_effort_term": reward.effort_term, "_wheel_accel": observation.wheel_accel_of,
    "_scaled": observation.scaled_value,
}
#: The functions the numpy backend imports, by the name it uses.
NUMPY_BACKEND_USES = {
    "lift_residual_force_of": airfoil.lift_residual_force_of, "actuator_power_of": airfoil.actuator_power_of,
    # (the reward terms through reward.reward_terms, which calls road_holding_term, comfort_term, effort_term)
    "reward_terms": reward.reward_terms, "total_reward": reward.total_reward,
}

# a stalling polar (positive angles only: extended oddly), used by both halves of the file
STALL_TABLE = [(0.0, 0.0), (2.0, 0.21), (4.0, 0.42), (6.0, 0.62), (8.0, 0.8), (10.0, 0.93), (12.0, 1.0),
               (14.0, 0.95), (16.0, 0.82), (20.0, 0.7)]


def _elementwise_functions() -> dict[str, object]:
    out = {}
    for mod in MODULES:
        for name, obj in vars(mod).items():
            mine = inspect.isfunction(obj) and obj.__module__ == mod.__name__
            if mine and getattr(obj, "__aero_elementwise__", False):
                out[f"{mod.__name__}.{name}"] = obj
    return out


# ---------------------------------------------------------------- the kernel is the documented code
def test_numpy_backend_calls_the_documented_functions():
    """The numpy backend's lift residual, power and reward terms are the documented function objects."""
    for name, fn in NUMPY_BACKEND_USES.items():
        assert getattr(numpy_step, name) is fn, name
    assert numpy_step.obs_mod is observation


@NUMBA
def test_kernel_helpers_are_the_documented_code_objects():
    """Each compiled helper of the kernel is ``compiled(f)``: f's own code object, its primitives
    rebound to the kernel's scalar ones and the elementwise functions it calls to their compiled
    versions (so an edit of f, or of anything f calls, is an edit of the kernel)."""
    for attr, fn in KERNEL_HELPERS.items():
        helper = getattr(numba_step, attr)
        assert helper is compiled(fn, PRIMITIVES), attr
    for qual, fn in _elementwise_functions().items():
        cf = compiled(fn, PRIMITIVES)
        assert cf.py_func.__code__ is fn.__code__, qual
        glb = cf.py_func.__globals__
        for name in fn.__code__.co_names:
            if name in PRIMITIVES:
                assert glb[name] is PRIMITIVES[name], (qual, name)
            elif getattr(fn.__globals__.get(name), "__aero_elementwise__", False):
                assert glb[name] is compiled(fn.__globals__[name], PRIMITIVES), (qual, name)
    # the nested chain the kernel uses for the lift: residual -> coefficient -> table
    res = compiled(airfoil.lift_residual_force_of, PRIMITIVES).py_func.__globals__["lift_coefficient_of"]
    assert res.py_func.__code__ is airfoil.lift_coefficient_of.__code__
    assert res.py_func.__globals__["table_lift_of"].py_func.__code__ is airfoil.table_lift_of.__code__


# ---------------------------------------------------------------- parity over input sweeps
def _angle_sweep(p: np.ndarray | None = None) -> np.ndarray:
    """Angles [rad]: dense over +-100 deg, the stall angle and table ends exactly and one ulp
    either side, +-90 deg, zero and subnormals, and extreme finite values."""
    a_s = AirfoilParams().stall_angle
    special = [0.0, -0.0, 5e-324, 1e-300, 1e-12, a_s, math.pi / 2, math.pi, 1e3, 1e6, 1e12]
    if p is not None and p.size > 7:
        special += [abs(p[3]), abs(p[4])]
    special = np.array(special)
    special = np.concatenate([special, np.nextafter(special, np.inf), np.nextafter(special, -np.inf)])
    return np.concatenate([np.radians(np.linspace(-100.0, 100.0, 40001)), special, -special])


def _trig_sweep() -> np.ndarray:
    """Angles for the functions with a sin / cos: the kernel's Cody-Waite reduction is
    documented for |a| < 1e5, so the extremes stop at 1e3 rad."""
    a = _angle_sweep()
    return a[np.abs(a) <= 1e3]


def _lift_curves() -> dict[str, tuple[int, np.ndarray]]:
    return {
        "cubic": airfoil.lift_params(AirfoilParams()),
        "linear": airfoil.lift_params(AirfoilParams(lift_curve="linear")),
        "table_odd": airfoil.lift_params(AirfoilParams(lift_curve=STALL_TABLE)),
        "table_cambered": airfoil.lift_params(AirfoilParams(lift_curve=[(-12.0, -0.9), (-4.0, -0.2), (0.0, 0.25),
                                                                          (6.0, 0.85), (14.0, 1.3), (18.0, 1.1)])),
    }


@functools.cache
def _kernel_version(fn, n_swept: int):
    """A numba loop calling the kernel's version of ``fn`` on ``n_swept`` swept arrays (X, a
    tuple) and constant trailing arguments (c, a tuple); ``out`` gets the (first) result."""
    cf = compiled(fn, PRIMITIVES)
    if n_swept == 1:
        def loop(X, c, out):
            for i in range(out.shape[0]):
                out[i] = cf(X[0][i], *c)
    elif n_swept == 2:
        def loop(X, c, out):
            for i in range(out.shape[0]):
                out[i] = cf(X[0][i], X[1][i], *c)
    else:
        def loop(X, c, out):
            for i in range(out.shape[0]):
                out[i] = cf(X[0][i], X[1][i], X[2][i], *c)
    return numba.njit(loop)


def _both(fn, X: tuple, c: tuple, dtype=np.float64):
    """(kernel, numpy) results of ``fn(*X, *c)``."""
    out = np.empty(X[0].shape[0], dtype=dtype)
    _kernel_version(fn, len(X))(X, c, out)
    with np.errstate(over="ignore"):
        ref = fn(*X, *c)
    return out, np.asarray(ref)


def _assert_ulps(got, want, scale, n_ulp: float, what: str):
    """|got - want| <= n_ulp eps scale (scale: the magnitude of the terms that are rounded)."""
    assert np.all(np.isfinite(got)) and np.all(np.isfinite(want)), what
    err = np.abs(got - want)
    bound = n_ulp * EPS * np.asarray(scale)
    worst = int(np.argmax(err - bound))
    assert np.all(err <= bound), f"{what}: {err[worst]!r} > {bound.flat[worst] if bound.ndim else bound!r} at {worst}"


@NUMBA
@pytest.mark.parametrize("curve", ["cubic", "linear", "table_odd", "table_cambered"])
def test_lift_coefficient_kernel_equals_numpy(curve):
    """C_L of the 3 kinds over +-100 deg and extreme angles.  Linear: one multiply, exact.
    Cubic: the kernel fuses 1 - c^2 / (3 a_s^2) into a multiply-add, 2 ulp of C_L,max.  Table:
    the Hermite basis is fused multiply-adds of terms bounded by the knot values and slopes,
    4 ulp of the largest of them."""
    kind, p = _lift_curves()[curve]
    a = _angle_sweep(p)
    got, want = _both(airfoil.lift_coefficient_of, (a,), (kind, p))
    if curve == "linear":
        np.testing.assert_array_equal(got, want)
    elif curve == "cubic":
        _assert_ulps(got, want, p[0] * p[1], 2, curve)
    else:
        _assert_ulps(got, want, np.abs(p[7:]).max(), 4, curve)
        g2, w2 = _both(airfoil.table_lift_of, (a,), (p,))
        np.testing.assert_array_equal(g2, got)
        np.testing.assert_array_equal(w2, want)


@NUMBA
@pytest.mark.parametrize("curve", ["cubic", "linear", "table_odd"])
def test_lift_residual_force_kernel_equals_numpy(curve):
    """k_v (C_L(a) - C_La a): the kernel fuses the subtraction (an FMA), so the error is one
    rounding of the larger of k_v C_L and k_v C_La a (absolute, since the two cancel near 0)."""
    kind, p = _lift_curves()[curve]
    a = _angle_sweep(p)
    a = a[np.abs(a) <= 1e6]  # k_v C_La a stays finite
    kv = airfoil.dynamic_pressure_area(AirfoilParams(), 250 / 3.6)
    got, want = _both(airfoil.lift_residual_force_of, (a,), (kv, kind, p))
    cl = airfoil.lift_coefficient_of(a, kind, p)
    _assert_ulps(got, want, kv * (np.abs(cl) + np.abs(p[0] * a)), 4, curve)
    if curve == "linear":
        assert np.all(want == 0.0)  # the linear curve has no residual in numpy
    # physics: the residual is the part beyond the slope at 0, small against the linear part
    # for small angles (O(a^3) for the cubic; for a table, up to its round-off, 1e-12 of k_v)
    small = np.abs(a) < 1e-3
    assert np.all(np.abs(want[small]) <= kv * (1e-2 * np.abs(a[small]) + 1e-12))


@NUMBA
def test_drag_coefficient_kernel_equals_numpy():
    """C_D0 + C_L^2 / (pi e AR) over C_L in +-3: one fused multiply-add, 2 ulp of C_D."""
    af = AirfoilParams()
    cl = np.concatenate([np.linspace(-3.0, 3.0, 20001), [0.0, 5e-324, 1e-150, 1e3]])
    inv = airfoil.inverse_drag_denominator(af)
    got, want = _both(airfoil.drag_coefficient_of, (cl,), (af.cd0, inv))
    _assert_ulps(got, want, np.abs(want), 2, "drag")
    assert np.all(want >= af.cd0)


@NUMBA
@pytest.mark.parametrize("curve", ["cubic", "linear", "table_odd"])
def test_normal_force_coefficient_kernel_equals_numpy(curve):
    """C_L cos a + C_D sin a: fdlibm's sin / cos are within 1 ulp of numpy's (libm), the sum is
    fused; 8 ulp of |C_L| + |C_D|."""
    kind, p = _lift_curves()[curve]
    af = AirfoilParams()
    inv = airfoil.inverse_drag_denominator(af)
    a = _trig_sweep()
    got, want = _both(airfoil.normal_force_coefficient_of, (a,), (kind, p, af.cd0, inv))
    cl = airfoil.lift_coefficient_of(a, kind, p)
    cd = airfoil.drag_coefficient_of(cl, af.cd0, inv)
    _assert_ulps(got, want, np.abs(cl) + np.abs(cd), 8, curve)


@NUMBA
@pytest.mark.parametrize("curve", ["cubic", "table_odd"])
def test_actuator_power_kernel_equals_numpy(curve):
    """(I alpha_ddot - M_aero) alpha_dot over angles, rates of both signs and accelerations:
    16 ulp of (|I alpha_ddot| + |hinge gain| (|C_L| + |C_D|)) |alpha_dot| (C_N's 8 ulp, a fused
    multiply-subtract, the product)."""
    kind, p = _lift_curves()[curve]
    af = AirfoilParams()
    inv = airfoil.inverse_drag_denominator(af)
    hg = airfoil.hinge_gain(af, 250 / 3.6)
    g = np.random.default_rng(0)
    a = _trig_sweep()
    n = a.size
    rate = g.standard_normal(n) * 30.0 * 10.0 ** g.integers(-3, 3, n)
    rate[:4] = [0.0, -0.0, 1e-300, -1e-300]
    acc = g.standard_normal(n) * 3e3 * 10.0 ** g.integers(-3, 3, n)
    got, want = _both(airfoil.actuator_power_of, (a, rate, acc), (kind, p, af.inertia, hg, af.cd0, inv))
    cl = airfoil.lift_coefficient_of(a, kind, p)
    cd = airfoil.drag_coefficient_of(cl, af.cd0, inv)
    _assert_ulps(got, want, (np.abs(af.inertia * acc) + abs(hg) * (np.abs(cl) + np.abs(cd))) * np.abs(rate), 16, curve)
    # the public wrapper is the same definition
    np.testing.assert_array_equal(airfoil.actuator_power(a, rate, acc, AirfoilParams(lift_curve=STALL_TABLE)
                                                         if curve == "table_odd" else af, 250 / 3.6), want)


def _uint64_sweep() -> np.ndarray:
    g = np.random.default_rng(1)
    edges = np.array([0, 1, 2, 2**11 - 1, 2**11, 2**53, 2**63 - 1, 2**63, 2**64 - 1, rng.GOLDEN], dtype=np.uint64)
    return np.concatenate([edges, np.arange(20000, dtype=np.uint64),
                           g.integers(0, 2**64 - 1, 50000, dtype=np.uint64, endpoint=True)])


@NUMBA
def test_counter_rng_kernel_equals_numpy_bit_for_bit():
    """SplitMix64 (wrapping integer arithmetic) and the 53-bit uniform (an int -> float
    conversion, + 1/2, times 2^-53: the same IEEE operations) are equal bit for bit.  The
    uniforms are > 0 (log is safe); the top one is 1.0 exactly, not below 1 as ``uniform53``'s
    docstring says: (2^53 - 1) + 1/2 rounds to 2^53 (harmless: log 1 = 0, cos 2 pi = 1)."""
    x = _uint64_sweep()
    got, want = _both(rng.splitmix64, (x,), (), dtype=np.uint64)
    np.testing.assert_array_equal(got, want)
    ug, uw = _both(rng.uniform53, (x,), ())
    np.testing.assert_array_equal(ug, uw)
    assert ug.min() == 0.5 * 2.0**-53 and ug.max() <= 1.0
    assert rng.uniform53(np.uint64(2**64 - 1)) == 1.0
    ug2, uw2 = _both(rng.uniform53, (want,), ())
    np.testing.assert_array_equal(ug2, uw2)


@NUMBA
def test_normal_pair_kernel_equals_numpy():
    """Box-Muller: sqrt(-2 log u1) (cos, sin)(2 pi u2).  The kernel's fdlibm log and its exact
    reduction of 2 pi u2 by quarter turns agree with numpy's libm log / cos / sin to a few ulp:
    8 ulp of the radius (at least 1).  Both components, over the whole range of uniform53
    (including its smallest value, 1.0 and the quarter turns of u2)."""
    u = rng.uniform53(rng.splitmix64(_uint64_sweep()))
    lo, hi = 0.5 * 2.0**-53, 1.0  # uniform53's extremes
    u1 = np.concatenate([u, [lo, hi, 0.5, 0.25, 0.75, lo, hi]])
    u2 = np.concatenate([u[::-1], [0.25, 0.5, 0.75, lo, hi, hi, lo]])
    kc, ks = _pairs_kernel()(u1, u2)
    nc, ns = rng.normal_pair(u1, u2)
    rad = np.sqrt(-2.0 * np.log(u1))
    _assert_ulps(kc, nc, np.maximum(rad, 1.0), 8, "cos")
    _assert_ulps(ks, ns, np.maximum(rad, 1.0), 8, "sin")
    assert abs(nc.mean()) < 0.02 and abs(ns.std() - 1.0) < 0.02  # standard normals


def _pairs_kernel():
    """A numba loop over the kernel's ``normal_pair`` (two results)."""
    pair = compiled(rng.normal_pair, PRIMITIVES)

    def loop(u1, u2):
        c = np.empty(u1.size)
        s = np.empty(u1.size)
        for i in range(u1.size):
            c[i], s[i] = pair(u1[i], u2[i])
        return c, s

    return numba.njit(loop)


@NUMBA
def test_reward_terms_kernel_equals_numpy_exactly():
    """-y^2 / E[y^2], -w_c y_c^2 / E[y_c^2], -w_e a^2: products and one division, no
    multiply-add to fuse: bit for bit over signals of any sign and size and positive norms."""
    g = np.random.default_rng(2)
    n = 30000
    sig = g.standard_normal(n) * 10.0 ** g.integers(-150, 100, n)
    sig[:5] = [0.0, -0.0, 5e-324, 1e150, -1e150]
    norm = 10.0 ** g.uniform(-100, 100, n)
    got, want = _both(reward.road_holding_term, (sig, norm), ())
    np.testing.assert_array_equal(got, want)
    assert np.all(want <= 0.0)
    for w in (0.0, 0.3, 7.0):
        got, want = _both(reward.comfort_term, (sig, norm), (w,))
        np.testing.assert_array_equal(got, want)
    act = np.concatenate([np.linspace(-1.0, 1.0, 2001), [5e-324, 1e100, -1e100]])
    for w in (0.0, 0.1, 3.0):
        got, want = _both(reward.effort_term, (act,), (w,))
        np.testing.assert_array_equal(got, want)


@NUMBA
def test_observation_functions_kernel_equals_numpy():
    """The observation entry value / scale (one multiply: exact) and the hub acceleration
    a_lin + F_res / m (fused multiply-add against numpy's rounded product then rounded sum: the
    product's rounding plus the sum's, at most 2.5 ulp of the larger term; 4 asked)."""
    g = np.random.default_rng(3)
    n = 30000
    val = g.standard_normal(n) * 10.0 ** g.integers(-20, 20, n)
    inv = 10.0 ** g.uniform(-10, 10, n)
    got, want = _both(observation.scaled_value, (val, inv), ())
    np.testing.assert_array_equal(got, want)
    wal = g.standard_normal(n) * 10.0 ** g.integers(-3, 3, n)
    res = g.standard_normal(n) * 10.0 ** g.integers(-3, 3, n)
    inv_mu = 1.0 / 40.0
    got, want = _both(observation.wheel_accel_of, (wal, res), (inv_mu,))
    _assert_ulps(got, want, np.maximum(np.abs(wal), np.abs(res * inv_mu)), 4, "wheel_accel")


SWEPT = {
    "aero_env.airfoil.lift_coefficient_of", "aero_env.airfoil.table_lift_of",
    "aero_env.airfoil.lift_residual_force_of", "aero_env.airfoil.drag_coefficient_of",
    "aero_env.airfoil.normal_force_coefficient_of", "aero_env.airfoil.actuator_power_of",
    "aero_env.rng.splitmix64", "aero_env.rng.uniform53", "aero_env.rng.normal_pair",
    "aero_env.reward.road_holding_term", "aero_env.reward.comfort_term", "aero_env.reward.effort_term",
    "aero_env.observation.wheel_accel_of", "aero_env.observation.scaled_value",
}


@NUMBA
def test_every_function_the_kernel_compiles_has_a_parity_sweep():
    """The documented functions in the kernel -- every helper of ``numba_step`` that is a
    compiled elementwise function, and the elementwise functions they call -- are exactly the
    ones swept above: a new one must get a sweep (and an entry in KERNEL_HELPERS)."""
    by_code = {}
    for name, mod in list(sys.modules.items()):
        if name.startswith("aero_env") and mod is not None:
            for obj in vars(mod).values():
                if inspect.isfunction(obj) and getattr(obj, "__aero_elementwise__", False):
                    by_code[obj.__code__] = obj
    todo = [by_code[v.py_func.__code__] for v in vars(numba_step).values()
            if getattr(getattr(v, "py_func", None), "__code__", None) in by_code]
    found = {}
    while todo:
        fn = todo.pop()
        found[f"{fn.__module__}.{fn.__name__}"] = fn
        todo += [g for n in fn.__code__.co_names
                 if getattr(g := fn.__globals__.get(n), "__aero_elementwise__", False) and g not in found.values()]
    assert set(found) == SWEPT
    assert {f"{f.__module__}.{f.__name__}" for f in KERNEL_HELPERS.values()} <= SWEPT
    assert set(_elementwise_functions()) == SWEPT  # and the four modules define no unswept one


# ---------------------------------------------------------------- public parameters reach both backends
STEPS = 200  # 1 s at 200 Hz
PERF_KEYS = ("J_RH", "J_C", "road_holding_improvement_pct", "comfort_improvement_pct", "power_rms_w",
             "tire_deflection_rms_m", "chassis_accel_rms_mps2", "alpha_saturation_fraction", "wheel_liftoff_fraction")

#: variant: (gym.make keywords, what must change against the default, what must stay bit for bit)
VARIANTS = {
    "lift_linear": ({"airfoil": {"lift_curve": "linear"}}, ("rewards", "obs", "metrics"), ()),
    "lift_table": ({"airfoil": {"lift_curve": STALL_TABLE}}, ("rewards", "obs", "metrics"), ()),
    "cl_max": ({"airfoil": {"cl_max": 0.9}}, ("rewards", "obs", "metrics"), ()),
    "reward_variance": ({"reward": "variance"}, ("rewards",), ("obs", "metrics")),
    "comfort_weight": ({"comfort_weight": 0.5}, ("rewards",), ("obs", "metrics")),
    "effort_weight": ({"effort_weight": 0.2}, ("rewards",), ("obs", "metrics")),
    "sensor_noise": ({"sensor_noise": 0.05}, ("obs",), ("rewards", "metrics")),
    "full_state": ({"observation": "full_state"}, ("obs",), ("rewards", "metrics")),
    "streaming_metrics": ({"metrics": "streaming"}, ("metrics",), ("rewards", "obs")),
}


@functools.cache
def _episode(backend: str, variant: str | None, env_id: str = ENV_ID) -> dict[str, np.ndarray]:
    """One seeded 1 s episode with fixed pseudo-random actions in +-1.5 (saturating)."""
    kw = dict(VARIANTS[variant][0]) if variant else {}
    env = gym.make(env_id, backend=backend, duration_s=STEPS / 200.0, **kw)
    assert env.unwrapped.core.backend == backend
    obs, _ = env.reset(seed=3)
    corners = env.action_space.shape[0]
    actions = np.random.default_rng(7).uniform(-1.5, 1.5, (STEPS, corners)).astype(np.float32)
    rewards, observations = [], [obs]
    for a in actions:
        obs, r, _, truncated, info = env.step(a)
        rewards.append(r)
        observations.append(obs)
    assert truncated
    m = info["metrics"]
    assert m["alpha_saturation_fraction"] > 0.1  # the actions reach the actuator stop
    env.close()
    return {"rewards": np.array(rewards), "obs": np.array(observations),
            "metrics": np.array([m[k] for k in PERF_KEYS])}


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _check_follows(backend: str, variant: str, env_id: str = ENV_ID):
    _, changes, keeps = VARIANTS[variant]
    got, base = _episode(backend, variant, env_id), _episode(backend, None, env_id)
    for key in changes:
        assert not _same(got[key], base[key]), f"{variant} does not change the {key} on {backend}"
    for key in keeps:
        assert _same(got[key], base[key]), f"{variant} changes the {key} on {backend}"


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_numpy_backend_follows_public_parameter(variant):
    """The parameter reaches the numpy simulation (what it drives changes; what it does not
    drive -- e.g. the car under a different reward, the rewards under sensor noise -- stays
    bit for bit)."""
    _check_follows("numpy", variant)


@NUMBA
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_numba_backend_follows_public_parameter_like_numpy(variant):
    """The same on the numba kernel, and the two backends agree: rewards to 1e-9 relative to
    their scale, observations to float32 resolution, metrics to 1e-9."""
    _check_follows("numba", variant)
    a, b = _episode("numba", variant), _episode("numpy", variant)
    assert np.abs(a["rewards"] - b["rewards"]).max() <= 1e-9 * np.abs(b["rewards"]).max()
    np.testing.assert_allclose(a["obs"], b["obs"], rtol=2.0**-22, atol=1e-12)
    np.testing.assert_allclose(a["metrics"], b["metrics"], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_full_car_numpy_backend_follows_public_parameter(variant):
    """The full car (four corners, the numpy backend): each parameter reaches what it drives, only that."""
    _check_follows("numpy", variant, aero_env.FULL_CAR_ENV_ID)


@NUMBA
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_full_car_numba_backend_follows_public_parameter_like_numpy(variant):
    """The full car on the block-sparse kernel (``kernels.sparse_step``, generated from the model's
    sparsity) follows each parameter as the numpy backend does, and the two agree: rewards to 1e-9 relative
    to their scale, observations to float32 resolution, metrics to 1e-9.  Not bit for bit: the kernel fuses
    multiply-adds and sums each state's transition over its inputs in one pass (``kernels.sparsity``),
    numpy sums the products block by block; measured: states 3e-13 relative, metrics 4e-13."""
    fc = aero_env.FULL_CAR_ENV_ID
    _check_follows("numba", variant, fc)
    a, b = _episode("numba", variant, fc), _episode("numpy", variant, fc)
    assert np.abs(a["rewards"] - b["rewards"]).max() <= 1e-9 * np.abs(b["rewards"]).max()
    np.testing.assert_allclose(a["obs"], b["obs"], rtol=2.0**-22, atol=1e-12)
    np.testing.assert_allclose(a["metrics"], b["metrics"], rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------- an edit of the source edits the simulation
_RUN = r"""
import json, sys
import numpy as np, gymnasium as gym
import aero_env
from aero_env.kernels import cache, numba_step
assert aero_env.__file__.startswith(sys.argv[1]), aero_env.__file__
out = {"digest": cache.dependency_digest()}
for backend in ("numba", "numpy"):
    for name, kw in (("default", {}), ("linear", {"airfoil": {"lift_curve": "linear"}})):
        env = gym.make("AeroQuarterCar-v0", backend=backend, duration_s=0.5, **kw)
        o, _ = env.reset(seed=5)
        acts = np.random.default_rng(9).uniform(-1.5, 1.5, (100, 1)).astype(np.float32)
        rs, obs = [], [o.tolist()]
        for a in acts:
            o, r, _, _, _ = env.step(a)
            rs.append(r)
            obs.append(o.tolist())
        out[f"{backend}/{name}"] = {"rewards": rs, "obs": obs}
st = numba_step.step_serial.stats
out["cache_hits"], out["cache_misses"] = sum(st.cache_hits.values()), sum(st.cache_misses.values())
print(json.dumps(out))
"""
_EDITS = {  # file: (original line, edited line)
    "reward.py": ("    return -(signal * signal) / norm\n", "    return 2.0 * (-(signal * signal) / norm)\n"),
    "airfoil.py": ("        return p[0] * c * (1.0 - c * c * p[2])\n", "        return p[0] * a\n"),
}


def _run_copy(pkg: Path, cache_dir: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("AERO_ENV_")}
    env.update(PYTHONPATH=str(pkg), NUMBA_CACHE_DIR=str(cache_dir))
    out = subprocess.run([sys.executable, "-c", _RUN, str(pkg)], capture_output=True, text=True, env=env, cwd=pkg,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    for key, val in res.items():
        if isinstance(val, dict):
            res[key] = {k: np.array(v) for k, v in val.items()}
    return res


@NUMBA
def test_editing_a_documented_function_edits_both_backends_and_the_cached_kernel(tmp_path):
    """A copy of the package with two documented functions edited -- the road-holding reward
    term doubled and the cubic lift branch replaced by the linear curve C_La a -- runs on both
    backends: every reward is exactly twice the unedited copy's, and the default (cubic) car
    now is the linear car.  The edit changes the numba cache stamp; restoring the source in
    the same place, with the same cache directory, recompiles (the stale edited kernel is not
    loaded) and gives the unedited results, which a third run then loads from the cache.
    Two kernel compilations in all."""
    pkg = tmp_path / "pkg"
    shutil.copytree(Path(aero_env.__file__).parent, pkg / "aero_env", ignore=shutil.ignore_patterns("__pycache__"))
    cache_dir = tmp_path / "numba_cache"
    originals = {}
    for name, (old, new) in _EDITS.items():
        path = pkg / "aero_env" / name
        text = path.read_text()
        assert text.count(old) == 1, (name, old)
        originals[path] = text
        path.write_text(text.replace(old, new))

    edited = _run_copy(pkg, cache_dir)
    for path, text in originals.items():
        path.write_text(text)
    restored = _run_copy(pkg, cache_dir)
    reloaded = _run_copy(pkg, cache_dir)

    from aero_env.kernels import cache

    assert edited["cache_misses"] > 0 and restored["cache_misses"] > 0  # the stamp invalidated the edited kernel
    assert reloaded["cache_hits"] > 0 and reloaded["cache_misses"] == 0
    assert edited["digest"] != restored["digest"] == reloaded["digest"] == cache.dependency_digest()
    for backend in ("numba", "numpy"):
        lin = restored[f"{backend}/linear"]
        # reward x 2 with the same physics: exactly twice, the observations bit for bit
        np.testing.assert_array_equal(edited[f"{backend}/linear"]["rewards"], 2.0 * lin["rewards"])
        np.testing.assert_array_equal(edited[f"{backend}/linear"]["obs"], lin["obs"])
        # the edited cubic branch is the linear curve: the default car is now the linear car
        np.testing.assert_allclose(edited[f"{backend}/default"]["rewards"], 2.0 * lin["rewards"], rtol=1e-12, atol=0)
        np.testing.assert_allclose(edited[f"{backend}/default"]["obs"], lin["obs"], rtol=1e-6, atol=1e-9)
        assert not np.allclose(restored[f"{backend}/default"]["obs"], lin["obs"], rtol=1e-3, atol=1e-3)
        for name in ("default", "linear"):
            for key in ("rewards", "obs"):
                np.testing.assert_array_equal(reloaded[f"{backend}/{name}"][key], restored[f"{backend}/{name}"][key])
    # the restored copy is this checkout: its rewards are the in-process ones (and the two backends agree)
    for name, kw in (("default", {}), ("linear", {"airfoil": {"lift_curve": "linear"}})):
        for backend in ("numba", "numpy"):
            env = gym.make(ENV_ID, backend=backend, duration_s=0.5, **kw)
            env.reset(seed=5)
            acts = np.random.default_rng(9).uniform(-1.5, 1.5, (100, 1)).astype(np.float32)
            rs = np.array([env.step(a)[1] for a in acts])
            np.testing.assert_array_equal(restored[f"{backend}/{name}"]["rewards"], rs)
        a, b = restored[f"numba/{name}"]["rewards"], restored[f"numpy/{name}"]["rewards"]
        assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max()
