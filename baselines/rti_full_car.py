"""The lift curve in ``mpc-fullcar``'s prediction by real-time iteration: the full car's :mod:`baselines.rti`.

Every corner's airfoil chain (servo + Jones lag) is the quarter car's: linear, driven only by its own
command, independent of the car.  The simulator adds each corner's residual lift force
r = k_v (C_L(a_m) - C_La a_m) at the effective angle a_m of every physics sub-step midpoint m
(``FullCarDiscreteModel.E_mid`` (M, 4, 5), the response ``G_res`` (M, n, 4);
:func:`aero_env.airfoil.lift_residual_force_of`, the one definition).  Over the horizon the
midpoint angles are affine in the plan, exactly: a = A0 c_0 + T U (c_0 the four chains' states
now).  Along a guess U~ (the previous plan shifted one step) the residual is linearised,
r ~ r(a~) + D (a - a~), D = diag(r'(a~)) (:func:`baselines.rti.residual_slope`), and the forces
enter the linear design model as known inputs with the constant response Sr
(:func:`baselines.qp.stacked_response`), so the predicted states are
X = Sx x_0 + Sr e + (Su + Sr D T) U, e = r(a~) - D (a~ - A0 c_0).  The cost is the QP's
(:func:`baselines.clairvoyant_full_car.full_car_qp`), written as |Y0 + Ye U|^2 + rho |U|^2 with the
stage and terminal weights factorised (Q = Lq' Lq of rank 4: the corners' road-holding outputs;
P = Lp' Lp), and the linear QP's H, q are corrected by the difference to the linearised one:
at D = 0 and r = 0 (chains at rest, zero plan) it is exactly the linear QP.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from aero_env.airfoil import lift_params, lift_residual_force_of
from aero_env.arrays import one_blas_thread
from baselines.clairvoyant_full_car import full_car_qp
from baselines.lift_residual import ResidualModel
from baselines.lqg_full_car import design
from baselines.qp import CondensedQP, stacked_response
from baselines.rti import residual_slope


@dataclass(frozen=True)
class FullCarRTI:
    """The constant matrices of the linearisation of one condition and horizon N (module doc).

    Attributes
    ----------
    qp : CondensedQP
        The linear QP (scaled coordinates x / d, 4 N commands).
    rm : ResidualModel
        ``E_mid`` (M, 4, 5), ``G_res`` (M, n, 4) on the design states (SI, per N), the lift curve, ``amax`` [rad].
    chain : (16,) int ndarray
        The design-state indices of the four chains (FL, FR, RL, RR, 4 each).
    A0 : (4 N M, 16) ndarray
        Midpoint angles [rad] from the chains' states now; rows time-major (step j, corner c, sub-step m).
    T : (4 N M, 4 N) ndarray
        Midpoint angles [rad] from the plan (normalised commands).
    Yx, Yu, Yr : ndarray
        The factorised cost's rows (R = 4 (N - 1) + n) of the scaled initial state (R, n), the plan (R, 4 N)
        and the residual forces (R, 4 N M) [per N].
    """

    qp: CondensedQP
    rm: ResidualModel
    chain: np.ndarray
    A0: np.ndarray
    T: np.ndarray
    Yx: np.ndarray
    Yu: np.ndarray
    Yr: np.ndarray


def _factor(W: np.ndarray, rel: float = 1e-9) -> np.ndarray:
    """L (k, n) with L' L = W up to the eigenvalues below ``rel`` x the largest (W symmetric PSD)."""
    w, V = np.linalg.eigh(0.5 * (W + W.T))
    keep = w > rel * w.max()
    return np.sqrt(w[keep])[:, None] * V[:, keep].T


def _chain_maps(Phi: np.ndarray, Gam: np.ndarray, chain: np.ndarray, E_mid: np.ndarray, amax: float, N: int
                ) -> tuple[np.ndarray, np.ndarray]:
    """(A0 (4 N M, 16), T (4 N M, 4 N)): the midpoint angles over the horizon (module doc), SI design model."""
    M = E_mid.shape[0]
    A0, T = np.zeros((N, 4, M, 16)), np.zeros((N, 4, M, N, 4))
    for c in range(4):
        ch = chain[4 * c:4 * c + 4]
        others = np.setdiff1d(np.arange(Phi.shape[0]), ch)
        if np.any(Phi[np.ix_(ch, others)] != 0.0) or np.any(np.delete(Gam[ch], c, axis=1) != 0.0):
            raise AssertionError(f"corner {c}'s airfoil chain is not driven by its own command only")
        Pcc, Gc, E = Phi[np.ix_(ch, ch)], Gam[ch, c], E_mid[:, c, :]
        pw = np.eye(4)
        for j in range(N):  # chain_j = Pcc^j c_0 + sum_{i<j} Pcc^{j-1-i} Gc u_i
            A0[j, c, :, 4 * c:4 * c + 4] = E[:, :4] @ pw
            pw = Pcc @ pw
            T[j, c, :, j, c] = E[:, 4] * amax
            g = Gc.copy()
            for i in range(j - 1, -1, -1):
                T[j, c, :, i, c] = E[:, :4] @ g
                g = Pcc @ g
    return A0.reshape(N * 4 * M, 16), T.reshape(N * 4 * M, 4 * N)


