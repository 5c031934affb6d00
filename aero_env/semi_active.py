"""The semi-active damper actuator: ``AeroQuarterCarDamper-v0``'s model.

The references of Fig. 4 of Corno et al. (passive-damper sweep, sky-hook, ground-hook) act
on the suspension damper.  ``AeroQuarterCarDamper-v0`` is ``AeroQuarterCar-v0`` with this
actuator in place of the airfoil's angle: the same batch core, the same single and vector
environments (:class:`aero_env.env.AeroQuarterCarEnv`, :class:`aero_env.vector_env.AeroQuarterCarVectorEnv`
with ``actuator="damper"``), the same augmented plant (car, eq. 6 road, airfoil chain held at
zero, the reward's weight filters, the passive twin with Table I's c0 = 2500 N s/m), road
calibration, observation, reward, normalisers and metrics.  This module is what differs: the
action map, the nonlinear input (the damper force) and the extra task signals.

Action
    ``Box(-1, 1, (1,))``: the damper coefficient
    ``c = c_min + (a + 1) / 2 (c_max - c_min)`` [N s/m] with :class:`~aero_env.params.DamperParams`
    bounds (default ``c_min = 500``, ``c_max = 6000``, around Table I's 2500; a = -3/11 gives
    the passive car), clipped to [-1, 1], zero-order held over the control period.

Physics (the sequential sub-step scheme)
    The damper force depends on the state, so it cannot be held over a whole control period
    like the airfoil command.  Write it as the passive damper (inside the linear plant,
    integrated exactly) plus the extra force ``dF = -(c - c0) (z_dot - z_t_dot)`` on the
    chassis (and ``+dF`` on the wheel).  dF is held over each physics sub-step
    (``physics_hz``, default 1 kHz: 5 sub-steps at the default 200 Hz control rate) at its
    implicit-midpoint value: dF = -(c - c0) v_mid with v_mid the suspension velocity at the
    sub-step midpoint, which itself depends linearly on dF, so dF has a closed form
    (:func:`damper_force_mid_of`; second order in the sub-step, unconditionally stable in the
    damper term; the noise is left out of the midpoint prediction).  The linear part, dF's
    response and the road noise are discretised exactly per sub-step (matrix exponential, Van
    Loan; :func:`damper_model`).  With c constant this reproduces the linear car with that
    damper (``tests/test_baselines.py``).  The airfoil stays at 0.

Task signals
    ``info["metrics"]`` as ``AeroQuarterCar-v0`` (``power_rms_w`` and the saturation fraction
    are 0: no airfoil), plus ``damper_power_mean_w`` (mean power dissipated by the damper) and
    ``damper_coefficient_mean`` (mean c), in both metrics modes.

Backend: the numpy backend of the batch core (the numba kernel implements the collapsed
scheme of the airfoil car only).  Road: the eq. (6) road (``road_model="shaped"``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from aero_env import dynamics as dyn
from aero_env.arrays import one_blas_thread
from aero_env.dynamics import OUT, DiscreteModel
from aero_env.elementwise import elementwise
from aero_env.params import DamperParams

DAMPER_ENV_ID = "AeroQuarterCarDamper-v0"

#: Task signals the damper adds to the records (Welch) or to the running sums (streaming).
EXTRA_SIGNALS = ("damper_power", "damper_c")
#: Episode metrics of the extra signals: their means over the episode.
EXTRA_METRICS = {"damper_power_mean_w": "damper_power", "damper_coefficient_mean": "damper_c"}


@elementwise
def damper_force_mid_of(v_mid_free, dc, g_mid):
    """Extra damper force held over a sub-step [N]: dF = -dc v_mid, with the midpoint velocity
    v_mid = v_mid_free + g_mid dF solved for dF (``dc = c - c0`` [N s/m])."""
    return -dc * v_mid_free / (1.0 + dc * g_mid)


@elementwise
def damper_force_of(v, dc):
    """Extra damper force at suspension velocity ``v`` [m/s]: -dc v [N]."""
    return -dc * v


@elementwise
def damper_dissipation_of(v_mid_free, force, c, g_mid):
    """Power the whole damper dissipates at the sub-step midpoint, c v_mid^2 [W]."""
    v = v_mid_free + force * g_mid
    return c * v * v


@dataclass(frozen=True)
class DamperModel:
    """The damper car discretised per physics sub-step, and its actuator's input map.

    The sequential scheme of the core's numpy backend (``kernels.numpy_step``) asks a model for
    the matrices below and for four functions: :meth:`control` (the action's held parameters),
    :meth:`held_input` (the input held over a sub-step, from the state-dependent probe
    ``v_mid @ x``), :meth:`substep_signal` / :meth:`step_signals` (the task signals) and
    :meth:`input_now` (the input at a sampling instant, for the outputs).  A new actuator with a
    state-dependent input writes these, not a step loop.

    Attributes
    ----------
    sub : DiscreteModel
        ``Ad`` the transition over one sub-step h, ``Bu`` the response to a unit extra damper
        force [N] held over h, ``noise_factor`` the road noise over h (sigma = 1 m), ``C_out``
        the outputs (21 states, or the 29 of the streaming-metric extension).
    passive : DiscreteModel
        The control-period model of the same condition: its kv and passive-car normalisers.
    v_mid : (S,) ndarray
        Suspension velocity at a sub-step's midpoint from the state at its start (dF = 0).
    g_mid : float
        Its response to dF [m/s per N].
    force_outputs : dict
        Output row -> mass [kg] (signed) that the extra force divides into.
    substeps : int
    damper : DamperParams
    c0 : float
        The passive damper [N s/m] (Table I), inside the linear plant.
    """

    sub: DiscreteModel
    passive: DiscreteModel
    v_mid: np.ndarray
    g_mid: float
    force_outputs: dict
    substeps: int
    damper: DamperParams
    c0: float
    velocity_states: tuple = (1, 3)  # z_dot, z_t_dot: the suspension velocity is their difference

    def control(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(c, c - c0) [N s/m] of the clipped actions."""
        c = self.damper.coefficient(action)
        return c, c - self.c0

    def held_input(self, probe: np.ndarray, ctrl) -> np.ndarray:
        """The extra damper force held over a sub-step [N] (implicit midpoint)."""
        return damper_force_mid_of(probe, ctrl[1], self.g_mid)

    def substep_signal(self, probe: np.ndarray, force: np.ndarray, ctrl) -> np.ndarray:
        """The dissipated power of a sub-step [W] (averaged over the step)."""
        return damper_dissipation_of(probe, force, ctrl[0], self.g_mid)

    def step_signals(self, total: np.ndarray, ctrl) -> dict[str, np.ndarray]:
        """The extra task signals (:data:`EXTRA_SIGNALS`) of a step."""
        return {"damper_power": total / self.substeps, "damper_c": ctrl[0]}

    def input_now(self, x: np.ndarray, ctrl) -> np.ndarray:
        """The extra damper force at the state ``x`` [N] (for the outputs)."""
        i, j = self.velocity_states
        return damper_force_of(x[:, i] - x[:, j], ctrl[1])

    @property
    def kv(self) -> float:
        return self.passive.kv

    @property
    def rh_norm(self) -> float:
        return self.passive.rh_norm

    @property
    def comfort_norm(self) -> float:
        return self.passive.comfort_norm

    @property
    def C_out(self) -> np.ndarray:
        return self.passive.C_out


@functools.lru_cache(maxsize=256)
@one_blas_thread
def damper_model(car, airfoil, servo, speed_mps: float, alpha_r: float, control_dt: float, substeps: int,
                 band_hz: float, streaming: bool, damper: DamperParams) -> DamperModel:
    """The sequential-scheme model of the damper car at one condition (cached)."""
    a_t = alpha_r * speed_mps
    cp = dyn.continuous_plant(car, airfoil, servo, speed_mps, a_t, a_t, band_hz)
    A = cp["A"]
    b_f = np.zeros(dyn.N_STATES)  # extra damper force: +dF/M on the chassis, -dF/m on the wheel
    b_f[1] = 1.0 / car.sprung_mass
    b_f[3] = -1.0 / car.unsprung_mass
    h = control_dt / substeps
    Phi, Gam = dyn.zoh(A, b_f[:, None], h)
    Phi_half, Gam_half = dyn.zoh(A, b_f[:, None], 0.5 * h)
    v_mid = Phi_half.T[:, 1] - Phi_half.T[:, 3]
    Qh = dyn.van_loan_covariance(A, cp["b_noise"], 2.0 * a_t, h)
    n, p = dyn.N_STATES, cp["C_out"].shape[0]
    sub = DiscreteModel(
        Ad=Phi, Bu=Gam[:, 0], G_res=np.zeros((substeps, n)), G_slope=np.zeros((substeps, n)),
        noise_factor=dyn.covariance_factor(Qh), E_mid=np.zeros((substeps, 5)),
        E_power=np.zeros((substeps, 2, 5)), C_out=cp["C_out"],
        D_u=np.zeros(p), kv=float(cp["kv"]), rh_norm=0.0, comfort_norm=0.0,
    )
    if streaming:
        sub = dyn.streaming_model(sub)
        v_mid = np.concatenate([v_mid, np.zeros(dyn.N_STREAM_STATES - n)])
    passive = dyn.build_discrete_model(car, airfoil, servo, speed_mps, alpha_r, control_dt, substeps, False, band_hz)
    force_outputs = {OUT["chassis_accel"]: car.sprung_mass, OUT["wheel_accel_linear"]: -car.unsprung_mass}
    return DamperModel(sub=sub, passive=passive, v_mid=v_mid, g_mid=float(Gam_half[1, 0] - Gam_half[3, 0]),
                       force_outputs=force_outputs, substeps=substeps, damper=damper, c0=car.damping)


def rest_action(damper: DamperParams, c0: float) -> float:
    """The action of the passive damper ``c0`` [N s/m] (what the car holds before its first action)."""
    return float(damper.action(c0))


__all__ = ["DAMPER_ENV_ID", "EXTRA_METRICS", "EXTRA_SIGNALS", "DamperModel", "DamperParams", "damper_model",
           "damper_dissipation_of", "damper_force_mid_of", "damper_force_of", "rest_action"]
