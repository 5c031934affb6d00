"""The lift curve in ``mpc``'s prediction by real-time iteration (RTI): one SQP step per control step.

The design model's lift is linear (C_La); the simulator's is the airfoil's curve (cubic by
default), whose nonlinear part is the residual force r(a) = k_v (C_L(a) - C_La a) held over each
physics sub-step (:mod:`baselines.lift_residual`).  The airfoil chain (servo + Jones lag) is
linear and does not depend on the car, so along a guessed command sequence (the previous plan
shifted one step) the effective angles a_m at every sub-step midpoint are known exactly, and the
prediction model is linearised there, step j of the horizon:

    x_{j+1} = Phi x_j + Gam u_j + w_j + J_j ([c_j; amax u_j] - [c_j~; amax u_j~]),

w_j the residual's increment along the guess, J_j = G_res' diag(r'(a_m)) E_mid its Jacobian in
the chain c (4 states) and the command (r' by a central difference of the one definition,
:func:`aero_env.airfoil.lift_residual_force_of`), so where the lift curve flattens (near the
stall angle) the QP sees the smaller lift slope.  The time-varying model is condensed per car
(batched over the cars) into the QP of :mod:`baselines.qp` with the same cost (stage weight Q,
effort weight rho, DARE terminal weight P of the linear model): H and q change every step (the
OSQP problem's P is updated and refactorised).  At a guess with zero residual slope (the episode's
first step: the chain at rest, a zero plan) it is exactly the linear QP (tests/test_mpc.py).
"""

from __future__ import annotations

import numpy as np

from aero_env.airfoil import lift_residual_force_of
from baselines.lift_residual import CHAIN, ResidualModel
from baselines.qp import CondensedQP

SLOPE_STEP = 1e-6  # rad: central-difference step of the residual's slope


def residual_slope(rm: ResidualModel, a: np.ndarray) -> np.ndarray:
    """d r / d a [N / rad] of the residual lift force at the effective angles ``a`` [rad]."""
    h = SLOPE_STEP
    return (lift_residual_force_of(a + h, rm.kv, rm.kind, rm.p)
            - lift_residual_force_of(a - h, rm.kv, rm.kind, rm.p)) / (2.0 * h)


def linearised_qp(qp: CondensedQP, rm: ResidualModel, Phi: np.ndarray, Gam: np.ndarray, x0: np.ndarray,
                  guess: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(H (n, N, N), q (n, N)) of the QP linearised along ``guess`` (n, N) from the states ``x0`` (n, 13).

    Parameters
    ----------
    qp : CondensedQP
        The linear QP (its scaled model, Q, P, rho and scales ``d``); N its horizon.
    rm : ResidualModel
        The residual lift of the condition (:func:`baselines.lift_residual.residual_model`).
    Phi, Gam : ndarray
        The unscaled design model (``Gam`` per normalised command).
    x0 : (n, 13) ndarray
        The estimated design states [SI].
    guess : (n, N) ndarray
        The linearisation's command sequence (normalised, in [-1, 1]).
    """
    n, N = guess.shape
    if N != qp.horizon:
        raise ValueError(f"linearised_qp: the guess has {N} steps, the QP's horizon is {qp.horizon}")
    d, nx = qp.d, qp.Phi.shape[0]
    dc = d[CHAIN]
    Pcc, Gc = Phi[CHAIN, CHAIN], Gam[CHAIN]
    chains = np.empty((n, N, 4))  # the chain along the guess (linear, exact)
    chains[:, 0] = x0[:, CHAIN]
    for j in range(N - 1):
        chains[:, j + 1] = chains[:, j] @ Pcc.T + guess[:, j:j + 1] * Gc
    v = np.concatenate([chains, (guess * rm.amax)[:, :, None]], axis=2)  # (n, N, 5)
    a_mid = v @ rm.E_mid.T  # (n, N, M)
    w = (lift_residual_force_of(a_mid, rm.kv, rm.kind, rm.p) @ rm.G_res) / d  # (n, N, 13) scaled
    M = rm.E_mid.shape[0]
    K = ((rm.G_res.T / d[:, None])[:, :, None] * rm.E_mid[None, :, :]).transpose(1, 0, 2).reshape(M, nx * 5)
    J = (residual_slope(rm, a_mid).reshape(n * N, M) @ K).reshape(n, N, nx, 5)  # d w / d [chain, command rad]
    Jc, Ju = J[..., :4] * dc, J[..., 4] * rm.amax  # on the scaled chain, on the normalised command
    e = w - (Jc @ (chains / dc)[..., None])[..., 0] - Ju * guess[..., None]  # (n, N, 13)
    B = qp.Gam + Ju  # (n, N, 13)
    f = x0 / d  # scaled free (U = 0) response of the linearised model
    S = np.zeros((n, nx, N))  # d x_j / d U (scaled)
    Ss, fs = np.empty((n, N, nx, N)), np.empty((n, N, nx))
    for j in range(N):
        f = f @ qp.Phi.T + (Jc[:, j] @ f[:, CHAIN, None])[..., 0] + e[:, j]
        S = qp.Phi @ S + Jc[:, j] @ S[:, CHAIN]
        S[:, :, j] += B[:, j]
        Ss[:, j], fs[:, j] = S, f
    W = np.broadcast_to(qp.Q, (N, nx, nx)).copy()
    W[-1] = qp.P
    Sr = Ss.reshape(n, N * nx, N)
    WSr = (W @ Ss).reshape(n, N * nx, N)  # stacks of small products only (no multi-threaded BLAS)
    H = 2.0 * (np.swapaxes(Sr, 1, 2) @ WSr) + 2.0 * qp.rho * np.eye(N)
    q = 2.0 * (np.swapaxes(WSr, 1, 2) @ fs.reshape(n, N * nx, 1))[..., 0]
    return 0.5 * (H + H.transpose(0, 2, 1)), q
