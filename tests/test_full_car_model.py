"""The full car's model (aero_env.full_car): decoupling, closed forms, the delay, Lyapunov, bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from aero_env.dynamics import OUT, build_discrete_model, continuous_plant
from aero_env.full_car.blocks import full_car, mass_stiffness_damping
from aero_env.full_car.discrete import build_full_car_discrete_model, passive_output_covariance, reduced_lyapunov
from aero_env.lyapunov import balancing
from aero_env.full_car.params import CORNERS, FullCarParams, TwoTrackRoadParams
from aero_env.full_car.plant import continuous_full_car_plant
from aero_env.full_car.road import two_track_road
from aero_env.linear_model import NamedStateSpace, quarter_car
from aero_env.params import AirfoilParams, QuarterCarParams, ServoParams
from aero_env.road import sigma_for_iri

V = 200.0 / 3.6  # m/s
ALPHA_R = 0.15  # 1/m
FREQ = np.logspace(-1, 2, 200)  # Hz, 0.1-100 Hz
#: Corner patterns of the body's modes (heave, pitch, roll) and of the warp the rigid body cannot take.
PATTERNS = {"heave": (1, 1, 1, 1), "pitch": (1, 1, -1, -1), "roll": (1, -1, 1, -1)}
WARP = np.array([1.0, -1.0, -1.0, 1.0])
#: Each corner's transfer functions of the quarter car: (full-car output, full-car input, quarter-car output, input).
CORNER_TFS = (("tire_deflection", "road_height"), ("tire_deflection", "lift_force"),
              ("chassis_accel", "road_height"))


def _pattern_response(fc, out, inp, pattern):
    return sum(w * fc.frequency_response(out, f"{c}_{inp}", FREQ) for c, w in zip(CORNERS, pattern, strict=True))


def _warp_response(car: QuarterCarParams, out: str, inp: str) -> np.ndarray:
    """A corner's response in the warp pattern: the wheel on a body that does not move (closed form)."""
    s = 2j * math.pi * FREQ
    wheel = 1.0 / (car.unsprung_mass * s**2 + car.damping * s + car.spring_stiffness + car.tire_stiffness)
    if out == "chassis_accel":
        return np.zeros_like(s)
    return wheel * car.tire_stiffness - 1.0 if inp == "road_height" else wheel


def _rel(a, b):
    return float(np.max(np.abs(a - b) / np.abs(b)))


# --------------------------------------------------------------------------------------------------------
# decoupling
def test_decoupled_body_modes_move_every_corner_like_the_quarter_car():
    """I_y = M_s a b, I_x = M_s (t/2)^2, f = 0.5, no bars: heave, pitch and roll corner patterns of the road
    or of the lift move each corner exactly like Table I's quarter car (3 patterns x 4 corners x 3 TFs)."""
    car = FullCarParams().decoupled()
    fc, qc = full_car(car), quarter_car(car.corner_quarter_car(0))
    assert car.corner_quarter_car(0) == QuarterCarParams()
    worst = 0.0
    for out, inp in CORNER_TFS:
        ref = qc.frequency_response(out, inp, FREQ)
        for pattern in PATTERNS.values():
            for i, c in enumerate(CORNERS):
                worst = max(worst, _rel(_pattern_response(fc, f"{c}_{out}", inp, pattern), pattern[i] * ref))
    assert worst < 1e-9, worst


def test_decoupled_single_corner_is_three_quarters_quarter_car_and_a_quarter_warp():
    """A rigid body has 3 degrees of freedom for 4 corners: a single corner's input is 1/4 of each of the
    heave, pitch, roll and warp patterns, so its own response is (3 H_qc + H_warp) / 4 and every other
    corner's is +-(H_warp - H_qc) / 4, with H_warp the wheel on a motionless body (closed form; 0 for the
    body's acceleration)."""
    car = FullCarParams().decoupled()
    fc, qc = full_car(car), quarter_car(car.corner_quarter_car(0))
    worst = 0.0
    for out, inp in CORNER_TFS:
        h_qc, h_w = qc.frequency_response(out, inp, FREQ), _warp_response(car.corner, out, inp)
        for j, cj in enumerate(CORNERS):  # the excited corner
            for i, ci in enumerate(CORNERS):
                # e_j = 1/4 sum_P P_j P over the orthogonal patterns (heave, pitch, roll, warp)
                body = sum(p[i] * p[j] for p in PATTERNS.values())
                expected = 0.25 * (body * h_qc + WARP[i] * WARP[j] * h_w)
                got = fc.frequency_response(f"{ci}_{out}", f"{cj}_{inp}", FREQ)
                worst = max(worst, float(np.max(np.abs(got - expected))) / float(np.max(np.abs(h_qc))))
    assert worst < 1e-9, worst


