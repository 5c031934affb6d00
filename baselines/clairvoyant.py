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
from baselines.qp import BoxQPSolver, condensed_qp

WINDOW = 100  # steps of future road in each QP (0.5 s at 200 Hz)
RESOLVE_EVERY = 5  # steps between solves (the windows overlap by WINDOW - RESOLVE_EVERY)


class ClairvoyantPolicy(ClassicalPolicy, PrivilegedPolicy):
    """``clairvoyant``: receding-horizon QPs over long windows of the known future road (not realisable).

    ``predict`` needs the road of the batch (:meth:`receive_road`, called by
    :func:`aero_env.evaluation.run_episodes`); without it, it refuses to act.  It acts on every car
    of the batch in lock step (one episode per car, as the evaluator runs them).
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

        if int(window) < 1 or int(resolve_every) < 1 or int(resolve_every) > int(window):
            raise ValueError(f"clairvoyant: need 1 <= resolve_every <= window, got window={window!r}, "
                             f"resolve_every={resolve_every!r}")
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
        self.qp = condensed_qp(self.model, self.window, self.effort_weight, disturbance=True)
        self.residual = residual_model(self.control_hz, speed, area) if self.lift_map else None
        w = preview.increments[:, :, DESIGN_STATES] / self.qp.d
        n, T, _ = w.shape
        Z = np.zeros((n, T + self.window + 1, w.shape[2]))
        PhiT = self.qp.Phi.T
        for k in range(T + self.window):
            Z[:, k + 1] = Z[:, k] @ PhiT + (w[:, k] if k < T else 0.0)
        self._road = Z
        self._solvers = [BoxQPSolver(self.qp.H, self.eps_abs, self.eps_rel) for _ in range(n)]
        self._plans = np.zeros((n, self.window))
        self._duals = np.zeros((n, self.window))
        self._t = 0
        self._since = self.resolve_every  # solve at the first step

    def _act(self, obs, state, episode_start):
        if self._road is None:
            raise RuntimeError("clairvoyant has no road: it runs only through aero_env.evaluation (which gives a "
                               "PrivilegedPolicy the realised road after the reset)")
        n = obs.shape[0]
        if n != self._road.shape[0]:
            raise ValueError(f"clairvoyant: the road is of {self._road.shape[0]} cars, the observation of {n}")
        if self._since >= self.resolve_every:
            self._solve(obs)
            self._since = 0
        a = self._plans[:, self._since].copy()
        self._since += 1
        self._t += 1
        return a[:, None], state

    def _solve(self, obs) -> None:
        """New plans for every car from the true state and the window's known road."""
        W, t = self.window, self._t
        x0 = obs[:, DESIGN_STATES] * self.scales / self.qp.d
        Zt, Zwin = self._road[:, t], self._road[:, t + 1:t + 1 + W]
        q = (x0 - Zt) @ self.qp.F.T + Zwin.reshape(x0.shape[0], -1) @ self.qp.G.T
        k = self._since if t > 0 else 0
        guess = np.concatenate([self._plans[:, k:], np.repeat(self._plans[:, -1:], k, axis=1)], axis=1)
        gduals = np.concatenate([self._duals[:, k:], np.repeat(self._duals[:, -1:], k, axis=1)], axis=1)
        if self.residual is not None:
            xs = x0 * self.qp.d
            z = plan_residual_response(self.residual, self.model["Phi"], self.model["Gam"], xs[:, CHAIN], guess,
                                       self.qp.d)
            q += z.reshape(x0.shape[0], -1) @ self.qp.G.T
        for i in range(x0.shape[0]):
            self._plans[i], self._duals[i] = self._solvers[i].solve(q[i], guess[i], gduals[i])
