"""The condensed quadratic programme of the J_RH-shaped MPC, and its OSQP solver (one per car).

Prediction model: the 13 design states of :func:`baselines.lqg.design_model` (car, road height,
airfoil chain with the 10 Hz servo and the Jones lag, road-holding weight filter), exact ZOH at
the control rate, in the coordinates scaled by the states' observation scales (as
:func:`baselines.lqg.lqr_gain`).  Over a horizon of N steps, with the normalised commands
U = (u_0 .. u_{N-1}) and a known disturbance free response z_1 .. z_N (zero for the causal MPC):

    min_U  sum_{j=0}^{N-1} ( y_rh,j^2 / rh_norm + rho u_j^2 ) + x_N' P x_N    s.t. -1 <= u_j <= 1,

x_{j+1} = Phi x_j + Gam u_j (+ disturbance), P the discrete Riccati solution of the same cost (so
that without active constraints the first move is the LQR's -K x_0, for any horizon).  Condensed:
X = Sx x_0 + Su U + Z, cost = 1/2 U' H U + q' U + const with

    H = 2 (Su' Qbar Su + rho I),   q = 2 (F x_0 + G z),   F = Su' Qbar Sx,   G = Su' Qbar,

Qbar = diag(Q, ..., Q, P).  H, F, G are built once; only q changes per step, and the constraint
matrix is the identity (the +-15 deg stop on the command), so OSQP factorises its KKT system once.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse

#: OSQP settings shared by the MPC and the clairvoyant (tolerances chosen by benchmarks/mpc_sweep.py).
OSQP_BASE = {"verbose": False, "polishing": False, "warm_starting": True, "adaptive_rho": False,
             "check_termination": 5, "max_iter": 4000}


@dataclass(frozen=True)
class CondensedQP:
    """The horizon-N QP of one design model (scaled coordinates: x_scaled = x / d).

    Attributes
    ----------
    H : (N, N) ndarray
        Hessian (of 1/2 U' H U).
    F : (N, n) ndarray
        q = F @ x0_scaled (+ G @ z).
    G : (N, N n) ndarray or None
        The disturbance free response's map (only when built with ``disturbance=True``).
    Phi, Gam, Q, P : ndarray
        The scaled model, stage weight and terminal weight; ``rho`` the effort weight.
    d : (n,) ndarray
        The state scales.
    K : (n,) ndarray
        The LQR gain in scaled coordinates (u = -K x_scaled).
    """

    H: np.ndarray
    F: np.ndarray
    G: np.ndarray | None
    Phi: np.ndarray
    Gam: np.ndarray
    Q: np.ndarray
    P: np.ndarray
    rho: float
    d: np.ndarray
    K: np.ndarray

    @property
    def horizon(self) -> int:
        return self.H.shape[0]


def scaled_cost(model: dict[str, Any], effort_weight: float) -> dict[str, np.ndarray]:
    """The scaled model (Phi, Gam), stage weight Q, terminal weight P (DARE) and LQR gain K of
    ``model`` (:func:`baselines.lqg.design_model`) under ``effort_weight`` (as :func:`baselines.lqg.lqr_gain`)."""
    from baselines.lqg import _state_scale

    d = _state_scale()
    Phi = model["Phi"] * (1.0 / d)[:, None] * d[None, :]
    Gam = model["Gam"] / d
    c = model["c_rh"] * d
    Q = np.outer(c, c) / model["rh_norm"] + 1e-12 * np.eye(c.size)
    R = np.array([[float(effort_weight)]])
    P = scipy.linalg.solve_discrete_are(Phi, Gam[:, None], Q, R)
    K = np.linalg.solve(R + Gam[None, :] @ P @ Gam[:, None], Gam[None, :] @ P @ Phi).reshape(-1)
    return {"d": d, "Phi": Phi, "Gam": Gam, "Q": Q, "P": 0.5 * (P + P.T), "K": K}


def condensed_qp(model: dict[str, Any], horizon: int, effort_weight: float, disturbance: bool = False) -> CondensedQP:
    """The :class:`CondensedQP` of ``model`` over ``horizon`` steps (``disturbance``: also G)."""
    if int(horizon) < 1:
        raise ValueError(f"horizon must be a positive number of steps, got {horizon!r}")
    N = int(horizon)
    s = scaled_cost(model, effort_weight)
    Phi, Gam, Q, P = s["Phi"], s["Gam"], s["Q"], s["P"]
    n = Phi.shape[0]
    pw = [np.eye(n)]
    for _ in range(N):
        pw.append(Phi @ pw[-1])
    gpow = np.stack([p @ Gam for p in pw[:N]])  # Phi^k Gam, k = 0 .. N-1
    Su = np.zeros((N, n, N))  # block j-1: x_j = ... + sum_{i<j} Phi^{j-1-i} Gam u_i
    for j in range(1, N + 1):
        Su[j - 1, :, :j] = gpow[j - 1::-1].T
    Sx = np.stack(pw[1:])  # (N, n, n): x_j = Phi^j x_0
    QSu = np.einsum("ab,jbi->jai", Q, Su)
    QSu[-1] = P @ Su[-1]
    Sf, QSf = Su.reshape(N * n, N), QSu.reshape(N * n, N)
    H = 2.0 * (Sf.T @ QSf + float(effort_weight) * np.eye(N))
    F = 2.0 * (QSf.T @ Sx.reshape(N * n, n))
    G = 2.0 * QSf.T if disturbance else None
    return CondensedQP(H=0.5 * (H + H.T), F=F, G=G, Phi=Phi, Gam=Gam, Q=Q, P=P, rho=float(effort_weight),
                       d=s["d"], K=s["K"])


@functools.lru_cache(maxsize=16)
def causal_qp(control_hz: float, horizon: int, effort_weight: float, disturbance: bool = False) -> CondensedQP:
    """The causal MPC's QP at the nominal design condition (cached; ``disturbance``: with G)."""
    from baselines.lqg import design_model

    return condensed_qp(design_model(control_hz), horizon, effort_weight, disturbance)


def unconstrained_solution(qp: CondensedQP, q: np.ndarray) -> np.ndarray:
    """U = -H^{-1} q (rows of ``q``): the QP's solution when no constraint is active."""
    return -np.linalg.solve(qp.H, np.atleast_2d(q).T).T


def kkt_box_solve(H: np.ndarray, q: np.ndarray, lo: float = -1.0, hi: float = 1.0, max_iter: int = 200) -> np.ndarray:
    """A dense reference solution of min 1/2 U'HU + q'U, lo <= U <= hi (primal active-set method on
    the KKT system: each iterate solves the equality-constrained problem of its active set).

    Exact to round-off (no tolerance): for checking the OSQP solutions on small problems.
    """
    N = q.size
    fixed = np.zeros(N, dtype=bool)
    val = np.zeros(N)
    for _ in range(max_iter):
        free = ~fixed
        U = val.copy()
        if free.any():
            rhs = -q[free] - H[np.ix_(free, fixed)] @ val[fixed]
            U[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
        bad = free & ((U < lo - 1e-12) | (U > hi + 1e-12))
        if bad.any():  # clamp the most violating free variable
            viol = np.where(U < lo, lo - U, U - hi) * bad
            k = int(np.argmax(viol))
            fixed[k], val[k] = True, (lo if U[k] < lo else hi)
            continue
        grad = H @ U + q  # multipliers of the fixed bounds: must push outwards
        wrong = fixed & (((val == lo) & (grad < -1e-12)) | ((val == hi) & (grad > 1e-12)))
        if not wrong.any():
            return U
        k = int(np.argmax(np.abs(grad) * wrong))
        fixed[k] = False
        val[k] = 0.0
    raise RuntimeError("kkt_box_solve: no convergence")


class BoxQPSolver:
    """One OSQP problem min 1/2 U'HU + q'U, -1 <= U <= 1 (one per car), set up once, warm-started.

    Parameters
    ----------
    H : (N, N) ndarray
        The Hessian (its upper triangle is given to OSQP).
    eps_abs, eps_rel : float
        OSQP's termination tolerances.
    settings : dict, optional
        Other OSQP settings (default :data:`OSQP_BASE`).
    """

    def __init__(self, H: np.ndarray, eps_abs: float, eps_rel: float, settings: dict | None = None) -> None:
        import osqp

        N = H.shape[0]
        self.N = N
        self.solver = osqp.OSQP()
        opts = {**OSQP_BASE, **(settings or {}), "eps_abs": float(eps_abs), "eps_rel": float(eps_rel)}
        self.solver.setup(P=scipy.sparse.triu(scipy.sparse.csc_matrix(H), format="csc"), q=np.zeros(N),
                          A=scipy.sparse.identity(N, format="csc"), l=-np.ones(N), u=np.ones(N), **opts)
        self.last_iter = 0
        self.last_status = ""

    def solve(self, q: np.ndarray, x0: np.ndarray | None = None, y0: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
        """(U, duals) of the QP with linear term ``q``, warm-started from (``x0``, ``y0``) when given.

        Raises
        ------
        RuntimeError
            If OSQP reports neither solved nor solved inaccurate (e.g. the iteration limit).
        """
        self.solver.update(q=np.asarray(q, dtype=float))
        if x0 is not None:
            self.solver.warm_start(x=x0, y=y0)
        res = self.solver.solve(raise_error=False)
        self.last_iter, self.last_status = int(res.info.iter), str(res.info.status)
        if res.info.status_val not in (1, 2):  # OSQP_SOLVED, OSQP_SOLVED_INACCURATE
            raise RuntimeError(f"OSQP: {res.info.status} after {res.info.iter} iterations")
        return np.clip(res.x, -1.0, 1.0), res.y


def shifted(v: np.ndarray) -> np.ndarray:
    """The warm start of the next step: the plan moved one step on, its last move repeated."""
    return np.concatenate([v[1:], v[-1:]])
