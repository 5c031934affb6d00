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

The lift curve is in the prediction by real-time iteration (``rti``, :mod:`baselines.rti`): every
step the model is linearised along the previous plan shifted one step (the residual lift
k_v (C_L - C_La a) at the predicted effective angles and its slope), so the QP knows that the
lift flattens towards the stall angle; the Kalman filter's prediction adds the residual lift of
the applied command (the filter's gain stays lqg's).  ``rti=False`` is the linear-lift MPC.

Horizon, effort weight and tolerances (:data:`HORIZON`, :data:`EFFORT_WEIGHT`, :data:`EPS_ABS`,
:data:`EPS_REL`) were chosen by ``benchmarks/mpc_sweep.py`` and the RTI sweep of
``docs/references.md``.  Named choices: the effort weight is lqg's (the same cost); the stop is on
the command (the servo's 4 % overshoot past it is not constrained); the design is scheduled on the
vehicle speed and the airfoil area (``scheduled``, :meth:`MPCPolicy.check_config`: the speed is
measured on every car, the area is the car's own hardware; the road's roughness is not used, it
stays the nominal design's): without it, at 250 km/h and at S = 0.15 m^2 the nominal design's
effective angles are off and the linearised lift misleads the QP (worse than lqg there,
``docs/references.md``).  ``scheduled=False`` is lqg's nominal design at every condition.
"""

from __future__ import annotations


import numpy as np

from aero_env.params import TaskParams
from baselines.lqg import EFFORT_WEIGHT as LQG_EFFORT_WEIGHT
from baselines.lqg import MEAS_NOISE_REL, LQGPolicy
from baselines.lift_residual import CHAIN, plan_residual_response, residual_model
from baselines.qp import BoxQPSolver, SolverBank, causal_qp, disturbance_term
from baselines.rti import linearised_qp

HORIZON = 10  # steps (0.05 s at 200 Hz)
EFFORT_WEIGHT = LQG_EFFORT_WEIGHT
EPS_ABS = 1e-4
EPS_REL = 1e-4
LIFT_MAP = False  # the static lift map's residual in the predictions (baselines.lift_residual)
RTI = True  # the lift curve linearised along the previous plan every step (baselines.rti)
SCHEDULED = True  # the design for the environment's speed and airfoil area (False: the nominal one, as lqg's)
SQP_ITERATIONS = 1  # linearise-and-solve passes per step with rti (1: real-time iteration)


class MPCPolicy(SolverBank, LQGPolicy):
    """``mpc``: the constrained QP's first move on lqg's Kalman estimate x_{k|k}.

    ``state`` is ``(x_{k|k-1} (N, 13), plans (N, H), duals (N, H))``; every solve is warm-started
    explicitly from the state (zeros when an episode starts) with OSQP's adaptive rho off, so a
    solve is a function of its inputs only: a car's numbers depend only on its own road, and one
    policy object serves several corners (:class:`aero_env.policy.PerCorner`).  With
    ``timing=True`` the wall time of every solve (update + warm start + solve) is appended to
    :attr:`solve_times` (s).
    """

    name = "mpc"
    uses = ("tire_deflection", "<the vehicle speed and airfoil area: the design's schedule>")

    def __init__(self, control_hz: float = TaskParams().control_hz, horizon: int = HORIZON,
                 effort_weight: float = EFFORT_WEIGHT, eps_abs: float = EPS_ABS, eps_rel: float = EPS_REL,
                 meas_noise_rel: float = MEAS_NOISE_REL, lift_map: bool = LIFT_MAP, rti: bool = RTI,
                 sqp_iterations: int = SQP_ITERATIONS, scheduled: bool = SCHEDULED, timing: bool = False) -> None:
        super().__init__(control_hz=control_hz, effort_weight=effort_weight, meas_noise_rel=meas_noise_rel)
        self.horizon, self.eps_abs, self.eps_rel = int(horizon), float(eps_abs), float(eps_rel)
        self.lift_map, self.rti = bool(lift_map), bool(rti)
        if int(sqp_iterations) < 1:
            raise ValueError(f"mpc: sqp_iterations must be >= 1, got {sqp_iterations!r}")
        self.sqp_iterations = int(sqp_iterations)
        self.scheduled = bool(scheduled)
        self.qp = causal_qp(self.control_hz, self.horizon, self.effort_weight, self.lift_map)
        self.residual = residual_model(self.control_hz) if (self.lift_map or self.rti) else None
        self.timing = bool(timing)
        self.solve_times: list[float] = []
        self.iterations: list[int] = []
        self._solvers: list[BoxQPSolver] = []

    def check_config(self, config) -> None:
        """lqg's rate check; with ``scheduled``, the design (model, gains, QP, residual) for the environment's
        speed and airfoil area (the road's roughness stays the nominal design's: it is not known on a car)."""
        super().check_config(config)
        if not self.scheduled:
            return
        from baselines.lqg import design_model, kalman_gain, lqr_gain
        from baselines.qp import condensed_qp

        speed, area = float(config.task.speed_kmh), float(config.airfoil.area)
        self.model = design_model(self.control_hz, speed, 3.5, area)
        self.K = lqr_gain(self.model, self.effort_weight)
        self.M, self.Rv = kalman_gain(self.model, self.meas_noise_rel)
        self.qp = condensed_qp(self.model, self.horizon, self.effort_weight, self.lift_map)
        self.residual = residual_model(self.control_hz, speed, area) if self.residual is not None else None
        self._solvers = []

    def _act(self, obs, state, episode_start):
        n, N = obs.shape[0], self.horizon
        xp_in, plans, duals = state if isinstance(state, tuple) and len(state) == 3 else (None, None, None)
        starts = self._starts(episode_start, n, plans)
        xf = self._estimate(obs, xp_in, episode_start)
        fresh = plans is None or np.shape(plans)[0] != n
        # the previous plan and duals shifted one step (zero at an episode's start): warm start and guess
        guess = np.zeros((n, N)) if fresh else np.where(starts[:, None], 0.0, _shift_rows(plans))
        gduals = np.zeros((n, N)) if fresh else np.where(starts[:, None], 0.0, _shift_rows(duals))
        for _ in range(self.sqp_iterations if self.rti else 1):
            H, q = self._qp_terms(xf, guess)
            guess, gduals = self._solve_all(q, guess, gduals, H)
        return guess[:, :1].copy(), (self._predict(xf, guess[:, 0]), guess, gduals)

    def _qp_terms(self, xf, guess):
        """(H per car or None, q (n, N)) of this step's QP."""
        if self.rti:  # the QP linearised along the guess
            return linearised_qp(self.qp, self.residual, self.model["Phi"], self.model["Gam"], xf, guess)
        q = (xf / self.qp.d) @ self.qp.F.T  # (n, N)
        if self.lift_map:  # the residual lift along the guess as a known input
            z = plan_residual_response(self.residual, self.model["Phi"], self.model["Gam"], xf[:, CHAIN], guess,
                                       self.qp.d)
            q += disturbance_term(self.qp, z)
        return None, q

    def _predict(self, xf, a) -> np.ndarray:
        """lqg's one-step prediction plus (``lift_map``, ``rti``) the residual lift of the applied command."""
        xp = super()._predict(xf, a)
        if self.residual is not None:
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


def _shift_rows(v: np.ndarray) -> np.ndarray:
    """Each row moved one step on, its last entry repeated (the next step's warm start)."""
    return np.concatenate([v[:, 1:], v[:, -1:]], axis=1)
