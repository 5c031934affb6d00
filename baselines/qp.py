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

Several commands (:func:`condense`): the full car's four airfoils (``clairvoyant`` on
``AeroFullCar-v0``, :mod:`baselines.clairvoyant_full_car`) have u_j in R^4, Gam (n, 4), the stage
cost sum_c y_rh,c^2 / rh_norm_c + rho |u_j|^2 (:func:`baselines.lqg_full_car.scaled_lq`) and U of
4 N entries, time-major; the same H, F, G and box, a dense condensed Hessian of (4 N)^2.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse

from aero_env.arrays import one_blas_thread
from baselines.riccati import solve_dare

#: OSQP settings shared by the MPC and the clairvoyant (tolerances chosen by benchmarks/mpc_sweep.py).
OSQP_BASE = {"verbose": False, "polishing": False, "warm_starting": True, "adaptive_rho": False,
             "check_termination": 5, "max_iter": 4000}


@dataclass(frozen=True)
class CondensedQP:
    """The horizon-N QP of one design model (scaled coordinates: x_scaled = x / d).

    Attributes
    ----------
    H : (N m, N m) ndarray
        Hessian (of 1/2 U' H U); m commands per step (1 on the quarter car).
    F : (N m, n) ndarray
        q = F @ x0_scaled (+ G @ z).
    G : (N m, N n) ndarray or None
        The disturbance free response's map (only when built with ``disturbance=True``).
    Phi, Gam, Q, P : ndarray
        The scaled model (Gam (n,) for one command, (n, m) for m), stage weight and terminal weight;
        ``rho`` the effort weight.
    d : (n,) ndarray
        The state scales.
    K : (n,) or (m, n) ndarray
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
    def n_inputs(self) -> int:
        """m, the commands per step (1: the quarter car; 4: the full car)."""
        return int(np.asarray(self.Gam).reshape(self.Phi.shape[0], -1).shape[1])

    @property
    def horizon(self) -> int:
        """N, steps (the decision vector has N m entries)."""
        return self.H.shape[0] // self.n_inputs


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
    P = solve_dare(Phi, Gam[:, None], Q, R)
    K = np.linalg.solve(R + Gam[None, :] @ P @ Gam[:, None], Gam[None, :] @ P @ Phi).reshape(-1)
    return {"d": d, "Phi": Phi, "Gam": Gam, "Q": Q, "P": 0.5 * (P + P.T), "K": K}


def condensed_qp(model: dict[str, Any], horizon: int, effort_weight: float, disturbance: bool = False) -> CondensedQP:
    """The :class:`CondensedQP` of ``model`` (:func:`baselines.lqg.design_model`) over ``horizon`` steps
    (``disturbance``: also G)."""
    return condense(scaled_cost(model, effort_weight), horizon, effort_weight, disturbance)


def condense(s: dict[str, np.ndarray], horizon: int, effort_weight: float, disturbance: bool = False) -> CondensedQP:
    """The :class:`CondensedQP` over ``horizon`` steps of a scaled model with m >= 1 commands.

    Parameters
    ----------
    s : dict
        ``Phi`` (n, n), ``Gam`` (n,) for one command or (n, m), ``Q`` (n, n) the stage weight, ``P``
        (n, n) the terminal (DARE) weight, ``d`` (n,) the state scales, ``K`` the LQR gain (scaled),
        all in the scaled coordinates (as :func:`scaled_cost`; the full car's
        :func:`baselines.lqg_full_car.scaled_lq`).
    horizon : int
        N, steps.
    effort_weight : float
        rho, the weight of every normalised command's square (the stage cost's R = rho I).
    disturbance : bool
        Also build the dense G (the tests' reference of :func:`disturbance_term`).

    Notes
    -----
    The decision vector is U = (u_0, ..., u_{N-1}), time-major, each u_j of the m commands: entry
    j m + c is command c at step j.
    """
    if int(horizon) < 1:
        raise ValueError(f"horizon must be a positive number of steps, got {horizon!r}")
    N = int(horizon)
    Phi, Q, P = s["Phi"], s["Q"], s["P"]
    n = Phi.shape[0]
    Gam2 = np.asarray(s["Gam"]).reshape(n, -1)
    m = Gam2.shape[1]
    Sx, Su = stacked_response(Phi, Gam2, N)
    QSu = np.einsum("ab,jbi->jai", Q, Su)
    QSu[-1] = P @ Su[-1]
    Sf, QSf = Su.reshape(N * n, N * m), QSu.reshape(N * n, N * m)
    H = 2.0 * (Sf.T @ QSf + float(effort_weight) * np.eye(N * m))
    F = 2.0 * (QSf.T @ Sx.reshape(N * n, n))
    G = 2.0 * QSf.T if disturbance else None
    return CondensedQP(H=0.5 * (H + H.T), F=F, G=G, Phi=Phi, Gam=s["Gam"], Q=Q, P=P, rho=float(effort_weight),
                       d=s["d"], K=s["K"])


def stacked_response(Phi: np.ndarray, B: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """(Sx (N, n, n), Su (N, n, N m)) of x_{j+1} = Phi x_j + B u_j over N = ``horizon`` steps: x_j = Sx[j-1] x_0
    + Su[j-1] U, U = (u_0 .. u_{N-1}) time-major (``B`` (n, m))."""
    N, n, m = int(horizon), Phi.shape[0], B.shape[1]
    pw = [np.eye(n)]
    for _ in range(N):
        pw.append(Phi @ pw[-1])
    gpow = np.stack([p @ B for p in pw[:N]])  # (N, n, m): Phi^k B, k = 0 .. N-1
    Su = np.zeros((N, n, N * m))  # block j-1: x_j = ... + sum_{i<j} Phi^{j-1-i} B u_i
    for j in range(1, N + 1):
        Su[j - 1, :, :j * m] = np.concatenate(gpow[j - 1::-1], axis=1)
    return np.stack(pw[1:]), Su


@functools.lru_cache(maxsize=16)
@one_blas_thread
def causal_qp(control_hz: float, horizon: int, effort_weight: float, disturbance: bool = False) -> CondensedQP:
    """The causal MPC's QP at the nominal design condition (cached; ``disturbance``: with G)."""
    from baselines.lqg import design_model

    return condensed_qp(design_model(control_hz), horizon, effort_weight, disturbance)


def disturbance_term(qp: CondensedQP, z: np.ndarray) -> np.ndarray:
    """G vec(z) of ``qp`` for the disturbance free responses ``z`` (n, N, n_x) (scaled), without G.

    The adjoint recursion mu_N = P z_N, mu_j = Q z_j + Phi' mu_{j+1}, (G z)_{j-1} = 2 Gam' mu_j:
    O(N n_x^2) per car instead of the O(N^2 n_x) product with the dense G (and only small
    matrix products: a large one is where a multi-threaded BLAS on a loaded machine stalls).
    Returns (n, N m) (m commands, time-major as U).  Equal to ``z.reshape(n, -1) @ qp.G.T`` to
    round-off (tests/test_mpc.py, tests/test_clairvoyant_full_car.py).
    """
    z = np.asarray(z, dtype=float)
    n, N = z.shape[0], z.shape[1]
    if N != qp.horizon:
        raise ValueError(f"disturbance_term: z has {N} steps, the QP's horizon is {qp.horizon}")
    Gam2 = np.asarray(qp.Gam).reshape(qp.Phi.shape[0], -1)
    out = np.empty((n, N, Gam2.shape[1]))
    mu = z[:, -1] @ qp.P
    out[:, -1] = mu @ Gam2
    for k in range(N - 2, -1, -1):
        mu = z[:, k] @ qp.Q + mu @ qp.Phi
        out[:, k] = mu @ Gam2
    return 2.0 * out.reshape(n, -1)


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
        # the dense upper triangle, column by column (CSC order), every entry stored (for update_hessian)
        self._rows, self._cols = np.concatenate([np.arange(j + 1) for j in range(N)]), \
            np.concatenate([np.full(j + 1, j) for j in range(N)])
        indptr = np.concatenate([[0], np.cumsum(np.arange(1, N + 1))])
        P = scipy.sparse.csc_matrix((H[self._rows, self._cols], self._rows, indptr), shape=(N, N))
        self.solver.setup(P=P, q=np.zeros(N), A=scipy.sparse.identity(N, format="csc"), l=-np.ones(N),
                          u=np.ones(N), **opts)
        self.last_iter = 0
        self.last_status = ""

    def update_hessian(self, H: np.ndarray) -> None:
        """Replace the Hessian by ``H`` (N, N) (same dense pattern; OSQP refactorises its KKT system)."""
        self.solver.update(Px=np.ascontiguousarray(H[self._rows, self._cols]))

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


def shifted(v: np.ndarray, m: int = 1) -> np.ndarray:
    """The warm start of the next step: the plan(s) ``v`` (..., N m), time-major with m commands per step,
    moved one step on along the last axis, the last step's m moves repeated."""
    return np.concatenate([v[..., m:], v[..., -m:]], axis=-1)


class SolverBank:
    """One :class:`BoxQPSolver` per car on the policy's QP ``self.qp``, and every car's warm-started solve.

    For the MPC policies (quarter car and full car). The class using it sets ``qp``, ``eps_abs``, ``eps_rel``,
    ``timing``, and the empty lists ``_solvers``, ``solve_times`` [s] and ``iterations``.
    """

    def _solver(self, i: int) -> BoxQPSolver:
        """Car i's OSQP problem (set up once: its KKT factorisation is reused by every solve)."""
        while len(self._solvers) <= i:
            self._solvers.append(BoxQPSolver(self.qp.H, self.eps_abs, self.eps_rel))
        return self._solvers[i]

    def _solve_all(self, q: np.ndarray, warm_x: np.ndarray, warm_y: np.ndarray, H: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Every car's solve of the linear terms ``q`` (n, m) (after updating its Hessian to ``H[i]`` when
        given), warm-started from ``warm_x``, ``warm_y``: (plans, duals); with ``timing`` each solve's wall
        time and OSQP iterations are appended to ``solve_times`` and ``iterations``."""
        plans, duals = np.empty_like(q), np.empty_like(q)
        for i in range(q.shape[0]):
            solver = self._solver(i)
            t0 = time.perf_counter()
            if H is not None:
                solver.update_hessian(H[i])
            plans[i], duals[i] = solver.solve(q[i], warm_x[i], warm_y[i])
            if self.timing:
                self.solve_times.append(time.perf_counter() - t0)
                self.iterations.append(solver.last_iter)
        return plans, duals