# --------------------------------------------------------------------------------------------------------
# closed forms of the coupled default car
def _two_dof(sprung: float, car: QuarterCarParams) -> tuple[float, float]:
    """Undamped frequencies [Hz] of a quarter car of sprung mass ``sprung`` (tyre compliant)."""
    k, kt, m = car.spring_stiffness, car.tire_stiffness, car.unsprung_mass
    p = k / sprung + (k + kt) / m
    disc = math.sqrt(p * p - 4.0 * k * kt / (sprung * m))
    return math.sqrt(0.5 * (p - disc)) / (2 * math.pi), math.sqrt(0.5 * (p + disc)) / (2 * math.pi)


def test_default_car_natural_frequencies_against_closed_forms():
    """Default (coupled: I_y / (M_s a b) = 1.10, I_x / (M_s (t/2)^2) = 0.67) car, undamped, tyres compliant:
    with f = 0.5 each body mode and its wheel pattern is a 2-DOF quarter car of sprung mass M_s / 4 (heave),
    I_y / (4 a^2) (pitch), I_x / t^2 (roll); the warp pattern is the wheel alone, sqrt((k + k_t) / m)."""
    car = FullCarParams()
    assert car.pitch_dynamic_index == pytest.approx(2300.0 / (1240.0 * 1.3 * 1.3))
    M, K, _ = mass_stiffness_damping(car)
    got = np.sort(np.sqrt(scipy.linalg.eigh(K, M, eigvals_only=True)) / (2 * math.pi))
    qc = car.corner
    heave, pitch = _two_dof(car.sprung_mass / 4, qc), _two_dof(car.pitch_inertia / (4 * car.a**2), qc)
    roll = _two_dof(car.roll_inertia / car.track_front**2, qc)
    warp = math.sqrt((qc.spring_stiffness + qc.tire_stiffness) / qc.unsprung_mass) / (2 * math.pi)
    expected = np.sort([*heave, *pitch, *roll, warp])
    assert np.max(np.abs(got / expected - 1)) < 1e-12
    # the body modes (low three) are distinct: the default car is coupled (not three equal quarter cars)
    assert got[0] < got[1] < got[2] and got[2] / got[0] > 1.2


def test_anti_roll_bars_add_their_roll_stiffness():
    """Body roll with the wheels held: moment = (k t^2 + K_f) + (k t^2 + K_r) per rad (springs and bars)."""
    car = FullCarParams(front_roll_stiffness=2.0e4, rear_roll_stiffness=1.0e4)
    _, K, _ = mass_stiffness_damping(car)
    t, k = car.track_front, car.corner.spring_stiffness
    assert K[2, 2] == pytest.approx(2 * (k * t * t / 2) + 3.0e4, rel=1e-14)
    assert K[0, 2] == pytest.approx(0.0, abs=1e-9) and K[1, 2] == pytest.approx(0.0, abs=1e-9)


# --------------------------------------------------------------------------------------------------------
# the road: the rear wheels meet the front wheels' tracks a wheelbase later
def _butterworth(band_hz: float, order: int = 8):
    z, p, k = scipy.signal.butter(order, 2 * math.pi * band_hz, analog=True, output="zpk")
    return [np.real(m) for m in scipy.signal.zpk2ss(z, p, k)]