@functools.lru_cache(maxsize=16)
@one_blas_thread
def full_car_rti(key: tuple, horizon: int, effort_weight: float) -> FullCarRTI:
    """The :class:`FullCarRTI` of a condition (:func:`baselines.lqg_full_car.condition_key`), cached."""
    dm = design(key, effort_weight)["dm"]
    qp = full_car_qp(key, horizon, effort_weight)
    m, idx, N = dm["model"], dm["states"], int(horizon)
    pos = {int(s): i for i, s in enumerate(idx)}
    chain = np.array([pos[s] for cs in m.chain_states for s in cs])
    af = key[2]  # condition_key's airfoil (as design_model unpacks it)
    kind, p = lift_params(af)
    G_res = np.asarray(m.G_res, float)[:, idx, :]  # (M, n, 4), SI
    rm = ResidualModel(E_mid=np.asarray(m.E_mid, float), G_res=G_res, kv=float(m.kv), kind=int(kind),
                       p=np.asarray(p, float), amax=float(dm["alpha_max"]))
    M = G_res.shape[0]
    A0, T = _chain_maps(dm["Phi"], dm["Gam"], chain, rm.E_mid, rm.amax, N)
    B_r = (G_res / qp.d[None, :, None]).transpose(1, 2, 0).reshape(qp.Phi.shape[0], 4 * M)  # column c M + m
    Sx, Su = stacked_response(qp.Phi, np.asarray(qp.Gam), N)
    _, Sr = stacked_response(qp.Phi, B_r, N)
    Lq, Lp = _factor(qp.Q), _factor(qp.P, 1e-14)
    L = [Lq] * (N - 1) + [Lp]
    Yx = np.concatenate([L[j] @ Sx[j] for j in range(N)])
    Yu = np.concatenate([L[j] @ Su[j] for j in range(N)])
    Yr = np.concatenate([L[j] @ Sr[j] for j in range(N)])
    return FullCarRTI(qp=qp, rm=rm, chain=chain, A0=A0, T=T, Yx=Yx, Yu=Yu, Yr=Yr)


def linearised_qp(r: FullCarRTI, x0: np.ndarray, guess: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(H (n, 4 N, 4 N), q (n, 4 N)) of the QP linearised along ``guess`` (n, 4 N) from the estimated design
    states ``x0`` (n, n_x) [SI] (module doc)."""
    qp, rm = r.qp, r.rm
    if guess.shape[1] != r.T.shape[1]:
        raise ValueError(f"linearised_qp: the guess has {guess.shape[1]} commands, the QP {r.T.shape[1]}")
    a_free = x0[:, r.chain] @ r.A0.T  # (n, 4 N M) [rad]
    a_g = a_free + guess @ r.T.T
    D = residual_slope(rm, a_g)  # [N / rad]
    e = lift_residual_force_of(a_g, rm.kv, rm.kind, rm.p) - D * (a_g - a_free)
    Ye = r.Yu + (r.Yr * D[:, None, :]) @ r.T  # (n, R, 4 N)
    xs = x0 / qp.d
    Yx0 = xs @ r.Yx.T
    Y0 = Yx0 + e @ r.Yr.T
    Ht = np.swapaxes(Ye, 1, 2)
    H = qp.H + 2.0 * (Ht @ Ye - r.Yu.T @ r.Yu)
    q = xs @ qp.F.T + 2.0 * ((Ht @ Y0[..., None])[..., 0] - Yx0 @ r.Yu)
    return 0.5 * (H + np.swapaxes(H, 1, 2)), q


def residual_increment(r: FullCarRTI, x: np.ndarray, applied: np.ndarray) -> np.ndarray:
    """The design states' increment (n, n_x) [SI] over one step from the four corners' residual lift, from the
    states ``x`` (n, n_x) [SI] under the held commands ``applied`` (n, 4) (normalised, in [-1, 1])."""
    rm = r.rm
    out = np.zeros_like(x)
    for c in range(4):
        v = np.concatenate([x[:, r.chain[4 * c:4 * c + 4]], applied[:, c:c + 1] * rm.amax], axis=1)
        out += lift_residual_force_of(v @ rm.E_mid[:, c, :].T, rm.kv, rm.kind, rm.p) @ rm.G_res[:, :, c]
    return out
