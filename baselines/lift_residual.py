"""The static lift map's residual in the predictions of ``mpc`` and ``clairvoyant`` (known along a plan).

The airfoil chain (servo + Jones lag) does not depend on the car, so along a planned command
sequence its effective angle at every physics sub-step midpoint is known exactly, and with it the
residual lift force k_v (C_L(alpha_eff) - C_La alpha_eff) the simulator holds over each sub-step
(:func:`aero_env.airfoil.lift_residual_force_of`, ``DiscreteModel.E_mid`` / ``G_res``).  The
predictions add its response to the linear model's: a known input given the plan, so the QP's
matrices do not change (the plan is the previous step's, shifted: one fixed-point step per control
step).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from aero_env.airfoil import lift_params, lift_residual_force_of
from aero_env.arrays import one_blas_thread

DESIGN_STATES = np.arange(13)
CHAIN = slice(5, 9)


@dataclass(frozen=True)
class ResidualModel:
    """``E_mid`` (M, 5): alpha_eff at the M sub-step midpoints from [chain (4), command rad];
    ``G_res`` (M, 13): the design states' response to a unit residual force held over sub-step m;
    ``kv`` [N], the packed lift curve ``kind`` / ``p``; ``amax`` the stall angle [rad]."""

    E_mid: np.ndarray
    G_res: np.ndarray
    kv: float
    kind: int
    p: np.ndarray
    amax: float

    def increment(self, chain: np.ndarray, command_rad: np.ndarray) -> np.ndarray:
        """The design states' increment (n, 13) over one step from the residual lift of chains
        ``chain`` (n, 4) under the held commands ``command_rad`` (n,)."""
        a_mid = np.concatenate([chain, command_rad[:, None]], axis=1) @ self.E_mid.T
        return lift_residual_force_of(a_mid, self.kv, self.kind, self.p) @ self.G_res


@functools.lru_cache(maxsize=32)
@one_blas_thread
def residual_model(control_hz: float = 200.0, speed_kmh: float = 200.0, airfoil_area: float = 0.1,
                   physics_hz: float = 1000.0) -> ResidualModel:
    """The :class:`ResidualModel` of a condition (the environment's own discrete model)."""
    from aero_env.actuators import actuator_of
    from aero_env.config import make_config
    from aero_env.models import airfoil_at, condition_model

    cfg = make_config(control_hz=control_hz, physics_hz=physics_hz, speed_kmh=speed_kmh, airfoil_area=airfoil_area)
    m = condition_model(cfg, actuator_of(cfg), speed_kmh, airfoil_area, False)
    af = airfoil_at(cfg, airfoil_area)
    kind, p = lift_params(af)
    return ResidualModel(E_mid=np.asarray(m.E_mid, float), G_res=np.asarray(m.G_res, float)[:, DESIGN_STATES],
                         kv=float(m.kv), kind=int(kind), p=np.asarray(p, float), amax=float(af.stall_angle))


def plan_residual_response(rm: ResidualModel, Phi: np.ndarray, Gam: np.ndarray, chain0: np.ndarray,
                           plans: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The free response (n, N, 13), scaled by 1 / ``d``, of the residual lift along the plans
    ``plans`` (n, N) of normalised commands from the chains ``chain0`` (n, 4); ``Phi``, ``Gam`` the
    unscaled design model (``Gam`` per normalised command)."""
    n, N = plans.shape
    Pcc, Gc = Phi[CHAIN, CHAIN], Gam[CHAIN]
    Phis = Phi * (1.0 / d)[:, None] * d[None, :]
    chain, z = np.array(chain0, dtype=float), np.zeros((n, Phi.shape[0]))
    out = np.empty((n, N, Phi.shape[0]))
    for j in range(N):
        w = rm.increment(chain, plans[:, j] * rm.amax) / d
        z = z @ Phis.T + w
        out[:, j] = z
        chain = chain @ Pcc.T + plans[:, j:j + 1] * Gc
    return out
