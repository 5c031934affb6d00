"""Profile roads (ISO 8608 classes and measured profiles) at an episode's reset.

The eq. (6) road is a state of the augmented plant; a profile road is a sampled height that the
plant integrates as a slope-rate input held over each physics sub-step.  At reset each car gets
the slope rates of its whole episode (a fresh ISO 8608 realisation, or a random stretch of the
measured profile), starts at static equilibrium on the local height, and its reward normalisers
are the passive car's mean squares over that very road (there is no stationary value).
"""

from __future__ import annotations

import numpy as np

from aero_env import road as road_mod
from aero_env.config import EnvConfig
from aero_env.dynamics import OUT

#: States set to the road height at the start (chassis, wheel, road; the twin's chassis and wheel).
HEIGHT_STATES = (0, 2, 4, 17, 19)


def episode_slopes(config: EnvConfig, speed_kmh: float, rng: np.random.Generator,
                   steps: int) -> tuple[np.ndarray, float]:
    """The slope rates (steps, substeps) [m/s] of one car's episode and its initial road height [m]."""
    task, road = config.task, config.road
    M = task.substeps
    n_pts = steps * M + 1
    dx = speed_kmh / 3.6 / task.physics_hz
    length = dx * (n_pts - 1)
    if road.model == "iso8608":
        z = road_mod.iso8608_profile(road.iso_class, length + dx, dx, rng)[:n_pts]
    else:
        dist = np.asarray(road.profile_distance_m)
        elev = np.asarray(road.profile_elevation_m)
        span = dist[-1] - dist[0] - length
        start = dist[0] + (rng.uniform(0.0, span) if span > 0 else 0.0)
        z = road_mod.profile_on_grid(dist, elev, start, dx, n_pts)
    return (np.diff(z) * task.physics_hz).reshape(steps, M), float(z[0])


def passive_mean_squares(model, x0: np.ndarray, slopes: np.ndarray, steps: int) -> tuple[np.ndarray, ...]:
    """The passive car's mean squares of the road-holding signal, the comfort signal and the tyre
    deflection over ``steps`` steps of its own road (the profile roads' reward normalisers)."""
    x = x0.copy()
    Ad_T, C_T = model.Ad.T, model.C_out.T
    acc = np.zeros((x.shape[0], 3))
    for t in range(steps):
        x = x @ Ad_T + slopes[:, t] @ model.G_slope
        y = x @ C_T
        acc[:, 0] += y[:, OUT["road_holding_signal"]] ** 2
        acc[:, 1] += y[:, OUT["comfort_signal"]] ** 2
        acc[:, 2] += y[:, OUT["tire_deflection"]] ** 2
    acc /= steps
    return acc[:, 0], acc[:, 1], acc[:, 2]
