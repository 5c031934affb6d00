"""The batched simulation core shared by the single and the vector environment.

:class:`QuarterCarBatch` holds N cars (state arrays with a leading batch axis), their
passive twins and roads, and wires the plain functions of :mod:`aero_env.dynamics`
(physics), :mod:`aero_env.observation` and :mod:`aero_env.reward`.  The single
environment is the case N = 1.  Per-car randomness comes from per-car
``numpy.random.Generator`` objects at reset only; in the step it is a pure function of a
per-car key and the step counter (:func:`aero_env.dynamics.counter_normals`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace
from typing import Any

import numpy as np

from aero_env import dynamics as dyn
from aero_env import observation as obs_mod
from aero_env import reward as reward_mod
from aero_env.airfoil import actuator_power, lift_coefficient
from aero_env.config import EnvConfig
from aero_env.dynamics import OUT
from aero_env.params import replace_checked

RECORDED = (
    "tire_deflection", "passive_tire_deflection", "chassis_accel", "passive_chassis_accel",
    "road_height", "alpha", "alpha_command", "power",
)
_KEY_MAX = np.iinfo(np.uint64).max


@functools.lru_cache(maxsize=512)
def _cached_model(car, airfoil, servo, speed_mps, alpha_r, control_dt, substeps, profile_road, band_hz):
    return dyn.build_discrete_model(
        car, airfoil, servo, speed_mps, alpha_r, control_dt, substeps, profile_road, band_hz
    )


@functools.lru_cache(maxsize=512)
def _stationary_factor(car, airfoil, servo, speed_mps, alpha_r):
    P, _ = dyn.stationary_covariance(car, airfoil, servo, speed_mps, alpha_r, 1.0)
    return dyn.covariance_factor(P, rel_tol=1e-12)


@functools.lru_cache(maxsize=64)
def sigma_for_iri(iri: float, alpha_r: float) -> float:
    """Road standard deviation sigma [m] of eq. (6) for a target IRI [m/km] (analytic)."""
    from aero_env import road

    return float(road.sigma_for_iri(iri, alpha_r=alpha_r))


class QuarterCarBatch:
    """N independent cars sharing one configuration (up to per-reset randomisation).

    Parameters
    ----------
    config : EnvConfig
    num_cars : int
    """

    def __init__(self, config: EnvConfig, num_cars: int) -> None:
        if num_cars < 1:
            raise ValueError(f"num_cars must be >= 1, got {num_cars!r}")
        self.config = config
        self.n = num_cars
        self.task = config.task
        self.profile_road = config.road.model != "shaped"
        self.max_steps = config.task.episode_steps
        self.obs_kind = config.observation.kind
        self.obs_dim = obs_mod.observation_dim(self.obs_kind)
        self.alpha_max = config.airfoil.stall_angle
        self._nominal = self._condition_model(config.task.speed_kmh, config.airfoil.area)
        self._per_car = config.randomize.changes_model
        n = num_cars
        self.x = np.zeros((n, dyn.N_STATES))
        self.prev_action = np.zeros(n)
        self.t = np.zeros(n, dtype=np.int64)
        self.noise_keys = np.zeros(n, dtype=np.uint64)
        self.sensor_keys = np.zeros(n, dtype=np.uint64)
        self.sigma = np.full(n, self._sigma(config.road.iri))
        self.speed_kmh = np.full(n, config.task.speed_kmh)
        self.area = np.full(n, config.airfoil.area)
        self.iri = np.full(n, config.road.iri)
        self.rh_norm = np.ones(n)
        self.comfort_norm = np.ones(n)
        self.var_norm = np.ones(n)
        self.models: list[dyn.DiscreteModel] = [self._nominal] * (n if self._per_car else 1)
        self._stack_models()
        self.scales = obs_mod.observation_scales(self.obs_kind)
        self.slopes: np.ndarray | None = None
        self.record = config.record_metrics
        if self.record:
            self.buf = np.zeros((len(RECORDED), n, self.max_steps))
        self._set_norms(np.arange(n))

    # ------------------------------------------------------------------ models
    def _condition_model(self, speed_kmh: float, area: float) -> dyn.DiscreteModel:
        cfg = self.config
        af = cfg.airfoil if area == cfg.airfoil.area else replace_checked(cfg.airfoil, {"area": area})
        return _cached_model(
            cfg.car, af, cfg.servo, speed_kmh / 3.6, cfg.road.alpha_r, cfg.task.control_dt,
            cfg.task.substeps, self.profile_road, cfg.reward.band_hz,
        )

    def _airfoil(self, area: float):
        cfg = self.config
        return cfg.airfoil if area == cfg.airfoil.area else replace_checked(cfg.airfoil, {"area": area})

    def _stack_models(self) -> None:
        ms = self.models
        if not self._per_car:
            m = ms[0]
            self.Ad_T, self.Bu, self.G_res, self.L_T = m.Ad.T, m.Bu, m.G_res, m.noise_factor.T
            self.E_mid_T, self.G_slope, self.C_T, self.D_u = m.E_mid.T, m.G_slope, m.C_out.T, m.D_u
            self.kv = np.full(self.n, m.kv)
        else:
            self.Ad_T = np.stack([m.Ad.T for m in ms])
            self.Bu = np.stack([m.Bu for m in ms])
            self.G_res = np.stack([m.G_res for m in ms])
            r = max(m.noise_factor.shape[1] for m in ms)
            self.L_T = np.stack([np.pad(m.noise_factor, ((0, 0), (0, r - m.noise_factor.shape[1]))).T for m in ms])
            self.E_mid_T = np.stack([m.E_mid.T for m in ms])
            self.G_slope = np.stack([m.G_slope for m in ms])
            self.C_T = np.stack([m.C_out.T for m in ms])
            self.D_u = np.stack([m.D_u for m in ms])
            self.kv = np.array([m.kv for m in ms])
        self.noise_rank = self.L_T.shape[-2]

    def _sigma(self, iri: float) -> float:
        if self.profile_road:
            return 0.0
        return sigma_for_iri(float(iri), float(self.config.road.alpha_r))

    def _set_norms(self, idx: np.ndarray) -> None:
        if self.profile_road:
            return  # set from the passive pass over the profile at reset
        for i in idx:
            m = self.models[i] if self._per_car else self._nominal
            s2 = self.sigma[i] ** 2
            self.rh_norm[i] = max(m.rh_norm * s2, 1e-300)
            self.comfort_norm[i] = max(m.comfort_norm * s2, 1e-300)
            P_f = _stationary_factor(self.config.car, self._airfoil(self.area[i]), self.config.servo,
                                     self.speed_kmh[i] / 3.6, self.config.road.alpha_r)
            row = m.C_out[OUT["tire_deflection"]] @ P_f
            self.var_norm[i] = max(float(row @ row) * s2, 1e-300)

    # ------------------------------------------------------------------ reset
    def reset_cars(self, idx: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """Reset the cars ``idx``, each drawing from its own generator ``rngs[k]``."""
        cfg = self.config
        rnd = cfg.randomize
        changed = False
        for k, i in enumerate(idx):
            rng = rngs[k]
            self.noise_keys[i] = rng.integers(0, _KEY_MAX, dtype=np.uint64, endpoint=True)
            self.sensor_keys[i] = rng.integers(0, _KEY_MAX, dtype=np.uint64, endpoint=True)
            if rnd.speed_kmh is not None:
                self.speed_kmh[i] = float(np.round(rng.uniform(*rnd.speed_kmh)))
            if rnd.airfoil_area is not None:
                self.area[i] = float(np.round(rng.uniform(*rnd.airfoil_area), 3))
            if rnd.iri is not None:
                self.iri[i] = float(rng.uniform(*rnd.iri))
                self.sigma[i] = self._sigma(self.iri[i])
            if self._per_car:
                self.models[i] = self._condition_model(self.speed_kmh[i], self.area[i])
                changed = True
            self.x[i] = 0.0
            if not self.profile_road:
                P_f = _stationary_factor(cfg.car, self._airfoil(self.area[i]), cfg.servo,
                                         self.speed_kmh[i] / 3.6, cfg.road.alpha_r)
                self.x[i] = P_f @ rng.standard_normal(P_f.shape[1]) * self.sigma[i]
                # exact in exact arithmetic: the passive airfoil is at rest, the twin equals the car
                self.x[i, dyn.AERO] = 0.0
                self.x[i, dyn.TWIN] = self.x[i, dyn.CAR]
        if changed:
            self._stack_models()
        self.prev_action[idx] = 0.0
        self.t[idx] = 0
        if self.profile_road:
            self._reset_profiles(idx, rngs)
        self._set_norms(idx)
        if self.record:
            self.buf[:, idx, :] = 0.0

    def _reset_profiles(self, idx: np.ndarray, rngs: list[np.random.Generator]) -> None:
        from aero_env import road as road_mod

        cfg = self.config
        M = cfg.task.substeps
        n_pts = self.max_steps * M + 1
        if self.slopes is None:
            self.slopes = np.zeros((self.n, self.max_steps, M))
            self.road_z0 = np.zeros(self.n)
        for k, i in enumerate(idx):
            v = self.speed_kmh[i] / 3.6
            dx = v / cfg.task.physics_hz
            length = dx * (n_pts - 1)
            if cfg.road.model == "iso8608":
                z = road_mod.iso8608_profile(cfg.road.iso_class, length + dx, dx, rngs[k])[:n_pts]
            else:
                dist = np.asarray(cfg.road.profile_distance_m)
                elev = np.asarray(cfg.road.profile_elevation_m)
                span = dist[-1] - dist[0] - length
                start = dist[0] + (rngs[k].uniform(0.0, span) if span > 0 else 0.0)
                z = road_mod.profile_on_grid(dist, elev, start, dx, n_pts)
            self.slopes[i] = (np.diff(z) * cfg.task.physics_hz).reshape(self.max_steps, M)
            self.road_z0[i] = z[0]
            # start at static equilibrium on the local road height
            self.x[i, [0, 2, 4, 17, 19]] = z[0]
        self._profile_norms(idx)

    def _profile_norms(self, idx: np.ndarray) -> None:
        """Normalisers of profile roads: the passive car's mean squares over its own road."""
        x = self.x[idx].copy()
        sub = np.asarray(idx)
        acc = np.zeros((len(sub), 3))
        for t in range(self.max_steps):
            x = self._advance(x, np.zeros(len(sub)), None, self.slopes[sub, t], sub)
            y = self._outputs(x, np.zeros(len(sub)), sub)
            acc[:, 0] += y[:, OUT["road_holding_signal"]] ** 2
            acc[:, 1] += y[:, OUT["comfort_signal"]] ** 2
            acc[:, 2] += y[:, OUT["tire_deflection"]] ** 2
        acc /= self.max_steps
        self.rh_norm[sub] = np.maximum(acc[:, 0], 1e-300)
        self.comfort_norm[sub] = np.maximum(acc[:, 1], 1e-300)
        self.var_norm[sub] = np.maximum(acc[:, 2], 1e-300)

    # ------------------------------------------------------------------ step
    def _advance(self, x, command, noise, slope, sub=None):
        if not self._per_car:
            x_next = x @ self.Ad_T
            x_next += command[:, None] * self.Bu
            if self.config.airfoil.lift_curve != "linear":
                chain = np.concatenate([x[:, dyn.AERO], command[:, None]], axis=1)
                a_mid = chain @ self.E_mid_T
                res = self.kv[0] * (lift_coefficient(a_mid, self.config.airfoil) - self.config.airfoil.lift_slope * a_mid)
                x_next += res @ self.G_res
            if noise is not None:
                x_next += noise @ self.L_T
            if slope is not None:
                x_next += slope @ self.G_slope
            return x_next
        s = slice(None) if sub is None else sub
        x_next = np.einsum("ni,nij->nj", x, self.Ad_T[s])
        x_next += command[:, None] * self.Bu[s]
        if self.config.airfoil.lift_curve != "linear":
            chain = np.concatenate([x[:, dyn.AERO], command[:, None]], axis=1)
            a_mid = np.einsum("ni,nij->nj", chain, self.E_mid_T[s])
            res = self.kv[s][:, None] * (lift_coefficient(a_mid, self.config.airfoil) - self.config.airfoil.lift_slope * a_mid)
            x_next += np.einsum("nj,nji->ni", res, self.G_res[s])
        if noise is not None:
            x_next += np.einsum("nr,nri->ni", noise, self.L_T[s])
        if slope is not None:
            x_next += np.einsum("nj,nji->ni", slope, self.G_slope[s])
        return x_next

    def _outputs(self, x, command, sub=None):
        if not self._per_car:
            return x @ self.C_T + command[:, None] * self.D_u
        s = slice(None) if sub is None else sub
        return np.einsum("ni,nij->nj", x, self.C_T[s]) + command[:, None] * self.D_u[s]

    def step(self, action: np.ndarray) -> dict[str, Any]:
        """Advance every car by one control period.

        Parameters
        ----------
        action : (N,) ndarray
            Normalised actions; clipped to [-1, 1] (the physical stop) and scaled to
            +-stall angle.

        Returns
        -------
        dict
            ``obs`` (N, d) float32, ``reward`` (N,), ``terms`` (dict of (N,) arrays),
            ``truncated`` (N,) bool, ``outputs`` (N, p), ``command`` (N,) [rad].
        """
        a = np.clip(action, -1.0, 1.0)
        command = a * self.alpha_max
        noise = None
        if not self.profile_road:
            if self._same_t():
                noise = dyn.counter_normals(self.noise_keys, int(self.t[0]), self.noise_rank)
            else:
                noise = self._normals_per_car(self.noise_keys, self.noise_rank)
            noise *= self.sigma[:, None]
        slope = None
        if self.profile_road:
            slope = self.slopes[np.arange(self.n), np.minimum(self.t, self.max_steps - 1)]
        self.x = self._advance(self.x, command, noise, slope)
        y = self._outputs(self.x, command)
        terms = reward_mod.reward_terms(y, a, self.rh_norm, self.comfort_norm, self.var_norm, self.config.reward)
        reward = reward_mod.total_reward(terms, self.config.reward)
        obs = self._observe(y, a)
        if self.record:
            self._record(y, command)
        self.t += 1
        self.prev_action = a
        truncated = self.t >= self.max_steps
        return {"obs": obs, "reward": reward, "terms": terms, "truncated": truncated, "outputs": y, "command": command}

    def reward_term_names(self) -> list[str]:
        """Names of the reward terms this configuration reports."""
        r = self.config.reward
        names = ["road_holding"]
        if r.comfort_weight > 0:
            names.append("comfort")
        if r.effort_weight > 0:
            names.append("effort")
        return names

    def _same_t(self) -> bool:
        t = self.t
        return bool(t.size == 1 or (t[0] == t).all())

    def _normals_per_car(self, keys: np.ndarray, r: int) -> np.ndarray:
        out = np.empty((self.n, r))
        for tv in np.unique(self.t):
            sel = self.t == tv
            out[sel] = dyn.counter_normals(keys[sel], int(tv), r)
        return out

    def lift_force(self, y: np.ndarray, sub=None) -> np.ndarray:
        """Lift force [N] at the sampling instants (static map of alpha_eff)."""
        af = self.config.airfoil
        kv = self.kv if sub is None else self.kv[sub]
        return kv * lift_coefficient(y[:, OUT["alpha_eff"]], af)

    def wheel_accel(self, y: np.ndarray) -> np.ndarray:
        """Wheel acceleration [m/s^2] including the nonlinear lift residual."""
        af = self.config.airfoil
        ae = y[:, OUT["alpha_eff"]]
        res = self.kv * (lift_coefficient(ae, af) - af.lift_slope * ae)
        return y[:, OUT["wheel_accel_linear"]] + res / self.config.car.unsprung_mass

    def _observe(self, y: np.ndarray, a: np.ndarray) -> np.ndarray:
        noise = None
        if self.config.observation.noise_std > 0:
            noise = self._sensor_normals() * self.config.observation.noise_std
        return obs_mod.build_observation(self.obs_kind, y, self.x, self.wheel_accel(y), a, self.scales, noise)

    def _sensor_normals(self) -> np.ndarray:
        if self._same_t():
            return dyn.counter_normals(self.sensor_keys, int(self.t[0]), self.obs_dim)
        return self._normals_per_car(self.sensor_keys, self.obs_dim)

    def observe_reset(self) -> np.ndarray:
        """Observation right after reset (zero command, zero previous action)."""
        zeros = np.zeros(self.n)
        y = self._outputs(self.x, zeros)
        return self._observe(y, zeros)

    def _record(self, y: np.ndarray, command: np.ndarray) -> None:
        rows = np.arange(self.n)
        t = np.minimum(self.t, self.max_steps - 1)
        b = self.buf
        b[0, rows, t] = y[:, OUT["tire_deflection"]]
        b[1, rows, t] = y[:, OUT["passive_tire_deflection"]]
        b[2, rows, t] = y[:, OUT["chassis_accel"]]
        b[3, rows, t] = y[:, OUT["passive_chassis_accel"]]
        b[4, rows, t] = y[:, OUT["road_height"]]
        b[5, rows, t] = y[:, OUT["alpha"]]
        b[6, rows, t] = command
        b[7, rows, t] = self._power(y)

    def _power(self, y: np.ndarray) -> np.ndarray:
        af = self.config.airfoil
        if self._per_car:
            return np.array([
                actuator_power(y[i, OUT["alpha_eff"]], y[i, OUT["alpha_rate"]], y[i, OUT["alpha_accel"]],
                               self._airfoil(self.area[i]), self.speed_kmh[i] / 3.6)
                for i in range(self.n)
            ])
        return actuator_power(y[:, OUT["alpha_eff"]], y[:, OUT["alpha_rate"]], y[:, OUT["alpha_accel"]],
                              af, self.task.speed_mps)

    def episode_metrics(self, idx: np.ndarray, length: int | None = None) -> list[dict[str, Any]]:
        """The paper's metrics of the finished episodes of cars ``idx`` (one dict per car).

        ``length`` is the number of recorded steps (default: the full episode).
        """
        from aero_env import metrics

        if not self.record:
            return [dict(self._condition(i)) for i in idx]
        T = self.max_steps if length is None else int(length)
        sig = {name: self.buf[k, idx, :T] for k, name in enumerate(RECORDED)}
        m = metrics.episode_metrics(
            sig, self.task.control_hz, self.config.car.static_tire_compression, self.alpha_max,
            convention=self.config.metric_convention,
        )
        out = []
        for j, i in enumerate(idx):
            d = {k: (float(v[j]) if isinstance(v, np.ndarray) else v) for k, v in m.items()}
            d.update(self._condition(i))
            out.append(d)
        return out

    def _condition(self, i: int) -> dict[str, Any]:
        cfg = self.config
        return {
            "speed_kmh": float(self.speed_kmh[i]),
            "iri": float(self.iri[i]) if not self.profile_road else None,
            "road_model": cfg.road.model,
            "airfoil_area": float(self.area[i]),
            "control_hz": float(cfg.task.control_hz),
            "metric_convention": cfg.metric_convention,
        }
