"""Per-step reward: the paper's road-holding index, made additive.

J_RH (eq. 10, |H|^2 reading) weighs the tyre-deflection spectrum by the inverse road
spectrum over 0-20 Hz.  The eq. (6) road has G_zr ~ 1 / ((alpha_r V)^2 + w^2), so that
weight is |jw + alpha_r V|^2 and, with B(s) a 4th-order 20 Hz Butterworth standing for
the band limit,

    y = (s + alpha_r V) B(s) z_def,      E[y^2] ~ int_0^20 G_zdef / G_zr df.

The ``"j_rh"`` reward is -y^2 / E_passive[y^2], E_passive the passive car's stationary
value at the current condition (Lyapunov; for profile roads, the passive twin's mean
square over the episode's road computed at reset), so the mean reward of an episode
estimates -J_RH.  ``"variance"`` is -z_def^2 / E_passive[z_def^2].  Optional terms:
comfort -w_c y_c^2 / E_passive[y_c^2] (y_c the chassis motion weighted like J_C) and effort
-w_e a^2 (a the normalised action).
"""

from __future__ import annotations

import numpy as np

from aero_env.config import RewardParams
from aero_env.dynamics import OUT
from aero_env.elementwise import elementwise


@elementwise
def road_holding_term(signal, norm):
    """-y^2 / E_passive[y^2] [-]: ``signal`` the weighted tyre deflection (or the plain one for
    ``reward="variance"``), ``norm`` the passive car's stationary mean square of it."""
    return -(signal * signal) / norm


@elementwise
def comfort_term(signal, norm, weight):
    """-w_c y_c^2 / E_passive[y_c^2] [-]: the comfort-weighted chassis motion."""
    return -weight * (signal * signal) / norm


@elementwise
def effort_term(action, weight):
    """-w_e a^2 [-]: ``action`` the clipped normalised action."""
    return -weight * (action * action)


def reward_terms(
    y: np.ndarray,
    action: np.ndarray,
    rh_norm: np.ndarray,
    comfort_norm: np.ndarray,
    var_norm: np.ndarray,
    params: RewardParams,
) -> dict[str, np.ndarray]:
    """Each reward term (N,), already signed and weighted."""
    if params.mode == "j_rh":
        road = road_holding_term(y[:, OUT["road_holding_signal"]], rh_norm)
    else:
        road = road_holding_term(y[:, OUT["tire_deflection"]], var_norm)
    terms = {"road_holding": road}
    if params.comfort_weight > 0:
        terms["comfort"] = comfort_term(y[:, OUT["comfort_signal"]], comfort_norm, params.comfort_weight)
    if params.effort_weight > 0:
        terms["effort"] = effort_term(action, params.effort_weight)
    return terms


def term_names(params: RewardParams) -> list[str]:
    """The names of the reward terms ``params`` gives (the keys of :func:`reward_terms`)."""
    return ["road_holding"] + (["comfort"] if params.comfort_weight > 0 else []) + (
        ["effort"] if params.effort_weight > 0 else [])


def total_reward(terms: dict[str, np.ndarray], params: RewardParams) -> np.ndarray:
    """Sum of the terms (N,)."""
    it = iter(terms.values())
    total = next(it).copy()
    for v in it:
        total += v
    return total
