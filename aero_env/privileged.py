"""The privileged road preview: the realised road of an episode, known before it is driven.

Only a :class:`aero_env.policy.PrivilegedPolicy` (e.g. the ``clairvoyant`` reference) is given it,
by the one evaluator (:func:`aero_env.evaluation.run_episodes`) right after the reset; an ordinary
policy sees only its observation through ``predict`` and never holds the environment, so it cannot
read the road by accident.  The preview is a read-only copy: writing to it does not change the road.

What it holds is exactly what the step adds: on the eq. (6) road the core's step ``t`` adds the road
noise's response ``sigma L n_t`` to the state (``L`` the condition model's noise factor, ``n_t`` the
counter normals of the car's key and counter ``t``, :func:`aero_env.rng.counter_normals_block`;
:func:`aero_env.kernels.collapsed_advance`).  So for the linear part of the plant
``x_{t+1} = Ad x_t + Bu command_t + (lift residual) + increments[t]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aero_env.rng import counter_normals_block


@dataclass(frozen=True)
class RoadPreview:
    """The road-noise state increments of every car over its whole episode.

    Attributes
    ----------
    increments : ndarray, shape (N, T, n_x), read-only
        ``increments[i, t]``: the state increment the road adds to car i at step t (units of the
        states: m, m/s, rad ...; the 21 states of :mod:`aero_env.dynamics`, or the full car's
        model states, :mod:`aero_env.full_car.discrete`), t = 0 .. T - 1.
    control_dt : float
        The control period, s.
    conditions : tuple of dict
        Each car's condition (``speed_kmh``, ``iri``, ``airfoil_area``).
    """

    increments: np.ndarray
    control_dt: float
    conditions: tuple


def road_preview(core) -> RoadPreview:
    """The :class:`RoadPreview` of the cars of ``core`` (a :class:`aero_env.core.QuarterCarBatch`) just
    after their reset, over ``core.max_steps`` steps: the quarter car's 21 states, or the full car's
    (both tracks' road noise into its road filters; the rear wheels get it through the delay chains).

    Raises
    ------
    ValueError
        For a profile or ISO 8608 road (``road.model`` not ``"shaped"``), another actuator than the
        airfoil (quarter or full car), or cars that have already stepped.
    """
    cfg = core.config
    if core.profile_road:
        raise ValueError(f"the road preview needs the eq. (6) road (road.model='shaped'), got {cfg.road.model!r}")
    if core.actuator.name != "airfoil":
        raise ValueError(f"the road preview is the airfoil environments' (AeroQuarterCar-v0, AeroFullCar-v0), not "
                         f"{core.actuator.env_id}")
    if np.any(core.t != 0):
        raise ValueError("the road preview is taken right after the reset (some cars have stepped)")
    T, R, n_x = core.max_steps, core.table.layout.R, core.n_x
    out = np.zeros((core.n, T, n_x))
    for i in range(core.n):
        model = core.actuator.linear_part(core._kernel_model(float(core.speed_kmh[i]), float(core.area[i])))
        L = model.noise_factor[:n_x]
        r = min(R, L.shape[1])
        noise = counter_normals_block(core.noise_keys[i:i + 1], 0, R, T)[0]  # (T, R), the step's draws
        out[i] = (noise[:, :r] * float(core.sigma[i])) @ L[:, :r].T
    out.setflags(write=False)
    conds = tuple(core.condition(i) for i in range(core.n))
    return RoadPreview(increments=out, control_dt=1.0 / float(cfg.task.control_hz), conditions=conds)