def test_model_road_block_is_the_road_blocks_exact_discretisation():
    car, road = FullCarParams(), TwoTrackRoadParams()
    m = build_full_car_discrete_model(car, road, AirfoilParams(), ServoParams(), V, ALPHA_R, 0.005, 5)
    rb = two_track_road(road, ALPHA_R, V, car.wheelbase)
    rd = m.slices["ROAD"]
    assert np.max(np.abs(m.Ad[rd, rd] - scipy.linalg.expm(rb.system.A * 0.005))) < 1e-12
    assert m.pade_order == rb.pade_order == 8 and m.delay_error <= road.delay_tolerance
    assert m.delay_s == pytest.approx(car.wheelbase / V)


def test_rear_wheels_meet_the_front_wheels_road_one_wheelbase_later():
    """Simulate the exactly discretised road block (sampled at tau / 20) on a realisation; the rear tracks,
    band-limited like the front ones (8th-order Butterworth at 20 Hz, in continuous time, so nothing aliases),
    equal the front tracks tau = L / V earlier: relative RMS error below the stated tolerance (1e-3).
    Unfiltered the rear road differs by its out-of-band phase (~18 % RMS: same spectrum, Pade phase above 30 Hz)."""
    car, road = FullCarParams(), TwoTrackRoadParams()
    rb = two_track_road(road, ALPHA_R, V, car.wheelbase)
    s, (Af, Bf, Cf, _) = rb.system, _butterworth(20.0)
    nr, nf = s.A.shape[0], Af.shape[0]
    n = nr + 4 * nf
    A, Cy, G = np.zeros((n, n)), np.zeros((4, n)), np.zeros((n, s.B.shape[1]))
    A[:nr, :nr], G[:nr] = s.A, s.B
    for i in range(4):
        b = slice(nr + i * nf, nr + (i + 1) * nf)
        A[b, :nr], A[b, b], Cy[i, b] = np.outer(Bf[:, 0], s.C[i]), Af, Cf[0]
    K = 20
    dt = rb.delay_s / K
    from aero_env.dynamics import covariance_factor, van_loan_covariance, zoh

    Ad, _ = zoh(A, G, dt)
    L = covariance_factor(sum(van_loan_covariance(A, G[:, j], 2 * ALPHA_R * V, dt) for j in range(G.shape[1])))
    rng = np.random.default_rng(0)
    x, ys = np.zeros((32, n)), []
    for _ in range(12000):
        x = x @ Ad.T + rng.standard_normal((32, L.shape[1])) @ L.T
        ys.append(x @ Cy.T)
    y = np.array(ys[1000:])
    for front, rear in ((0, 2), (1, 3)):
        err = y[K:, :, rear] - y[:-K, :, front]
        rel = math.sqrt(float((err**2).mean() / (y[:, :, front] ** 2).mean()))
        assert rel < road.delay_tolerance, rel
        assert rel < 1e-4  # measured 2.0e-5: the error is largest (7.7e-4) only near the band's edge
    # and the delay chain's frequency response meets the tolerance over the band
    f = np.linspace(0.1, road.delay_band_hz, 300)
    for inp in s.inputs:
        hf, hr = s.frequency_response("fl_road_height", inp, f), s.frequency_response("rl_road_height", inp, f)
        assert np.max(np.abs(hr - hf * np.exp(-2j * math.pi * f * rb.delay_s)) / np.abs(hf)) <= road.delay_tolerance


def test_track_coherence_and_spectra():
    """Coherent tracks: each is exactly the eq. (6) process; their coherence is 1 / (1 + (n / n_c)^2)."""
    road = TwoTrackRoadParams(track_relation="coherent")
    s = two_track_road(road, ALPHA_R, V, 2.6).system
    f = np.logspace(-2, 2, 50)
    H = np.array([[s.frequency_response(o, i, f) for i in s.inputs] for o in ("fl_road_height", "fr_road_height")])
    S_l, S_r = (np.abs(H[0]) ** 2).sum(0), (np.abs(H[1]) ** 2).sum(0)
    w, a = 2 * math.pi * f, ALPHA_R * V
    assert np.max(np.abs(S_l * (w**2 + a**2) - 1)) < 1e-12 and np.max(np.abs(S_r / S_l - 1)) < 1e-12
    coherence = (H[0] * np.conj(H[1])).sum(0).real / S_l
    n_spatial = f / V
    assert np.max(np.abs(coherence - 1 / (1 + (n_spatial / road.coherence_wavenumber) ** 2))) < 1e-12


