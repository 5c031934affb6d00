"""``clairvoyant``: the non-causal ceiling, the constrained optimum on the realised road known in advance.

Not realisable: it is given the episode's realised road before driving it (the privileged
:class:`aero_env.privileged.RoadPreview`, only through :class:`aero_env.policy.PrivilegedPolicy`)
and reads the true state (``full_state``, as ``lqr``).  Every :data:`RESOLVE_EVERY` steps it solves,
per car with OSQP, the QP of :mod:`baselines.qp` over a window of :data:`WINDOW` future steps with
the *known* road: the same J_RH-shaped cost and effort weight as ``mpc`` / ``lqr``, the same +-15 deg
stop on every command, the same servo and lift lag, on the design model of the environment's own
condition (not the nominal one: the ceiling of each condition), with the DARE terminal weight (an
infinite tail without road beyond the window, or beyond the episode's end).  Between solves it
applies the plan's moves open loop.  Windows overlap (a window of W steps every K steps); the
convergence in W and K is shown by ``benchmarks/clairvoyant_convergence.py``.

With the road known, the free response of the linear design model over the window is
x_j = Phi^j (x_0 - Z_t) + Z_{t+j}, with Z the response of the design model to the road alone from
the episode's start (one recursion per episode), so q = F (x_0 - Z_t) + G vec(Z_{t+1..t+W}).
Named choice: the lift is linear (C_La) in the prediction (``lift_map=True`` adds the static
map's residual along the previous plan, :mod:`baselines.lift_residual`).
"""

from __future__ import annotations

import numpy as np

from aero_env.params import TaskParams
from aero_env.policy import PrivilegedPolicy
from baselines.lift_residual import CHAIN, plan_residual_response, residual_model
from baselines.lqg import DESIGN_STATES, _rate_check, design_model
from baselines.mpc import EFFORT_WEIGHT, EPS_ABS, EPS_REL
from baselines.policies import ClassicalPolicy
from baselines.qp import BoxQPSolver, condensed_qp, disturbance_term

WINDOW = 50  # steps of future road in each QP (0.25 s at 200 Hz)
RESOLVE_EVERY = 10  # steps between solves (the windows overlap by WINDOW - RESOLVE_EVERY)


