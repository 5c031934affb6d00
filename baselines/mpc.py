"""``mpc``: constrained model-predictive control on lqg's Kalman estimate, solved by OSQP every step.

The realisable counterpart of ``lqg`` with the real constraint in the optimisation: the same
sensor (the tyre deflection, sensors entry 0) and Kalman filter (``lqg``'s, filter form, fed the
applied command), the same J_RH-shaped stage cost y_rh^2 / rh_norm + rho a^2 on the same 13-state
design model with the 10 Hz servo and the lift lag inside it (:func:`baselines.lqg.design_model`,
nominal condition), and the +-15 deg stop as the bound -1 <= a_j <= 1 on every predicted command.
The road is predicted by its own model (the road state decays; its future noise is zero-mean).
The QP (:mod:`baselines.qp`: condensed, built once, the terminal weight the Riccati solution so
that the unconstrained solution is the LQR's move) is solved each control step by OSQP, one
problem per car, warm-started from the previous step's plan shifted by one step.

Horizon, effort weight and tolerances (:data:`HORIZON`, :data:`EFFORT_WEIGHT`, :data:`EPS_ABS`,
:data:`EPS_REL`) were chosen by ``benchmarks/mpc_sweep.py`` (``docs/baselines.md``).  Named
choices: the lift is the linear C_La in the prediction (as lqg's design); the stop is on the
command (the servo's 4 % overshoot past it is not constrained); the design is the nominal
condition's at every grid condition (as lqg's).
"""

from __future__ import annotations

import time

import numpy as np

from aero_env.params import TaskParams
from baselines.lqg import EFFORT_WEIGHT as LQG_EFFORT_WEIGHT
from baselines.lqg import MEAS_NOISE_REL, LQGPolicy
from baselines.lift_residual import CHAIN, plan_residual_response, residual_model
from baselines.qp import BoxQPSolver, causal_qp, shifted

HORIZON = 20  # steps (0.1 s at 200 Hz)
EFFORT_WEIGHT = LQG_EFFORT_WEIGHT
EPS_ABS = 1e-4
EPS_REL = 1e-4
LIFT_MAP = False  # the static lift map's residual in the predictions (baselines.lift_residual)


class MPCPolicy(LQGPolicy):
    """``mpc``: the constrained QP's first move on lqg's Kalman estimate x_{k|k}.

    ``state`` is ``(x_{k|k-1} (N, 13), plans (N, H), duals (N, H))``; every solve is warm-started
    explicitly from the state (zeros when an episode starts) with OSQP's adaptive rho off, so a
    solve is a function of its inputs only: a car's numbers depend only on its own road, and one
    policy object serves several corners (:class:`aero_env.policy.PerCorner`).  With
    ``timing=True`` the wall time of every solve (update + warm start + solve) is appended to
    :attr:`solve_times` (s).
    """

    name = "mpc"

    def __init__(self, control_hz: float = TaskParams().control_hz, horizon: int = HORIZON,
                 effort_weight: float = EFFORT_WEIGHT, eps_abs: float = EPS_ABS, eps_rel: float = EPS_REL,
                 meas_noise_rel: float = MEAS_NOISE_REL, lift_map: bool = LIFT_MAP, timing: bool = False) -> None:
        super().__init__(control_hz=control_hz, effort_weight=effort_weight, meas_noise_rel=meas_noise_rel)
        self.horizon, self.eps_abs, self.eps_rel = int(horizon), float(eps_abs), float(eps_rel)
        self.lift_map = bool(lift_map)
        self.qp = causal_qp(self.control_hz, self.horizon, self.effort_weight, self.lift_map)
        self.residual = residual_model(self.control_hz) if self.lift_map else None
        self.timing = bool(timing)
        self.solve_times: list[float] = []
        self.iterations: list[int] = []
        self._solvers: list[BoxQPSolver] = []

    def _solver(self, i: int) -> BoxQPSolver:
        """Car i's OSQP problem (set up once: its KKT factorisation is reused by every solve)."""
        while len(self._solvers) <= i:
            self._solvers.append(BoxQPSolver(self.qp.H, self.eps_abs, self.eps_rel))
        return self._solvers[i]

    def _act(self, obs, state, episode_start):
        n, N = obs.shape[0], self.horizon
        xp_in, plans, duals = state if isinstance(state, tuple) and len(state) == 3 else (None, None, None)
        starts = self._starts(episode_start, n, plans)
        xf = self._estimate(obs, xp_in, episode_start)
        q = (xf / self.qp.d) @ self.qp.F.T  # (n, H)
        if self.lift_map:  # the residual lift along the previous plan, shifted (zero plan at a start)
            guess = np.zeros((n, N)) if plans is None or np.shape(plans)[0] != n else \
                np.where(starts[:, None], 0.0, np.concatenate([plans[:, 1:], plans[:, -1:]], axis=1))
            z = plan_residual_response(self.residual, self.model["Phi"], self.model["Gam"], xf[:, CHAIN], guess,
                                       self.qp.d)
            q += z.reshape(n, -1) @ self.qp.G.T
        new_plans, new_duals = np.zeros((n, N)), np.zeros((n, N))
        zeros = np.zeros(N)
        for i in range(n):
            warm = (zeros, zeros) if starts[i] else (shifted(plans[i]), shifted(duals[i]))
            solver = self._solver(i)
            t0 = time.perf_counter()
            U, y = solver.solve(q[i], *warm)
            if self.timing:
                self.solve_times.append(time.perf_counter() - t0)
                self.iterations.append(solver.last_iter)
            new_plans[i], new_duals[i] = U, y
        a = new_plans[:, 0]
        return a[:, None], (self._predict(xf, a), new_plans, new_duals)

    def _predict(self, xf, a) -> np.ndarray:
        """lqg's one-step prediction plus (``lift_map``) the residual lift of the applied command."""
        xp = super()._predict(xf, a)
        if self.lift_map:
            xp += self.residual.increment(xf[:, CHAIN], np.clip(a, -1.0, 1.0) * self.residual.amax)
        return xp

    @staticmethod
    def _starts(episode_start, n: int, plans) -> np.ndarray:
        """Per car: whether its episode starts now (or it has no plan yet)."""
        if plans is None or np.shape(plans)[0] != n:
            return np.ones(n, dtype=bool)
        if episode_start is None:
            return np.zeros(n, dtype=bool)
        s = np.asarray(episode_start, dtype=bool).reshape(-1)
        return np.repeat(s, n) if s.size == 1 and n > 1 else s