# --------------------------------------------------------------------------------------------------------
# Lyapunov against simulation; identical tracks
def _simulate(m, chains, steps, burn, seed, rows):
    rng = np.random.default_rng(seed)
    L = m.noise_factor
    x, out = np.zeros((chains, m.n_states)), np.empty((steps, chains, rows.shape[0]))
    for k in range(burn + steps):
        x = x @ m.Ad.T + rng.standard_normal((chains, L.shape[1])) @ L.T
        if k >= burn:
            out[k - burn] = x @ rows.T
    return out


def test_lyapunov_variances_of_the_passive_default_car_against_a_long_simulation():
    """Passive default car on the coherent road: the sample variances of a long simulation of the discrete
    model equal the continuous Lyapunov variances within 4 Monte-Carlo standard errors, the standard error
    from the exact autocovariance (SE^2 = 2 sum_k R_k^2 / (chains * steps), Gaussian signals)."""
    car, road = FullCarParams(), TwoTrackRoadParams()
    m = build_full_car_discrete_model(car, road, AirfoilParams(), ServoParams(), V, ALPHA_R, 0.005, 5)
    cp = continuous_full_car_plant(car, road, AirfoilParams(), ServoParams(), V, ALPHA_R)
    names = ("fl_tire_deflection", "rr_tire_deflection", "fl_chassis_accel", "rl_suspension_deflection",
             "heave_accel", "pitch_accel", "roll_accel", "rr_road_height", "fr_road_holding_signal")
    rows = np.array([m.C_out[m.out(nm)] for nm in names])
    var_lyap = np.diag(passive_output_covariance(cp, rows, ALPHA_R * V))
    chains, steps = 64, 6000
    y = _simulate(m, chains, steps, 1000, 7, rows)
    var_sim = (y**2).mean(axis=(0, 1))
    # exact autocovariance of the discrete chain: R_k = c Ad^k P c^T, P its stationary covariance
    # (solved balanced, as the continuous one is: unbalanced, it loses ~2e-6 with OpenBLAS's Haswell kernels)
    t = balancing(m.Ad)
    Lb = m.noise_factor / t[:, None]
    P = scipy.linalg.solve_discrete_lyapunov(m.Ad / t[:, None] * t[None, :], Lb @ Lb.T) * np.outer(t, t)
    R, Z = [], P @ rows.T
    for _ in range(400):  # 2 s: the slowest mode (-2.9 1/s) has decayed by e^-5.8
        R.append(np.einsum("ij,ji->i", rows, Z))
        Z = m.Ad @ Z
    R = np.array(R)
    se = np.sqrt(2 * (R[0] ** 2 + 2 * (R[1:] ** 2).sum(0)) / (chains * steps))
    z = (var_sim - var_lyap) / se
    assert np.all(np.abs(z) < 4.0), dict(zip(names, z, strict=True))
    assert np.max(np.abs(R[0] / var_lyap - 1)) < 1e-6  # discrete (whole state) and continuous Lyapunov agree


