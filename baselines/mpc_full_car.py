"""``mpc`` designed on the full car (``AeroFullCar-v0``): one centralised constrained MPC for the four airfoils.

The full car's counterpart of the quarter car's :mod:`baselines.mpc`, on ``lqg-fullcar``
(:mod:`baselines.lqg_full_car`) as the quarter car's is on ``lqg``:

* **Estimate.** ``lqg-fullcar``'s Kalman filter (the same class, :class:`FullCarMPCPolicy` is a
  :class:`baselines.lqg_full_car.FullCarLQGPolicy`): the four tyre deflections and the applied,
  saturated commands clip(a, -1, 1), filter form, on the 66-state design model of the
  environment's condition (re-designed per condition by ``check_config``).
* **Prediction model and cost.** The same design model (car, both tracks and the rear wheels'
  Pade delay chains, the four airfoil chains with the 10 Hz servo and the lift lag, the four
  road-holding weight filters) and ``lqg-fullcar``'s J_RH-shaped cost summed over the corners,
  sum_c y_rh,c^2 / rh_norm_c + rho a_c^2 (:func:`baselines.lqg_full_car.scaled_lq`), condensed by
  :func:`baselines.qp.condense` with m = 4 over :data:`HORIZON` steps, the DARE solution as the
  terminal weight: without active constraints the first move is ``lqg-fullcar``'s LQR move
  (tests/test_mpc_full_car.py).  The same QP as the full car's clairvoyant
  (:func:`baselines.clairvoyant_full_car.full_car_qp`) without the road: the road states of the
  estimate evolve by the model (the rear wheels' delay chains carry the front road to the rear,
  the future road noise is zero-mean).
* **Constraint.** The +-15 deg stop as the box -1 <= a_{j,c} <= 1 on every predicted command of
  every corner (the 4 N normalised commands).
* **Solver.** OSQP (:class:`baselines.qp.BoxQPSolver`, one problem per car, the KKT system
  factorised once per condition), solved every control step, warm-started from the previous step's
  plan and duals shifted one step (:func:`baselines.qp.shifted`; zero at an episode's start), with
  adaptive rho off: a solve is a function of its inputs only.

The lift curve, by real-time iteration (``rti=True``, :mod:`baselines.rti_full_car`): every step the
prediction is linearised along the previous plan shifted one step (each corner's residual lift
k_v (C_L - C_La a) and its slope at the predicted sub-step angles), so the QP sees the lift flatten
towards the stall angle; H and q change every step (OSQP's P updated and refactorised); the filter's
prediction adds the four corners' residual lift of the applied commands (its gain stays
``lqg-fullcar``'s).  ``rti=False`` is the linear-lift MPC (H fixed per condition).

Named choices (``benchmarks/mpc_full_car.py --sweep``, development roads 1000.., ``docs/references.md``):
RTI (the front-left gain over ``lqg`` is about 4x the linear-lift MPC's); horizon :data:`HORIZON` =
10 steps (0.05 s: it spans the rear wheels' delay L / V = 47 ms at 200 km/h; 5 and 20 are within
noise of it, 20 and 40 cost 30-60x the wall time with RTI); effort weight :data:`EFFORT_WEIGHT`,
``lqg-fullcar``'s 0.02 (the same cost; 0.01 was ~0.06 points better at the front left on those roads,
within noise, and would make the comparison one of two tunings); OSQP tolerances :data:`EPS_ABS`,
:data:`EPS_REL` = 1e-4, the quarter car's (1e-3 and 1e-5 give the same numbers); the stop is on the
command (the servo's overshoot past it is not constrained); the design is ``lqg-fullcar``'s for the
environment's condition (its configuration: speed, airfoil area, IRI, car; ``check_config``).  A solve
depends on its inputs to the solver's tolerance: OSQP after a Hessian update keeps some history (~1e-4
in a command at eps 1e-4).
"""

from __future__ import annotations

import time

import numpy as np

from aero_env.params import TaskParams
from aero_env.policy import PerCorner
from baselines.clairvoyant_full_car import full_car_qp
from baselines.lqg import EFFORT_WEIGHT as LQG_EFFORT_WEIGHT
from baselines.lqg import MEAS_NOISE_REL
from baselines.lqg_full_car import CORNERS, FullCarLQGPolicy, condition_key
from baselines.mpc import EPS_ABS, EPS_REL, MPCPolicy
from baselines.qp import BoxQPSolver, SolverBank, shifted
from baselines.rti_full_car import full_car_rti, linearised_qp, residual_increment

HORIZON = 10  # steps (0.05 s at 200 Hz)
EFFORT_WEIGHT = LQG_EFFORT_WEIGHT
RTI = True  # the lift curve linearised along the previous plan every step (baselines.rti_full_car)
N_COMMANDS = 4  # the four airfoils, FL, FR, RL, RR


def _check_settings(horizon, effort_weight, eps_abs, eps_rel) -> None:
    """Refuse settings that make no QP (the field and the value in the message)."""
    if isinstance(horizon, bool) or int(horizon) != horizon or int(horizon) < 1:
        raise ValueError(f"mpc-fullcar: horizon must be a positive whole number of steps, got {horizon!r}")
    for field, v in (("effort_weight", effort_weight), ("eps_abs", eps_abs), ("eps_rel", eps_rel)):
        if not (np.isfinite(float(v)) and float(v) > 0.0):
            raise ValueError(f"mpc-fullcar: {field} must be a positive finite number, got {v!r}")


