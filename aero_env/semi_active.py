"""``AeroQuarterCarDamper-v0``: the same quarter car with a semi-active damper instead of the airfoil.

The references of Fig. 4 of Corno et al. (passive-damper sweep, sky-hook, ground-hook) act
on the suspension damper.  This variant keeps the physics core of ``AeroQuarterCar-v0``: the
augmented plant of :func:`aero_env.dynamics.continuous_plant` (car, eq. 6 road, airfoil chain
held at zero, the reward's road-holding and comfort weight filters, the passive twin with
Table I's c0 = 2500 N s/m), the road calibration, the observation builders, the reward and
the episode metrics.  Only the actuator differs.

Action
    ``Box(-1, 1, (1,))``: the damper coefficient
    ``c = c_min + (a + 1) / 2 (c_max - c_min)`` [N s/m] with ``DamperParams`` bounds
    (default ``c_min = 500``, ``c_max = 6000``, around Table I's 2500; a = -1/7 ~ 2500 gives the
    passive car), clipped to [-1, 1], zero-order held over the control period.

Physics
    The damper force depends on the state, so it cannot be held over a whole control period
    like the airfoil command.  Write it as the passive damper (inside the linear plant,
    integrated exactly) plus the extra force ``dF = -(c - c0) (z_dot - z_t_dot)`` on the
    chassis (and ``+dF`` on the wheel).  dF is held over each physics sub-step
    (``physics_hz``, default 1 kHz: 5 sub-steps at the default 200 Hz control rate) at its
    implicit-midpoint value: dF = -(c - c0) v_mid with v_mid the suspension velocity at the
    sub-step midpoint, which itself depends linearly on dF, so dF has a closed form (second
    order in the sub-step, unconditionally stable in the damper term; the noise is left out of
    the midpoint prediction).  The linear part, dF's response and the road noise are discretised
    exactly per sub-step (matrix exponential, Van Loan).  With c constant this reproduces the
    linear car with that damper (``tests/test_baselines.py``).  The airfoil stays at 0; the
    metrics compare with the passive twin (c0) on the same road.

Observation
    As ``AeroQuarterCar-v0``: ``"sensors"`` (``chassis_accel`` and ``wheel_accel`` include the
    damper force; ``alpha``, ``alpha_rate`` are 0; ``previous_action`` is the damper action) or
    ``"full_state"``.

Reward and metrics
    As ``AeroQuarterCar-v0`` (``info["metrics"]`` at truncation); ``power_rms_w`` is 0 (no
    airfoil); ``damper_power_mean_w`` is the mean power dissipated by the damper and
    ``damper_coefficient_mean`` the mean c.

Only the eq. (6) road (``road_model="shaped"``) and a fixed condition (no ``randomize``) are
supported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import scipy.linalg
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from aero_env import dynamics as dyn
from aero_env import rng
from aero_env import observation as obs_mod
from aero_env import reward as reward_mod
from aero_env.config import EnvConfig, config_from, make_config
from aero_env.dynamics import OUT
from aero_env.env import check_action
from aero_env.observation import observation_names

DAMPER_ENV_ID = "AeroQuarterCarDamper-v0"
_KEY_MAX = np.iinfo(np.uint64).max


@dataclass(frozen=True)
class DamperParams:
    """Semi-active damper bounds.

    Attributes
    ----------
    c_min, c_max : float
        Range of the damper coefficient [N s/m] (500-6000 around Table I's 2500).
    """

    c_min: float = 500.0  # N s/m
    c_max: float = 6000.0  # N s/m

    def __post_init__(self) -> None:
        if not (0.0 <= self.c_min < self.c_max and math.isfinite(self.c_max)):
            raise ValueError(f"DamperParams needs 0 <= c_min < c_max, got c_min={self.c_min!r}, c_max={self.c_max!r}")

    def coefficient(self, action: np.ndarray) -> np.ndarray:
        """c [N s/m] of a normalised action (clipped to [-1, 1])."""
        a = np.clip(action, -1.0, 1.0)
        return self.c_min + 0.5 * (a + 1.0) * (self.c_max - self.c_min)

    def action(self, c: np.ndarray) -> np.ndarray:
        """Normalised action of a damper coefficient c [N s/m]."""
        return 2.0 * (np.asarray(c, dtype=float) - self.c_min) / (self.c_max - self.c_min) - 1.0


@dataclass(frozen=True)
class DamperEnvConfig:
    """An :class:`aero_env.config.EnvConfig` plus the damper bounds (attributes delegate to ``base``)."""

    base: EnvConfig
    damper: DamperParams = field(default_factory=DamperParams)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.base, name)


def make_damper_config(damper: Any = None, **kwargs: Any) -> DamperEnvConfig:
    """Validate keyword arguments: those of :func:`aero_env.config.make_config`, plus ``damper``
    (a :class:`DamperParams` or a dict with ``c_min``, ``c_max``)."""
    if kwargs.get("road_model", "shaped") != "shaped":
        raise ValueError(f"{DAMPER_ENV_ID} supports road_model='shaped' only, got {kwargs['road_model']!r}")
    if kwargs.get("randomize"):
        raise ValueError(f"{DAMPER_ENV_ID} does not support randomize (fixed condition only)")
    base = make_config(**kwargs)
    if damper is None:
        dp = DamperParams()
    elif isinstance(damper, DamperParams):
        dp = damper
    elif isinstance(damper, dict):
        unknown = sorted(set(damper) - {"c_min", "c_max"})
        if unknown:
            raise TypeError(f"damper has unknown field(s) {unknown}; known: ['c_max', 'c_min']")
        dp = DamperParams(**{k: float(v) for k, v in damper.items()})
    else:
        raise TypeError(f"damper must be a DamperParams or a dict, got {type(damper).__name__}")
    return DamperEnvConfig(base=base, damper=dp)


class DamperBatch:
    """N damper-actuated cars (and their passive twins) on one configuration."""

    def __init__(self, config: DamperEnvConfig, num_cars: int) -> None:
        from aero_env.core import sigma_for_iri

        if num_cars < 1:
            raise ValueError(f"num_cars must be >= 1, got {num_cars!r}")
        self.config = config
        base = config.base
        self.n = num_cars
        self.task = base.task
        self.max_steps = base.task.episode_steps
        self.M = base.task.substeps
        self.obs_kind = base.observation.kind
        self.obs_dim = obs_mod.observation_dim(self.obs_kind)
        car, af, sv = base.car, base.airfoil, base.servo
        V = base.task.speed_mps
        a_t = base.road.alpha_r * V
        cp = dyn.continuous_plant(car, af, sv, V, a_t, a_t, base.reward.band_hz)
        A = cp["A"]
        self.c0 = car.damping
        # extra damper force dF: on the chassis +dF/M, on the wheel -dF/m
        b_f = np.zeros(dyn.N_STATES)
        b_f[1] = 1.0 / car.sprung_mass
        b_f[3] = -1.0 / car.unsprung_mass
        self.b_f = b_f
        h = base.task.control_dt / self.M
        Phi, Gam = dyn.zoh(A, b_f[:, None], h)
        Phi_half, Gam_half = dyn.zoh(A, b_f[:, None], 0.5 * h)
        self.Phi_T, self.Gam = Phi.T, Gam[:, 0]
        # suspension velocity at the sub-step midpoint: v_mid = x . v_mid + dF g_mid
        self.v_mid = (Phi_half.T[:, 1] - Phi_half.T[:, 3])
        self.g_mid = float(Gam_half[1, 0] - Gam_half[3, 0])
        Qh = dyn.van_loan_covariance(A, cp["b_noise"], 2.0 * a_t, h)
        self.L_T = dyn.covariance_factor(Qh).T
        self.rank = self.L_T.shape[0]
        self.C_T = cp["C_out"].T
        self.sigma = sigma_for_iri(float(base.road.iri), float(base.road.alpha_r))
        P = scipy.linalg.solve_continuous_lyapunov(A, -2.0 * a_t * np.outer(cp["b_noise"], cp["b_noise"]))
        C = cp["C_out"]
        s2 = self.sigma**2
        self.rh_norm = np.full(self.n, max(float(C[OUT["road_holding_signal"]] @ P @ C[OUT["road_holding_signal"]]) * s2, 1e-300))
        self.comfort_norm = np.full(self.n, max(float(C[OUT["comfort_signal"]] @ P @ C[OUT["comfort_signal"]]) * s2, 1e-300))
        self.var_norm = np.full(self.n, max(float(C[OUT["tire_deflection"]] @ P @ C[OUT["tire_deflection"]]) * s2, 1e-300))
        self.P_f = dyn.covariance_factor(P, rel_tol=1e-12)
        self.scales = obs_mod.observation_scales(self.obs_kind)
        self.x = np.zeros((self.n, dyn.N_STATES))
        self.prev_action = np.zeros(self.n)
        self.t = np.zeros(self.n, dtype=np.int64)
        self.noise_keys = np.zeros(self.n, dtype=np.uint64)
        self.sensor_keys = np.zeros(self.n, dtype=np.uint64)
        self.record = base.record_metrics
        self._names = ("tire_deflection", "passive_tire_deflection", "chassis_accel", "passive_chassis_accel",
                       "road_height", "alpha", "alpha_command", "power", "damper_power", "damper_c")
        if self.record:
            self.buf = np.zeros((len(self._names), self.n, self.max_steps))
        self._zeros = np.zeros(self.n)

    # ------------------------------------------------------------------ reset
    def reset_cars(self, idx: np.ndarray, rngs: list[np.random.Generator]) -> None:
        for k, i in enumerate(idx):
            rng = rngs[k]
            self.noise_keys[i] = rng.integers(0, _KEY_MAX, dtype=np.uint64, endpoint=True)
            self.sensor_keys[i] = rng.integers(0, _KEY_MAX, dtype=np.uint64, endpoint=True)
            self.x[i] = self.P_f @ rng.standard_normal(self.P_f.shape[1]) * self.sigma
        self.prev_action[idx] = self.config.damper.action(self.c0)
        self.t[idx] = 0
        if self.record:
            self.buf[:, idx, :] = 0.0

    # ------------------------------------------------------------------ step
    def _same_t(self) -> bool:
        return bool(self.t.size == 1 or (self.t[0] == self.t).all())

    def _normals(self, keys: np.ndarray, counter_of: np.ndarray, r: int) -> np.ndarray:
        if self._same_t():
            return rng.counter_normals(keys, int(counter_of[0]), r)
        out = np.empty((self.n, r))
        for tv in np.unique(counter_of):
            sel = counter_of == tv
            out[sel] = rng.counter_normals(keys[sel], int(tv), r)
        return out

    def _road_noise(self) -> np.ndarray:
        """Road normals of the step's M sub-steps (N, M, rank): sub-step j of car i uses the
        counter ``t_i M + j`` (one call for the whole step; the same numbers as one call per
        sub-step)."""
        M, r = self.M, self.rank
        if self._same_t():
            return rng.counter_normals_block(self.noise_keys, int(self.t[0]) * M, r, M)
        out = np.empty((self.n, M, r))
        for tv in np.unique(self.t):
            sel = self.t == tv
            out[sel] = rng.counter_normals_block(self.noise_keys[sel], int(tv) * M, r, M)
        return out

    def step(self, action: np.ndarray) -> dict[str, Any]:
        a = np.clip(action, -1.0, 1.0)
        c = self.config.damper.coefficient(a)
        dc = c - self.c0
        neg_dc = -dc
        den = 1.0 + dc * self.g_mid
        x = self.x
        diss = np.zeros(self.n)
        noise = self._road_noise()
        noise *= self.sigma
        Phi_T, Gam, L_T, v_mid, g_mid = self.Phi_T, self.Gam, self.L_T, self.v_mid, self.g_mid
        for j in range(self.M):
            # implicit midpoint: dF = -dc v_mid(dF), solved in closed form
            vm = x @ v_mid
            dF = neg_dc * vm / den
            v = vm + dF * g_mid
            diss += c * v * v
            x = x @ Phi_T + dF[:, None] * Gam + noise[:, j] @ L_T
        self.x = x
        y = self._outputs(x, dc)
        terms = reward_mod.reward_terms(y, a, self.rh_norm, self.comfort_norm, self.var_norm, self.config.base.reward)
        reward = reward_mod.total_reward(terms, self.config.base.reward)
        obs = self._observe(y, x, dc, a)
        if self.record:
            vals = [diss / self.M if name == "damper_power" else c if name == "damper_c"
                    else self._zeros if name in ("alpha_command", "power") else y[:, OUT[name]]
                    for name in self._names]
            if self._same_t():
                self.buf[:, :, min(int(self.t[0]), self.max_steps - 1)] = vals
            else:
                rows = np.arange(self.n)
                t = np.minimum(self.t, self.max_steps - 1)
                for k, val in enumerate(vals):
                    self.buf[k, rows, t] = val
        self.t += 1
        self.prev_action = a
        truncated = self.t >= self.max_steps
        return {"obs": obs, "reward": reward, "terms": terms, "truncated": truncated, "outputs": y, "damper_c": c}

    def _outputs(self, x: np.ndarray, dc: np.ndarray) -> np.ndarray:
        y = x @ self.C_T
        dF = -dc * (x[:, 1] - x[:, 3])
        y[:, OUT["chassis_accel"]] += dF / self.config.base.car.sprung_mass
        y[:, OUT["wheel_accel_linear"]] -= dF / self.config.base.car.unsprung_mass
        return y

    def _observe(self, y, x, dc, a) -> np.ndarray:
        noise = None
        if self.config.base.observation.noise_std > 0:
            noise = self._normals(self.sensor_keys, self.t, self.obs_dim) * self.config.base.observation.noise_std
        return obs_mod.build_observation(self.obs_kind, y, x, y[:, OUT["wheel_accel_linear"]], a, self.scales, noise)

    def observe_reset(self) -> np.ndarray:
        dc = self.config.damper.coefficient(self.prev_action) - self.c0
        y = self._outputs(self.x, dc)
        return self._observe(y, self.x, dc, self.prev_action)

    def reward_term_names(self) -> list[str]:
        r = self.config.base.reward
        return ["road_holding"] + (["comfort"] if r.comfort_weight > 0 else []) + (["effort"] if r.effort_weight > 0 else [])

    def episode_metrics(self, idx: np.ndarray, length: int | None = None) -> list[dict[str, Any]]:
        from aero_env import metrics

        base = self.config.base
        cond = {"speed_kmh": base.task.speed_kmh, "iri": base.road.iri, "road_model": base.road.model,
                "airfoil_area": base.airfoil.area, "control_hz": base.task.control_hz,
                "metric_convention": base.metric_convention}
        if not self.record:
            return [dict(cond) for _ in idx]
        T = self.max_steps if length is None else int(length)
        sig = {name: self.buf[k, idx, :T] for k, name in enumerate(self._names)}
        m = metrics.episode_metrics(sig, base.task.control_hz, base.car.static_tire_compression,
                                    base.airfoil.stall_angle, convention=base.metric_convention)
        m["alpha_saturation_fraction"] = np.zeros(len(idx))
        m["damper_power_mean_w"] = sig["damper_power"].mean(axis=-1)
        m["damper_coefficient_mean"] = sig["damper_c"].mean(axis=-1)
        out = []
        for j, _ in enumerate(idx):
            d = {k: (float(v[j]) if isinstance(v, np.ndarray) else v) for k, v in m.items()}
            d.update(cond)
            out.append(d)
        return out


class AeroQuarterCarDamperVectorEnv(VectorEnv):
    """``num_envs`` damper-actuated cars stepped together (same conventions as
    :class:`aero_env.vector_env.AeroQuarterCarVectorEnv`: car i of ``reset(seed=s)`` is
    seeded with s + i, ``AutoresetMode.NEXT_STEP``, ``info["metrics"]`` at truncation)."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None, render_mode: str | None = None,
                 config: DamperEnvConfig | None = None, **kwargs: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"the vector env does not render; got render_mode={render_mode!r}")
        config = config_from(config, kwargs, make_damper_config)
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.config = config
        self.num_envs = int(num_envs)
        self.render_mode = None
        self.core = DamperBatch(config, self.num_envs)
        self.limit = self.core.max_steps if max_episode_steps is None else min(int(max_episode_steps), self.core.max_steps)
        self.observation_names = observation_names(config.base.observation.kind)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (len(self.observation_names),), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator] | None = None
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        from aero_env.vector_env import car_generators

        super().reset(seed=None)
        n = self.num_envs
        self._rngs = car_generators(self._rngs, seed, n)
        self.core.reset_cars(np.arange(n), self._rngs)
        self._needs_reset[:] = False
        return self.core.observe_reset(), {}

    def step(self, actions):
        a = check_action(actions, self.num_envs)
        core = self.core
        resetting = self._needs_reset.copy()
        if resetting.all():
            core.reset_cars(np.arange(self.num_envs), self._rngs)
            self._needs_reset[:] = False
            zeros = np.zeros(self.num_envs)
            terms = {k: zeros.copy() for k in core.reward_term_names()}
            return (core.observe_reset(), zeros, np.zeros(self.num_envs, dtype=bool),
                    np.zeros(self.num_envs, dtype=bool), {"reward_terms": terms})
        out = core.step(a)
        obs, reward = out["obs"], out["reward"]
        steps = core.t.copy()
        truncated = steps >= self.limit
        terms = dict(out["terms"])
        if resetting.any():
            idx = np.flatnonzero(resetting)
            core.reset_cars(idx, [self._rngs[i] for i in idx])
            obs = obs.copy()
            obs[idx] = core.observe_reset()[idx]
            reward = reward.copy()
            reward[idx] = 0.0
            for k in terms:
                terms[k] = terms[k].copy()
                terms[k][idx] = 0.0
            truncated = truncated & ~resetting
        infos: dict[str, Any] = {"reward_terms": terms}
        done = np.flatnonzero(truncated)
        if done.size:
            recs = [core.episode_metrics(np.array([i]), int(steps[i]))[0] for i in done] \
                if not (steps[done] == steps[done[0]]).all() else core.episode_metrics(done, int(steps[done[0]]))
            keys = [k for k, v in recs[0].items() if isinstance(v, (int, float)) and v is not None]
            metrics: dict[str, np.ndarray] = {}
            for k in keys:
                arr = np.zeros(self.num_envs)
                arr[done] = [r[k] if r[k] is not None else np.nan for r in recs]
                metrics[k] = arr
            mask = np.zeros(self.num_envs, dtype=bool)
            mask[done] = True
            infos["metrics"] = metrics
            infos["_metrics"] = mask
        self._needs_reset = truncated.copy()
        return obs, reward, np.zeros(self.num_envs, dtype=bool), truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        pass