def test_identical_tracks_give_no_roll():
    """Identical tracks: no roll.  In continuous time the noise does not reach the roll (< 1e-12 relative); the
    discrete model's roll is round-off of its matrix exponential: measured 6.6e-10 of the heave for sigma = 1 m
    (one BLAS thread), i.e. 3.5e-12 rad on the IRI 3.5 road (sigma = 5.3 mm)."""
    car, road = FullCarParams(), TwoTrackRoadParams(track_relation="identical")
    cp = continuous_full_car_plant(car, road, AirfoilParams(), ServoParams(), V, ALPHA_R)
    f = np.logspace(-1, 2, 50)
    ss = NamedStateSpace(cp.A, cp.b_noise, cp.C_out, np.zeros((cp.C_out.shape[0], 1)), cp.states, ("noise",),
                         cp.outputs)
    heave = np.abs(ss.frequency_response("heave_accel", "noise", f)).max()
    assert np.abs(ss.frequency_response("roll_accel", "noise", f)).max() < 1e-12 * heave
    m = build_full_car_discrete_model(car, road, AirfoilParams(), ServoParams(), V, ALPHA_R, 0.005, 5)
    idx = [m.state_names.index(s) for s in ("phi", "phi_dot", "passive_phi", "passive_phi_dot")]
    rows = np.eye(m.n_states)[idx + [m.state_names.index("z")]]
    y = _simulate(m, 8, 2000, 0, 3, rows)  # sigma = 1 m
    heave = np.abs(y[..., 4]).max()
    assert heave > 0.1 and np.max(np.abs(y[..., :4])) < 1e-9 * heave
    assert np.max(np.abs(y[..., :4])) * sigma_for_iri(3.5) < 1e-11


# --------------------------------------------------------------------------------------------------------
# passive normalisers
@pytest.mark.parametrize("relation", ["identical", "independent"])
def test_normalisers_are_the_discrete_chains_stationary_mean_squares(relation):
    """rh_norm, comfort_norm (continuous Lyapunov, reduced and balanced) = the stationary mean squares of the
    discrete model's chain (discrete Lyapunov of Ad and the Van Loan noise covariance, on the same states)."""
    car, road = FullCarParams(), TwoTrackRoadParams(track_relation=relation)
    m = build_full_car_discrete_model(car, road, AirfoilParams(), ServoParams(), V, ALPHA_R, 0.005, 5)
    for norms, signal in ((m.rh_norm, "road_holding_signal"), (m.comfort_norm, "comfort_signal")):
        for i, c in enumerate(CORNERS):
            r = m.C_out[m.out(f"{c}_{signal}")]
            keep = np.flatnonzero((np.abs(m.Ad[r != 0]).sum(0) + (r != 0)) > 0)
            for _ in range(3):  # the states this row depends on over three steps (closed set)
                keep = np.flatnonzero(np.abs(m.Ad[keep]).sum(0) + np.isin(np.arange(m.n_states), keep))
            Adk, Lk = m.Ad[np.ix_(keep, keep)], m.noise_factor[keep]
            t = np.diag(scipy.linalg.matrix_balance(Adk, permute=False, separate=False)[1])
            P = scipy.linalg.solve_discrete_lyapunov(Adk / t[:, None] * t, (Lk / t[:, None]) @ (Lk / t[:, None]).T)
            rk = r[keep] * t
            assert rk @ P @ rk == pytest.approx(norms[i], rel=1e-6)  # measured <= 2.2e-7


def test_decoupled_normalisers_on_identical_tracks_are_the_quarter_cars():
    """Identical tracks move the car in heave and pitch only (no roll, no warp) even with the rear delay, so with
    decoupled parameters every corner is Table I's quarter car on an eq. (6) road: its normalisers equal the
    quarter car's (the quarter car's plant, dynamics.continuous_plant, by the same reduced Lyapunov) to 1e-9."""
    car, road = FullCarParams().decoupled(), TwoTrackRoadParams(track_relation="identical")
    m = build_full_car_discrete_model(car, road, AirfoilParams(), ServoParams(), V, ALPHA_R, 0.005, 5)
    a = ALPHA_R * V
    cp = continuous_plant(QuarterCarParams(), AirfoilParams(), ServoParams(), V, a, a)
    rows = cp["C_out"][[OUT["road_holding_signal"], OUT["comfort_signal"]]]
    rh_qc, cs_qc = np.diag(reduced_lyapunov(cp["A"], cp["b_noise"][:, None], rows, 2 * a))
    assert np.max(np.abs(m.rh_norm / rh_qc - 1)) < 1e-9
    assert np.max(np.abs(m.comfort_norm / cs_qc - 1)) < 2e-9  # measured 1.5e-9: the Lyapunov solves' accuracy
    # dynamics.build_discrete_model solves the quarter car's Lyapunov on its whole 21-state plant unbalanced:
    # it is 6.4e-6 off (the weight filters' output gains are ~1e9); within that it agrees too
    qd = build_discrete_model(QuarterCarParams(), AirfoilParams(), ServoParams(), V, ALPHA_R, 0.005, 5)
    assert np.max(np.abs(m.rh_norm / qd.rh_norm - 1)) < 2e-5
    assert np.max(np.abs(m.comfort_norm / qd.comfort_norm - 1)) < 2e-5