class RecedingWindow:
    """The clairvoyant's receding-window mechanics, for any number m of commands per step (the quarter
    car's one, the full car's four: :mod:`baselines.clairvoyant_full_car`).

    :meth:`_begin` takes the batch's QP (:class:`baselines.qp.CondensedQP`, scaled coordinates) and
    the road's increments to its design states, and precomputes the road's free response Z;
    :meth:`_next_actions` returns each car's commands (n, m) for the current step from the true
    design state, solving every ``resolve_every`` steps and applying the plan open loop in between.
    Plans are (n, W m), time-major.  Attributes of the subclass: ``window``, ``resolve_every``,
    ``eps_abs``, ``eps_rel``.
    """

    window: int
    resolve_every: int
    eps_abs: float
    eps_rel: float
    _road: np.ndarray | None = None

    @staticmethod
    def _check_window(name: str, window: int, resolve_every: int) -> None:
        if int(window) < 1 or int(resolve_every) < 1 or int(resolve_every) > int(window):
            raise ValueError(f"{name}: need 1 <= resolve_every <= window, got window={window!r}, "
                             f"resolve_every={resolve_every!r}")

    def _begin(self, qp, increments: np.ndarray) -> None:
        """Set up the batch: ``increments`` (n, T, n_x) the road's state increments on the QP's design
        states (SI), one OSQP problem per car."""
        self.qp = qp
        w = increments / qp.d
        n, T, _ = w.shape
        Z = np.zeros((n, T + self.window + 1, w.shape[2]))
        PhiT = qp.Phi.T
        for k in range(T + self.window):
            Z[:, k + 1] = Z[:, k] @ PhiT + (w[:, k] if k < T else 0.0)
        self._road = Z
        self._solvers = [BoxQPSolver(qp.H, self.eps_abs, self.eps_rel) for _ in range(n)]
        self._m = qp.n_inputs
        self._plans = np.zeros((n, self.window * self._m))
        self._duals = np.zeros((n, self.window * self._m))
        self._t = 0
        self._since = self.resolve_every  # solve at the first step

    def _check_road(self, n: int) -> None:
        if self._road is None:
            raise RuntimeError(f"{self.name} has no road: it runs only through aero_env.evaluation (which gives a "
                               "PrivilegedPolicy the realised road after the reset)")
        if n != self._road.shape[0]:
            raise ValueError(f"{self.name}: the road is of {self._road.shape[0]} cars, the observation of {n}")

    def _next_actions(self, x0: np.ndarray) -> np.ndarray:
        """The commands (n, m) of this step; ``x0`` (n, n_x) the true design states, scaled (x / d)."""
        self._check_road(x0.shape[0])
        if self._since >= self.resolve_every:
            self._solve(x0)
            self._since = 0
        m = self._m
        a = self._plans[:, self._since * m:(self._since + 1) * m].copy()
        self._since += 1
        self._t += 1
        return a

    def _residual_term(self, x0: np.ndarray, guess: np.ndarray) -> np.ndarray | None:
        """An extra linear term of the QP along the warm start ``guess`` (default: none)."""
        return None

    def _solve(self, x0: np.ndarray) -> None:
        """New plans for every car from the true state (scaled) and the window's known road."""
        W, t, m = self.window, self._t, self._m
        Zt, Zwin = self._road[:, t], self._road[:, t + 1:t + 1 + W]
        q = (x0 - Zt) @ self.qp.F.T + disturbance_term(self.qp, Zwin)
        k = (self._since if t > 0 else 0) * m
        guess = np.concatenate([self._plans[:, k:], np.tile(self._plans[:, -m:], k // m)], axis=1)
        gduals = np.concatenate([self._duals[:, k:], np.tile(self._duals[:, -m:], k // m)], axis=1)
        extra = self._residual_term(x0, guess)
        if extra is not None:
            q += extra
        for i in range(x0.shape[0]):
            self._plans[i], self._duals[i] = self._solvers[i].solve(q[i], guess[i], gduals[i])


class ClairvoyantPolicy(RecedingWindow, ClassicalPolicy, PrivilegedPolicy):
    """``clairvoyant``: receding-horizon QPs over long windows of the known future road (not realisable).

    ``predict`` needs the road of the batch (:meth:`receive_road`, called by
    :func:`aero_env.evaluation.run_episodes`); without it, it refuses to act.  It acts on every car
    of the batch in lock step (one episode per car, as the evaluator runs them).  On ``AeroFullCar-v0``
    the name stands for :class:`baselines.clairvoyant_full_car.FullCarClairvoyantPolicy`
    (:data:`baselines.policies.FULL_CAR_DESIGNS`).
    """

    name = "clairvoyant"
    observation_set = "full_state"
    rate_specific = True
    realisable = False
    uses = ("z", "z_dot", "z_t", "z_t_dot", "road_height", "alpha", "alpha_rate", "wagner_x1", "wagner_x2",
            "rh_filter_1", "rh_filter_2", "rh_filter_3", "rh_filter_4", "<the realised future road>")

    def __init__(self, control_hz: float = TaskParams().control_hz, window: int = WINDOW,
                 resolve_every: int = RESOLVE_EVERY, effort_weight: float = EFFORT_WEIGHT, eps_abs: float = EPS_ABS,
                 eps_rel: float = EPS_REL, lift_map: bool = False) -> None:
        from aero_env.observation import observation_scales

        self._check_window("clairvoyant", window, resolve_every)
        self.control_hz = float(control_hz)
        self.window, self.resolve_every = int(window), int(resolve_every)
        self.effort_weight, self.eps_abs, self.eps_rel = float(effort_weight), float(eps_abs), float(eps_rel)
        self.lift_map = bool(lift_map)
        self.scales = observation_scales("full_state")[DESIGN_STATES]
        self.condition: dict | None = None
        self._road = None

    def check_config(self, config) -> None:
        _rate_check(self, config)
        self.condition = {"speed_kmh": float(config.task.speed_kmh), "iri": float(config.road.iri),
                          "airfoil_area": float(config.airfoil.area), "alpha_r": float(config.road.alpha_r)}

    def reset(self) -> None:
        self._road = None

    def receive_road(self, preview) -> None:
        """Design for the batch's condition and precompute the road's free response Z (n, T + W + 1, 13)."""
        conds = {(c["speed_kmh"], c["iri"], c["airfoil_area"]) for c in preview.conditions}
        if len(conds) != 1:
            raise ValueError(f"clairvoyant: one condition per batch, got {sorted(conds)}")
        (speed, iri, area), = conds
        alpha_r = (self.condition or {}).get("alpha_r", 0.15)
        self.model = design_model(self.control_hz, speed, iri, area, alpha_r)
        self.residual = residual_model(self.control_hz, speed, area) if self.lift_map else None
        qp = condensed_qp(self.model, self.window, self.effort_weight, disturbance=True)
        self._begin(qp, preview.increments[:, :, DESIGN_STATES])

    def _act(self, obs, state, episode_start):
        self._check_road(obs.shape[0])
        x0 = obs[:, DESIGN_STATES] * self.scales / self.qp.d
        return self._next_actions(x0), state

    def _residual_term(self, x0, guess):
        """With ``lift_map``: the static map's residual along the previous plan (:mod:`baselines.lift_residual`)."""
        if self.residual is None:
            return None
        W = self.window
        z = plan_residual_response(self.residual, self.model["Phi"], self.model["Gam"], (x0 * self.qp.d)[:, CHAIN],
                                   guess, self.qp.d)
        return disturbance_term(self.qp, z.reshape(x0.shape[0], W, -1))