class AeroQuarterCarDamperEnv(gym.Env):
    """Single-car ``AeroQuarterCarDamper-v0`` (see the module docstring).

    ``gym.make("AeroQuarterCarDamper-v0", damper={"c_min": 500, "c_max": 6000}, **kwargs)``
    with the keyword arguments of ``AeroQuarterCar-v0`` (shaped road, no randomisation).
    """

    metadata = {"render_modes": []}

    def __init__(self, render_mode: str | None = None, config: DamperEnvConfig | None = None, **kwargs: Any) -> None:
        if render_mode is not None:
            raise ValueError(f"{DAMPER_ENV_ID} does not render; got render_mode={render_mode!r}")
        config = config_from(config, kwargs, make_damper_config)
        self.config = config
        self.core = DamperBatch(config, 1)
        self.observation_names = observation_names(config.base.observation.kind)
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(self.observation_names),), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.core.reset_cars(np.array([0]), [self.np_random])
        return self.core.observe_reset()[0], {}

    def step(self, action):
        a = check_action(action, 1)
        out = self.core.step(a)
        steps = int(self.core.t[0])
        limit = self.spec.max_episode_steps if self.spec is not None else None
        truncated = bool(out["truncated"][0]) or (limit is not None and steps >= limit)
        info: dict[str, Any] = {"reward_terms": {k: float(v[0]) for k, v in out["terms"].items()},
                                "damper_coefficient": float(out["damper_c"][0])}
        if truncated:
            info["metrics"] = self.core.episode_metrics(np.array([0]), steps)[0]
        return out["obs"][0], float(out["reward"][0]), False, truncated, info
