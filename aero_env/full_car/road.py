"""The two-track road: left and right eq. (6) tracks, their coherence, the rear wheels' delay.

Each track is the paper's eq. (6) process, first order in space with pole alpha_r [1/m]:
in time dz/dt = -alpha_r V z + w, w white of intensity 2 alpha_r V sigma^2, so its
variance is sigma^2 at any speed.  The tracks' relation (``TwoTrackRoadParams.track_relation``):

* ``"independent"``: two independent processes (2 states, noises ``road_noise_left/right``);
* ``"identical"``: one process under both sides (1 state, noise ``road_noise``);
* ``"coherent"``: left = c + d, right = c - d with c, d independent, c = H_c r_c and
  d = H_d r_d, r_c, r_d eq. (6) processes, H_c = (s + sqrt2 w_c) / (sqrt2 (s + w_c)),
  H_d = s / (sqrt2 (s + w_c)), w_c = 2 pi n_c V.  |H_c|^2 + |H_d|^2 = 1, so each track is
  exactly the eq. (6) process, and the coherence of the tracks is
  gamma = (|H_c|^2 - |H_d|^2) = 1 / (1 + (n / n_c)^2) at wavenumber n [cycles/m]
  (4 states, noises ``road_noise_common/differential``).

The rear wheels meet the front wheels' tracks tau = L / V later.  The delay is a Pade
approximant exp(-s tau) ~ D(-s tau) / D(s tau) of the smallest order meeting the tolerance
in the band (:func:`pade_order`), realised as a cascade of first- and second-order
all-pass sections (well conditioned, unlike a companion form of the high-order
polynomial), one chain per distinct track.  The Pade approximant is all-pass exactly, so the
rear tracks have exactly the front tracks' spectrum at every frequency; only their phase,
above the band, departs from the delay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aero_env.full_car.params import TwoTrackRoadParams
from aero_env.linear_model import NamedStateSpace

ROAD_OUTPUTS = ("fl_road_height", "fr_road_height", "rl_road_height", "rr_road_height")


def _ss(A, B, C, D, states, inputs, outputs) -> NamedStateSpace:
    return NamedStateSpace(np.atleast_2d(np.asarray(A, float)), np.atleast_2d(np.asarray(B, float)),
                           np.atleast_2d(np.asarray(C, float)), np.atleast_2d(np.asarray(D, float)),
                           tuple(states), tuple(inputs), tuple(outputs))


def front_tracks(relation: str, road_pole: float, coherence_pole: float) -> NamedStateSpace:
    """Front left and right track heights (outputs ``left``, ``right`` [m]) from white noise.

    Parameters
    ----------
    relation : {"independent", "identical", "coherent"}
        The tracks' relation (module docstring).
    road_pole : float
        a = alpha_r V [1/s]; each noise input has intensity 2 a sigma^2 [m^2/s].
    coherence_pole : float
        w_c = 2 pi n_c V [rad/s] (``"coherent"`` only).
    """
    a, wc, r2 = road_pole, coherence_pole, math.sqrt(2.0)
    if relation == "identical":
        return _ss([[-a]], [[1.0]], [[1.0], [1.0]], np.zeros((2, 1)), ("road",), ("road_noise",),
                   ("left", "right"))
    if relation == "independent":
        return _ss(-a * np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)), ("road_left", "road_right"),
                   ("road_noise_left", "road_noise_right"), ("left", "right"))
    # states: r_c, f_c (f_c' = -w_c f_c + r_c), r_d, f_d
    A = np.array([[-a, 0, 0, 0], [1.0, -wc, 0, 0], [0, 0, -a, 0], [0, 0, 1.0, -wc]])
    B = np.array([[1.0, 0], [0, 0], [0, 1.0], [0, 0]])
    common = np.array([1.0, (r2 - 1.0) * wc, 0, 0]) / r2
    differential = np.array([0, 0, 1.0, -wc]) / r2
    C = np.array([common + differential, common - differential])
    return _ss(A, B, C, np.zeros((2, 2)), ("road_common", "road_common_lag", "road_differential",
                                           "road_differential_lag"),
               ("road_noise_common", "road_noise_differential"), ("left", "right"))


def pade_poles(order: int) -> np.ndarray:
    """Roots p_k of D(x) = sum_k (2N-k)! N! / ((2N)! k! (N-k)!) x^k, the [N/N] Pade of exp(-x)."""
    N = order
    c = [math.factorial(2 * N - k) * math.factorial(N) / (math.factorial(2 * N) * math.factorial(k)
                                                         * math.factorial(N - k)) for k in range(N + 1)]
    return np.roots(c[::-1])


def pade_response(order: int, x: np.ndarray) -> np.ndarray:
    """P(j x) = (-1)^N prod_k (j x + p_k) / (j x - p_k), the [N/N] Pade of exp(-j x), x = w tau."""
    jx = 1j * np.asarray(x, dtype=float)
    out = np.full(jx.shape, (-1.0) ** order, dtype=complex)
    for p in pade_poles(order):
        out *= (jx + p) / (jx - p)
    return out


def pade_order(delay_s: float, band_hz: float, tolerance: float, max_order: int) -> tuple[int, float]:
    """Smallest Pade order N with max |P(j w tau) - exp(-j w tau)| <= ``tolerance`` for w <= 2 pi band.

    Returns
    -------
    order, error : int, float
        N and the achieved largest error on a 4001-point grid of the band.

    Raises
    ------
    ValueError
        If no order up to ``max_order`` meets the tolerance (the message gives w tau).
    """
    x = np.linspace(0.0, 2.0 * math.pi * band_hz * delay_s, 4001)
    for order in range(1, max_order + 1):
        err = float(np.abs(pade_response(order, x) - np.exp(-1j * x)).max())
        if err <= tolerance:
            return order, err
    raise ValueError(
        f"the rear-wheel delay tau = {delay_s:g} s needs a Pade order above max_pade_order = {max_order} "
        f"to meet delay_tolerance = {tolerance:g} up to delay_band_hz = {band_hz:g} Hz (w tau = {x[-1]:.3g})"
    )


def _allpass_sections(order: int, delay_s: float) -> list[tuple[np.ndarray, ...]]:
    """(A, B, C, D) of the all-pass factors of the Pade delay (real time, sign in the last one)."""
    sections = []
    for p in pade_poles(order):
        lam = p / delay_s
        if abs(lam.imag) <= 1e-9 * abs(lam):  # real pole: (s + l) / (s - l) = 1 + 2 l / (s - l)
            sections.append((np.array([[lam.real]]), np.array([[1.0]]), np.array([[2.0 * lam.real]]),
                             np.array([[1.0]])))
        elif lam.imag > 0:  # pair: 1 + 4 Re(l) s / (s^2 - 2 Re(l) s + |l|^2), states scaled by |l|
            r, m = lam.real, abs(lam)
            sections.append((np.array([[0.0, m], [-m, 2.0 * r]]), np.array([[0.0], [1.0]]),
                             np.array([[0.0, 4.0 * r]]), np.array([[1.0]])))
    if order % 2:
        A, B, C, D = sections[-1]
        sections[-1] = (A, B, -C, -D)
    return sections


def pade_delay(order: int, delay_s: float, prefix: str) -> NamedStateSpace:
    """exp(-s tau) ~ the [N/N] Pade all-pass as a cascade: input ``front``, output ``rear`` [m].

    States ``{prefix}_delay_{k}`` (k = 0 .. N-1).
    """
    n = order
    A, B, C, D = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n)), np.ones((1, 1))
    k = 0
    for As, Bs, Cs, Ds in _allpass_sections(order, delay_s):
        m = As.shape[0]
        blk = slice(k, k + m)
        # the section's input is the cascade's output so far: C x + D u
        A[blk, :k] = Bs @ C[:, :k]
        A[blk, blk] = As
        B[blk] = Bs @ D
        C = np.hstack([Ds @ C[:, :k], Cs, np.zeros((1, n - k - m))])
        D = Ds @ D
        k += m
    return _ss(A, B, C, D, [f"{prefix}_delay_{j}" for j in range(n)], ("front",), ("rear",))


@dataclass(frozen=True)
class RoadBlock:
    """The two-track road block and its delay.

    Attributes
    ----------
    system : NamedStateSpace
        States: the front tracks' then the delay chains'; inputs the white noises (each of
        intensity 2 alpha_r V sigma^2); outputs ``ROAD_OUTPUTS`` [m] (no direct term).
    delay_s : float
        tau = L / V [s].
    pade_order : int
        Order N of each delay chain.
    delay_error : float
        Largest |P(j w tau) - exp(-j w tau)| in the delay band [-].
    """

    system: NamedStateSpace
    delay_s: float
    pade_order: int
    delay_error: float


def two_track_road(road: TwoTrackRoadParams, alpha_r: float, speed_mps: float, wheelbase: float) -> RoadBlock:
    """Assemble the front tracks and one Pade chain per distinct track (left, or left and right)."""
    a, wc = alpha_r * speed_mps, 2.0 * math.pi * road.coherence_wavenumber * speed_mps
    front = front_tracks(road.track_relation, a, wc)
    tau = wheelbase / speed_mps
    if road.pade_order is None:
        order, err = pade_order(tau, road.delay_band_hz, road.delay_tolerance, road.max_pade_order)
    else:  # a fixed order (a batch's lowest speed): its error here is at most the tolerance
        order = road.pade_order
        x = np.linspace(0.0, 2.0 * math.pi * road.delay_band_hz * tau, 4001)
        err = float(np.abs(pade_response(order, x) - np.exp(-1j * x)).max())
        if err > road.delay_tolerance:
            raise ValueError(f"TwoTrackRoadParams.pade_order = {order} misses delay_tolerance = "
                             f"{road.delay_tolerance:g} at tau = {tau:g} s (error {err:.3g})")
    sides = ("left",) if road.track_relation == "identical" else ("left", "right")
    chains = [pade_delay(order, tau, side) for side in sides]
    nf, nd = front.A.shape[0], order
    n = nf + nd * len(chains)
    A, B, C = np.zeros((n, n)), np.zeros((n, front.B.shape[1])), np.zeros((4, n))
    A[:nf, :nf], B[:nf] = front.A, front.B
    C[:2, :nf] = front.C
    for j, chain in enumerate(chains):
        blk = slice(nf + j * nd, nf + (j + 1) * nd)
        A[blk, :nf] = chain.B @ front.C[[j]]
        A[blk, blk] = chain.A
        C[2 + j, :nf] = chain.D[0, 0] * front.C[j]
        C[2 + j, blk] = chain.C[0]
    if len(chains) == 1:
        C[3] = C[2]
    states = front.states + tuple(s for ch in chains for s in ch.states)
    system = NamedStateSpace(A, B, C, np.zeros((4, B.shape[1])), states, front.inputs, ROAD_OUTPUTS)
    return RoadBlock(system=system, delay_s=tau, pade_order=order, delay_error=err)


__all__ = ["ROAD_OUTPUTS", "RoadBlock", "front_tracks", "pade_poles", "pade_response", "pade_order",
           "pade_delay", "two_track_road"]