class FullCarMPCPolicy(SolverBank, FullCarLQGPolicy):
    """``mpc-fullcar`` (and ``mpc`` on ``AeroFullCar-v0``): the centralised constrained MPC (module doc).

    Parameters
    ----------
    control_hz : float
        The design's control rate, Hz (refuses another rate).
    horizon : int
        N, prediction steps (the QP has 4 N variables).
    effort_weight : float
        rho, per normalised command squared (dimensionless).
    eps_abs, eps_rel : float
        OSQP's termination tolerances.
    meas_noise_rel : float
        The filter's measurement noise relative to each sensor's passive RMS (``lqg-fullcar``'s).
    adapt : bool
        Re-design for the environment's condition in ``check_config`` (``lqg-fullcar``'s).
    rti : bool
        The lift curve in the prediction by real-time iteration (:mod:`baselines.rti_full_car`); False: the
        linear-lift MPC (H fixed per condition).
    timing : bool
        Append the wall time [s] of every car's solve (Hessian update + warm start + solve) to
        :attr:`solve_times`, its OSQP iterations to :attr:`iterations` and (``rti``) the batch's linearisation
        time per car to :attr:`linearise_times`.
    speed_kmh, iri, airfoil_area : float
        The design condition used outside the evaluator (km/h, m/km, m^2).

    Notes
    -----
    ``state`` is ``(x_{k|k-1} (n_cars, 66), plans (n_cars, 4 N), duals (n_cars, 4 N))``, plans
    time-major (entry 4 j + c: corner c at step j).
    """

    name = "mpc-fullcar"

    def __init__(self, control_hz: float = TaskParams().control_hz, horizon: int = HORIZON,
                 effort_weight: float = EFFORT_WEIGHT, eps_abs: float = EPS_ABS, eps_rel: float = EPS_REL,
                 meas_noise_rel: float = MEAS_NOISE_REL, adapt: bool = True, rti: bool = RTI, timing: bool = False,
                 speed_kmh: float = 200.0, iri: float = 3.5, airfoil_area: float = 0.1) -> None:
        _check_settings(horizon, effort_weight, eps_abs, eps_rel)
        self.horizon, self.eps_abs, self.eps_rel = int(horizon), float(eps_abs), float(eps_rel)
        self.rti = bool(rti)
        self.timing = bool(timing)
        self.solve_times: list[float] = []
        self.linearise_times: list[float] = []
        self.iterations: list[int] = []
        super().__init__(control_hz=control_hz, effort_weight=effort_weight, meas_noise_rel=meas_noise_rel,
                         adapt=adapt, speed_kmh=speed_kmh, iri=iri, airfoil_area=airfoil_area)

    def _use(self, config) -> None:
        """``lqg-fullcar``'s design of ``config`` and the condensed QP of its model (both cached)."""
        super()._use(config)
        key = condition_key(config)
        self.qp = full_car_qp(key, self.horizon, self.effort_weight)
        self.linearisation = full_car_rti(key, self.horizon, self.effort_weight) if self.rti else None
        self._solvers: list[BoxQPSolver] = []

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """(4,) or (N, 4) float32 commands from (35,) or (N, 35) observations: each car's plan's first move."""
        from baselines.policies import ClassicalPolicy

        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None, :] if single else obs
        n = batch.shape[0]
        xp_in, plans, duals = state if isinstance(state, tuple) and len(state) == 3 else (None, None, None)
        width = N_COMMANDS * self.horizon
        fresh = plans is None or np.shape(plans) != (n, width)
        starts = np.ones(n, dtype=bool) if fresh else MPCPolicy._starts(episode_start, n, plans)
        xp = ClassicalPolicy._controller_state(None if fresh else xp_in, n, self.n, episode_start)
        guess = np.zeros((n, width)) if fresh else np.where(starts[:, None], 0.0, shifted(plans, N_COMMANDS))
        gduals = np.zeros((n, width)) if fresh else np.where(starts[:, None], 0.0, shifted(duals, N_COMMANDS))
        xf = self._estimate(batch, xp)
        if self.linearisation is not None:  # the QP linearised along the guess (baselines.rti_full_car)
            t0 = time.perf_counter()
            H, q = linearised_qp(self.linearisation, xf, guess)
            if self.timing:
                self.linearise_times.append((time.perf_counter() - t0) / n)
        else:
            H, q = None, (xf / self.qp.d) @ self.qp.F.T
        new_plans, new_duals = self._solve_all(q, guess, gduals, H)
        a = new_plans[:, :N_COMMANDS].copy()
        out = a.astype(np.float32)
        return (out[0] if single else out), (self._predict(xf, a), new_plans, new_duals)

    def _predict(self, xf: np.ndarray, a: np.ndarray) -> np.ndarray:
        """``lqg-fullcar``'s prediction, plus with ``rti`` the four corners' residual lift of the applied commands."""
        xp = super()._predict(xf, a)
        if self.linearisation is not None:
            xp += residual_increment(self.linearisation, xf, np.clip(a, -1.0, 1.0))
        return xp


class MPCPerCornerPolicy(PerCorner):
    """``mpc-per-corner``: the quarter car's ``mpc`` (:class:`baselines.mpc.MPCPolicy`) at every corner of
    ``AeroFullCar-v0`` on its own tyre deflection (:class:`aero_env.policy.PerCorner`), the decentralised
    reference of :class:`FullCarMPCPolicy` (what ``mpc`` was on the full car before ``mpc-fullcar``)."""

    name = "mpc-per-corner"
    rate_specific = True
    uses = tuple(f"{c}_tire_deflection" for c in CORNERS)

    def __init__(self, control_hz: float = TaskParams().control_hz, **kwargs) -> None:
        super().__init__(MPCPolicy(control_hz=control_hz, **kwargs))
        self.name = "mpc-per-corner"


__all__ = ["EFFORT_WEIGHT", "FullCarMPCPolicy", "HORIZON", "MPCPerCornerPolicy"]
