"""``clairvoyant`` on the full car (``AeroFullCar-v0``): the non-causal ceiling of the four airfoils.

Not realisable, like the quarter car's :mod:`baselines.clairvoyant`: it is given the episode's
realised road before driving it (both tracks, :class:`aero_env.privileged.RoadPreview`, through
:class:`aero_env.policy.PrivilegedPolicy` only) and reads the true state (``full_state``, as
``lqr-fullcar``).  Every :data:`RESOLVE_EVERY` steps it solves, per car with OSQP, one centralised
QP over the four commands and a window of :data:`WINDOW` future steps with the known road
(:func:`baselines.qp.condense` with m = 4, warm-started from the previous plan):

* the prediction model is the full car's design model, :func:`baselines.lqg_full_car.design_model`
  of the environment's own condition (the simulator's exact discrete model on its 66 design
  states at 200 km/h: car, both tracks and the rear wheels' Pade delay chains, the four airfoil
  chains with the servo and the lift lag, the four road-holding weight filters);
* the cost is ``lqr-fullcar`` / ``lqg-fullcar``'s: sum_c y_rh,c^2 / rh_norm_c + rho a_c^2
  (:func:`baselines.lqg_full_car.scaled_lq`, four times the mean over the corners), rho =
  :data:`baselines.lqg.EFFORT_WEIGHT`, the DARE solution of the same cost as the terminal weight
  (the infinite tail without road beyond the window or the episode's end);
* the +-15 deg stop on every command (the box -1 <= u <= 1 on the 4 W normalised commands).

The road enters exactly as the environment steps it: the preview's increments on the design states
(the noise into both tracks' road filters; the rear wheels see it through the delay chains of the
model, L / V later, as the simulator does), so the free response over the window is
x_j = Phi^j (x_0 - Z_t) + Z_{t+j} (:class:`baselines.clairvoyant.RecedingWindow`).  Named choice:
the lift is linear (C_La) in the prediction, as the quarter car's default.

Form: condensed (the decision vector is the 4 W commands only, the dense Hessian (4 W)^2 built
once per condition and factorised once by OSQP; only the linear term changes per solve).  With
W = 50 it is a 200-variable QP.
"""

from __future__ import annotations

import functools

import numpy as np

from aero_env import FULL_CAR_ENV_ID
from aero_env.arrays import one_blas_thread
from aero_env.params import TaskParams
from aero_env.policy import PrivilegedPolicy
from baselines.clairvoyant import RecedingWindow
from baselines.lqg import EFFORT_WEIGHT, _rate_check
from baselines.lqg_full_car import _nominal_config, condition_key, design, full_state_map, scaled_lq
from baselines.mpc import EPS_ABS, EPS_REL
from baselines.qp import CondensedQP, condense

WINDOW = 50  # steps of future road in each QP (0.25 s at 200 Hz; benchmarks/clairvoyant_convergence.py --vehicle)
RESOLVE_EVERY = 10  # steps between solves


@functools.lru_cache(maxsize=16)
@one_blas_thread
def full_car_qp(key: tuple, window: int, effort_weight: float) -> CondensedQP:
    """The condensed QP of a condition (:func:`baselines.lqg_full_car.condition_key`) over ``window``
    steps: four commands per step, the J_RH-shaped cost of ``lqr-fullcar`` (cached)."""
    dm = design(key, effort_weight)["dm"]
    return condense(scaled_lq(dm, effort_weight), window, effort_weight)


class FullCarClairvoyantPolicy(RecedingWindow, PrivilegedPolicy):
    """``clairvoyant-fullcar`` (and ``clairvoyant`` on ``AeroFullCar-v0``): the module's ceiling.

    Parameters
    ----------
    control_hz : float
        The design's control rate, Hz (refuses another rate).
    window : int
        W, steps of known future road in each QP.
    resolve_every : int
        K, steps between solves (1 <= K <= W); the plan's moves are applied open loop in between.
    effort_weight : float
        rho (dimensionless, per normalised command squared).
    eps_abs, eps_rel : float
        OSQP's tolerances (``mpc``'s).
    """

    name = "clairvoyant-fullcar"
    env_id = FULL_CAR_ENV_ID
    observation_set = "full_state"
    rate_specific = True
    realisable = False
    uses = ("<the 66 design states of full_state>", "<the realised future road of both tracks>")

    def __init__(self, control_hz: float = TaskParams().control_hz, window: int = WINDOW,
                 resolve_every: int = RESOLVE_EVERY, effort_weight: float = EFFORT_WEIGHT, eps_abs: float = EPS_ABS,
                 eps_rel: float = EPS_REL) -> None:
        self._check_window(self.name, window, resolve_every)
        self.control_hz = float(control_hz)
        self.window, self.resolve_every = int(window), int(resolve_every)
        self.effort_weight, self.eps_abs, self.eps_rel = float(effort_weight), float(eps_abs), float(eps_rel)
        self._road = None
        self._use(_nominal_config(control_hz=self.control_hz))

    def _use(self, config) -> None:
        self.config = config
        self.key = condition_key(config)
        self.idx, self.scale = full_state_map(config, design(self.key, self.effort_weight)["dm"])
        self.design_qp = full_car_qp(self.key, self.window, self.effort_weight)

    def check_config(self, config) -> None:
        """Refuse another vehicle, observation or rate; design for the environment's own condition."""
        if config.vehicle != "full_car" or config.observation.kind != "full_state":
            raise ValueError(f"policy {self.name!r} acts on {FULL_CAR_ENV_ID} with observation='full_state', got "
                             f"vehicle={config.vehicle!r}, observation={config.observation.kind!r}")
        _rate_check(self, config)
        self._use(config)

    def reset(self) -> None:
        self._road = None

    def receive_road(self, preview) -> None:
        """Take the batch's road; every car must drive the design's condition (speed, IRI, area)."""
        task = self.config
        want = (float(task.task.speed_kmh), float(task.road.iri), float(task.airfoil.area))
        for i, c in enumerate(preview.conditions):
            got = (float(c["speed_kmh"]), float(c["iri"]), float(c["airfoil_area"]))
            if not np.allclose(got, want, rtol=1e-12, atol=0.0):
                raise ValueError(f"{self.name}: car {i} drives (speed_kmh, iri, airfoil_area) = {got}, the design "
                                 f"is for {want} (one condition per batch, the environment's)")
        self._begin(self.design_qp, preview.increments[:, :, self.idx])

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """(4,) or (N, 4) float32 commands from ``full_state`` observations (35 + ... entries)."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None, :] if single else obs
        self._check_road(batch.shape[0])
        x0 = batch[:, self.idx] * self.scale / self.qp.d
        a = self._next_actions(x0).astype(np.float32)
        return (a[0] if single else a), state


__all__ = ["FullCarClairvoyantPolicy", "RESOLVE_EVERY", "WINDOW", "full_car_qp"]