def test_per_corner_inputs_and_midpoint_maps():
    car, road = FullCarParams(), TwoTrackRoadParams()
    m = build_full_car_discrete_model(car, road, AirfoilParams(), ServoParams(), V, ALPHA_R, 0.005, 5)
    qd = build_discrete_model(car.corner, AirfoilParams(), ServoParams(), V, ALPHA_R, 0.005, 5)
    assert m.Bu.shape == (m.n_states, 4) and m.G_res.shape == (5, m.n_states, 4) and m.E_mid.shape == (5, 4, 5)
    assert np.array_equal(m.E_mid, np.broadcast_to(qd.E_mid[:, None, :], (5, 4, 5)))
    # corner i's command moves only corner i's chain among the chains; the twin never
    for i in range(4):
        chains = np.zeros(m.n_states, dtype=bool)
        chains[m.slices["AERO"]] = True
        own = np.zeros(m.n_states, dtype=bool)
        own[m.slices["AERO"].start + 4 * i:m.slices["AERO"].start + 4 * i + 4] = True
        assert np.all(m.Bu[chains & ~own, i] == 0) and np.any(m.Bu[own, i] != 0)
        assert np.all(m.Bu[m.slices["TWIN"], i] == 0) and np.all(m.G_res[:, m.slices["TWIN"], i] == 0)
    assert m.n_states == 96 and m.kv == pytest.approx(qd.kv)


def test_passive_twin_follows_the_car():
    car, road = FullCarParams(), TwoTrackRoadParams()
    m = build_full_car_discrete_model(car, road, AirfoilParams(), ServoParams(), V, ALPHA_R, 0.005, 5)
    c, t = m.slices["CAR"], m.slices["TWIN"]
    y = _simulate(m, 4, 500, 0, 5, np.eye(m.n_states)[np.r_[c.start:c.stop, t.start:t.stop]])
    assert np.max(np.abs(y[..., :14] - y[..., 14:])) <= 1e-12 * np.max(np.abs(y[..., :14]))


# --------------------------------------------------------------------------------------------------------
# bounds
@pytest.mark.parametrize(("cls", "field", "value"), [
    (FullCarParams, "wheelbase", 9.0), (FullCarParams, "front_weight_fraction", 1.5),
    (FullCarParams, "pitch_inertia", -1.0), (FullCarParams, "roll_inertia", float("nan")),
    (FullCarParams, "front_roll_stiffness", -5.0), (FullCarParams, "track_rear", True),
    (TwoTrackRoadParams, "track_relation", "bogus"), (TwoTrackRoadParams, "coherence_wavenumber", 0.0),
    (TwoTrackRoadParams, "delay_tolerance", 1.0), (TwoTrackRoadParams, "max_pade_order", 2.5),
])
def test_bad_parameters_name_the_field_and_the_value(cls, field, value):
    with pytest.raises(ValueError, match=rf"{cls.__name__}\.{field} .*{value!r}"):
        cls(**{field: value})


def test_a_delay_beyond_the_pade_orders_is_refused():
    road = TwoTrackRoadParams(max_pade_order=4)
    with pytest.raises(ValueError, match=r"max_pade_order = 4"):
        two_track_road(road, ALPHA_R, V, 2.6)


def test_corner_quarter_car_and_derived_values():
    car = FullCarParams(front_weight_fraction=0.6)
    assert car.a == pytest.approx(0.4 * 2.6) and car.b == pytest.approx(0.6 * 2.6)
    assert car.corner_sprung_masses == pytest.approx((372.0, 372.0, 248.0, 248.0))
    assert sum(car.corner_sprung_masses) == pytest.approx(1240.0)
    assert car.corner_quarter_car(2).sprung_mass == pytest.approx(248.0)
