"""The batched simulation core shared by the single and the vector environment.

:class:`QuarterCarBatch` holds N cars (state arrays with a trailing batch axis: one column
per car), their passive twins and roads, for either actuator (the airfoil, or the damper of
``AeroQuarterCarDamper-v0``).  It builds each condition's model (:mod:`aero_env.models`),
packs it for the step (:mod:`aero_env.kernels`), resets the cars (stationary initial state;
profile roads: :mod:`aero_env.profiles`), and reports the episode metrics
(:mod:`aero_env.episode`).  The single environment is the case N = 1.  Per-car randomness comes
from per-car ``numpy.random.Generator`` objects at reset only; in the step it is a pure function
of a per-car key and the step counter (:func:`aero_env.rng.counter_normals`).

The step itself is one call of :mod:`aero_env.kernels` (numba, or the numpy backend) on
preallocated arrays: everything a car needs between steps lives in the columns of ``F``
(float64: state, outputs, action, command, road sigma, reward normalisers, reward terms,
streaming-metric sums) and ``I`` (int64: step counter, noise keys, model row).  The familiar
``x`` (N, 21), ``t``, ``noise_keys`` ... are views of those arrays.

Episode metrics (``metrics=``): ``"welch"`` (default) records the signals of
``kernels.layout.RECORDED`` (float64, ``buf``, 8 x T x 8 bytes per car) for the paper's Welch
indexes; ``"streaming"`` records nothing and keeps running sums (``docs/model.md``, 3).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from aero_env import dynamics as dyn
from aero_env import episode, profiles, stepper
from aero_env import kernels as kn
from aero_env import observation as obs_mod
from aero_env import reward as reward_mod
from aero_env.actuators import actuator_of
from aero_env.airfoil import lift_coefficient, lift_params, lift_residual_force_of
from aero_env.arrays import aligned_copy, aligned_zeros, factor_times, physical_memory_bytes
from aero_env.config import EnvConfig
from aero_env.dynamics import OUT
from aero_env.kernels import layout as kl
from aero_env.kernels.draws import draw_reset
from aero_env.kernels.layout import RECORDED
from aero_env.params import check_bounds
from aero_env.models import airfoil_at, condition_model, kernel_constants, sigma_for_iri
from aero_env.rng import counter_normals_rows

METRIC_MODES = ("welch", "streaming")
_P0 = len(dyn.OUTPUT_NAMES)


class QuarterCarBatch:
    """N independent cars sharing one configuration (up to per-reset randomisation).

    Parameters
    ----------
    config : EnvConfig
    num_cars : int
    backend : {"auto", "numba", "numpy"}, optional
        Step implementation (:func:`aero_env.kernels.select_backend`).
    threads : int or "auto", optional
        Threads of the numba kernel (:func:`aero_env.kernels.select_threads`; default
        ``"auto"``: serial below ``kernels.PARALLEL_MIN_CARS`` cars, above it the faster of the
        serial and the parallel kernel, measured as it runs).
    metrics : {"welch", "streaming"}
        How episode metrics are computed (module docstring).
    store_outputs : bool
        Keep the outputs and the command of the last step in ``F`` (default).  ``False``
        saves memory traffic (the vector env); :meth:`outputs` then recomputes them.
    conditions : list of dict, optional
        A fixed condition per car (keys ``speed_kmh``, ``iri``, ``airfoil_area``; missing keys
        take the configuration's value): car i then runs as a single environment built with
        that condition (per-car models).  Not with ``randomize``.
    """

    def __init__(self, config: EnvConfig, num_cars: int, backend: str | None = None, metrics: str = "welch",
                 threads: int | None = None, store_outputs: bool = True,
                 conditions: list[dict[str, float]] | None = None) -> None:
        if num_cars < 1:
            raise ValueError(f"num_cars must be >= 1, got {num_cars!r}")
        if metrics not in METRIC_MODES:
            raise ValueError(f"metrics must be one of {list(METRIC_MODES)}, got {metrics!r}")
        self.config = config
        self.actuator = actuator_of(config)
        if config.record_metrics and metrics not in self.actuator.metric_modes:
            raise ValueError(f"{self.actuator.env_id} supports metrics={list(self.actuator.metric_modes)}, "
                             f"got {metrics!r}")
        self.lowest_speed_kmh = self._lowest_speed(conditions)
        self.actuator.batch_speeds(self.lowest_speed_kmh)  # (before any model or observation layout)
        self.corners = self.actuator.corners
        self.C = len(self.corners)
        self.aux = kl.AuxRows(self.C)
        self.backend = self._choose_backend(backend)
        self.threads = kn.select_threads(threads)
        self.metrics_mode = metrics
        self.n = num_cars
        self.task = config.task
        self.profile_road = config.road.model != "shaped"
        self.max_steps = config.task.episode_steps
        self.obs_kind = config.observation.kind
        self.observation_names = self.actuator.observation_names()
        self.sensor_dim = len(self.observation_names)  # the entries the step writes
        self.preview = self._make_preview(num_cars)
        if self.preview is not None:
            self.observation_names = self.observation_names + self.preview.names
        self.obs_dim = len(self.observation_names)
        self.alpha_max = config.airfoil.stall_angle
        self.record = config.record_metrics
        self.store_outputs = bool(store_outputs)
        self.streaming = self.record and metrics == "streaming"
        self.extra_signals = self.actuator.extra_signals
        self.rest_action = self.actuator.rest_action()
        self._per_car = config.randomize.changes_model
        self._nominal = self._condition_model(config.task.speed_kmh, config.airfoil.area)
        n = num_cars
        self.speed_kmh = np.full(n, config.task.speed_kmh)
        self.area = np.full(n, config.airfoil.area)
        self.iri = np.full(n, config.road.iri)
        if conditions is not None:
            self._set_conditions(conditions)
        self.models: list[dyn.DiscreteModel] = [self._nominal] * (n if self._per_car else 1)
        self.scales = self.actuator.observation_scales()
        linear = self.actuator.linear_part(self._kernel_model(config.task.speed_kmh, config.airfoil.area))
        self.S, self.P = linear.Ad.shape[0], linear.C_out.shape[0]
        base = self.actuator.linear_part(self._nominal)
        self.n_x = base.Ad.shape[0]  # the states without the streaming extension (the reset's, ``x``)
        self.n_out = base.C_out.shape[0]  # the outputs without it (``outputs``)
        self._body_rows = tuple(getattr(base, "body_metric_rows", ()))
        self._body_metric_names = tuple(getattr(base, "output_names", ())[r] for r in self._body_rows)
        # per-car arrays: rows padded (kernels.padded_columns), the views F, I cover the n cars
        npad = kl.padded_columns(n)
        self._n_sums = kl.N_STREAM * self.C + len(self._body_rows) + len(self.extra_signals)
        n_rows = kl.n_rows_F(self.S, self.P, self.store_outputs, self.streaming,
                             len(self._body_rows) + len(self.extra_signals), self.C)
        self._Fp = aligned_zeros((n_rows, npad))
        self._Ip = aligned_zeros((4, npad), dtype=np.int64)
        self.F = self._Fp[:, :n]
        self.I = self._Ip[:, :n]
        self._ab = kl.f_aux_base(self.S, self.P, self.store_outputs)
        self._sb = self._ab + self.aux.size
        self.F[self._ab + self.aux.sigma] = [self._sigma(v) for v in self.iri]
        self.F[self._ab + self.aux.rhn: self._ab + self.aux.vn + self.C] = 1.0
        T = self.max_steps
        n_rec = self.C * len(RECORDED) + len(self._body_rows) + len(self.extra_signals)
        if self.record and not self.streaming:
            self._check_record_size(n_rec * T * npad * 8)
            self._rec = aligned_zeros((n_rec, T, npad))
        else:
            self._rec = np.zeros((1, 1, 1))
        self.slopes: np.ndarray | None = None
        self._slopes_arg = np.zeros((1, 1, 1))
        self._build_table([(config.task.speed_kmh, config.airfoil.area)])
        # the reset's rules (the chains at rest, twin copies) from the model (the same for every condition)
        self._state_rules = linear
        if self._per_car:
            self.models = [self._condition_model(self.speed_kmh[i], self.area[i]) for i in range(n)]
            self._assign_models(np.arange(n))
        self._norms_set = False
        self._set_norms(np.arange(n))
        self._norms_set = True

    def _make_preview(self, n: int):
        """The wheelbase preview's ring buffer (:mod:`aero_env.preview`), or None without one."""
        signals = self.config.observation.preview
        if not signals:
            return None
        if self.C == 1:
            raise ValueError(f"observation preview={signals!r} needs vehicle='full_car' (AeroFullCar-v0)")
        from aero_env.preview import WheelbasePreview

        return WheelbasePreview(self.observation_names, signals, self.config.full_car.wheelbase,
                                self.config.task.control_hz, self.lowest_speed_kmh, n)

    def _lowest_speed(self, conditions) -> float:
        """The slowest speed [km/h] a car of this batch may drive (randomised speeds round to 1 km/h)."""
        cfg = self.config
        speeds = [cfg.task.speed_kmh] + [float(c["speed_kmh"]) for c in conditions or () if "speed_kmh" in c]
        if cfg.randomize.speed_kmh is not None:
            speeds.append(float(np.floor(cfg.randomize.speed_kmh[0])))
        return min(speeds)

    def _check_record_size(self, nbytes: int) -> None:
        """Refuse, before allocating, Welch records that cannot fit in half the machine's memory."""
        limit = physical_memory_bytes() // 2
        if nbytes > limit:
            t = self.config.task
            raise ValueError(
                f"duration_s={t.duration_s:g} at control_hz={t.control_hz:g} ({self.max_steps} steps) for {self.n} "
                f"car(s) needs {nbytes / 2**30:.1f} GiB of Welch records, more than half this machine's memory "
                f"({limit / 2**30:.1f} GiB): use metrics='streaming' (no records) or record_metrics=False, or a "
                "shorter duration_s")

    def _set_conditions(self, conditions) -> None:
        cfg = self.config
        if len(conditions) != self.n:
            raise ValueError(f"conditions must have num_cars={self.n} entries, got {len(conditions)}")
        if cfg.randomize.active:
            raise ValueError("conditions and randomize cannot be combined")
        allowed = {"speed_kmh", "iri", "airfoil_area"}
        for i, c in enumerate(conditions):
            unknown = set(c) - allowed
            if unknown:
                raise ValueError(f"conditions[{i}] has unknown key(s) {sorted(unknown)}; known: {sorted(allowed)}")
            for key in ("speed_kmh", "airfoil_area", "iri"):
                if key in c:
                    check_bounds(f"conditions[{i}][{key!r}]", key, c[key])
            speed = float(c.get("speed_kmh", cfg.task.speed_kmh))
            area = float(c.get("airfoil_area", cfg.airfoil.area))
            iri = float(c.get("iri", cfg.road.iri))
            if "iri" in c and self.profile_road:
                raise ValueError("conditions[...]['iri'] needs road_model='shaped'")
            self.speed_kmh[i], self.area[i], self.iri[i] = speed, area, iri
        self._per_car = True

    # ------------------------------------------------------------------ views
    @property
    def x(self) -> np.ndarray:
        """States (N, n_x) (a view; the quarter car's 21)."""
        return self.F[:self.n_x].T

    @property
    def t(self) -> np.ndarray:
        """Steps taken in the current episode (N,) int64 (a view)."""
        return self.I[kl.I_T]

    @property
    def noise_keys(self) -> np.ndarray:
        return self.I[kl.I_NKEY].view(np.uint64)

    @property
    def sensor_keys(self) -> np.ndarray:
        return self.I[kl.I_SKEY].view(np.uint64)

    @property
    def prev_action(self) -> np.ndarray:
        """Clipped action of the last step (0 after reset) (a copy)."""
        return np.clip(self.F[self.action_row], -1.0, 1.0)

    def _corner_rows(self, start: int) -> np.ndarray:
        """Per-corner rows of F at ``start``: (N,) for one corner, (C, N) for more (views)."""
        if self.C == 1:
            return self.F[self._ab + start]
        return self.F[self._ab + start:self._ab + start + self.C]

    @property
    def sigma(self) -> np.ndarray:
        return self.F[self._ab + self.aux.sigma]

    @property
    def rh_norm(self) -> np.ndarray:
        return self._corner_rows(self.aux.rhn)

    @property
    def comfort_norm(self) -> np.ndarray:
        return self._corner_rows(self.aux.cn)

    @property
    def var_norm(self) -> np.ndarray:
        return self._corner_rows(self.aux.vn)

    @property
    def buf(self) -> np.ndarray:
        """Welch records (len(RECORDED), N, T) (a view of the time-major store)."""
        return self._rec[:, :, :self.n].transpose(0, 2, 1)

    @property
    def kv(self) -> np.ndarray:
        if not self._per_car:
            return np.full(self.n, self._nominal.kv)
        return np.array([m.kv for m in self.models])

    def __getstate__(self):
        d = self.__dict__.copy()
        for k in ("_step_fn", "_W", "kfn", "kargs", "F", "I"):
            d.pop(k, None)
        return d

    def __setstate__(self, d):
        self.__dict__.update(d)
        for name in ("_Fp", "_Ip", "_rec"):  # unpickled arrays lose the cache-line alignment
            setattr(self, name, aligned_copy(getattr(self, name)))
        self.F = self._Fp[:, :self.n]  # views do not survive pickling
        self.I = self._Ip[:, :self.n]
        self._select_step_fn()

    # ------------------------------------------------------------------ models
    def _choose_backend(self, backend: str | None) -> str:
        """The backend: the requested one if the actuator's scheme has it, else its first."""
        act = self.actuator
        if backend is None and act.backends != ("numba", "numpy"):
            return act.backends[0]  # (AERO_ENV_BACKEND chooses among the collapsed scheme's backends)
        chosen = kn.select_backend(backend)
        if backend in (None, "auto") and chosen not in act.backends:
            return act.backends[0]
        if chosen not in act.backends:
            raise ValueError(f"actuator={act.name!r} runs on the {' or '.join(act.backends)} backend (its "
                             f"{act.scheme} scheme); got backend={backend!r}")
        return chosen

    def _condition_model(self, speed_kmh: float, area: float, streaming: bool = False):
        return condition_model(self.config, self.actuator, speed_kmh, area, self.profile_road, streaming)

    def _kernel_model(self, speed_kmh: float, area: float):
        return self._condition_model(speed_kmh, area, self.streaming)

    def _airfoil(self, area: float):
        return airfoil_at(self.config, area)

    def _constants(self, speed_kmh: float, area: float, model) -> dict:
        speed = speed_kmh / 3.6 if self._per_car else self.config.task.speed_mps
        return kernel_constants(self.config, speed, area, model)

    def _build_table(self, keys: list[tuple[float, float]]) -> None:
        """Pack the distinct conditions ``keys`` (speed, area) for the step."""
        models = [self._kernel_model(*k) for k in keys]
        consts = [self._constants(k[0], k[1], m) for k, m in zip(keys, models, strict=True)]
        rec_mode = kl.RECORD_NONE if not self.record else (kl.RECORD_STREAMING if self.streaming else kl.RECORD_WELCH)
        self.table = stepper.build_table(
            self.config, keys, models, consts, self.scales, self.sensor_dim, profile_road=self.profile_road,
            record_mode=rec_mode, max_steps=self.max_steps, store_outputs=self.store_outputs, n_cars=self.n,
            numpy_backend=self.backend == "numpy", actuator=self.actuator,
        )
        self._select_step_fn()

    def _select_step_fn(self) -> None:
        if self.backend == "numba":
            kn.ensure_compiled()
        self._step_fn = stepper.step_function(self.backend, self.threads, self.n, self.table,
                                              getattr(self, "_step_fn", None))
        slots = stepper.scratch_slots(self.backend, self._step_fn, self.n, self.table)
        size = stepper.scratch_size(self.table)
        if getattr(self, "_W", None) is None or self._W.shape != (slots, size):
            self._W = aligned_zeros((slots, size))
        self._bind()

    def _bind(self) -> None:
        """``kfn(*kargs, obs)`` is one step (the environments call it directly)."""
        self.kfn = self._step_fn
        self.kargs = (self.table.mtab, self.table.meta, self._Fp, self._Ip, self._rec, self._slopes_arg, self._W)

    def _assign_models(self, idx) -> None:
        """Point the kernel's model row of cars ``idx`` at their (speed, area) model."""
        keys = [(float(self.speed_kmh[i]), float(self.area[i])) for i in idx]
        missing = [k for k in dict.fromkeys(keys) if k not in self.table.index]
        if missing:
            used = {(float(self.speed_kmh[i]), float(self.area[i])) for i in range(self.n)}
            keep = [k for k in self.table.keys if k in used]  # prune rows no car uses
            self._build_table(keep + missing)
            rows = np.array([self.table.index[(float(self.speed_kmh[i]), float(self.area[i]))]
                             for i in range(self.n)], dtype=np.int64)
            self.I[kl.I_MODEL] = rows
        else:
            for i, k in zip(idx, keys, strict=True):
                self.I[kl.I_MODEL, i] = self.table.index[k]

    def _sigma(self, iri: float) -> float:
        if self.profile_road:
            return 0.0
        return sigma_for_iri(float(iri), float(self.config.road.alpha_r))

    def _set_norms(self, idx: np.ndarray) -> None:
        if self.profile_road:
            return  # set from the passive pass over the profile at reset
        F, ab, aux, C = self.F, self._ab, self.aux, self.C
        td = [c * _P0 + OUT["tire_deflection"] for c in range(C)]  # each corner's tyre deflection
        for i in idx:
            m = self.models[i] if self._per_car else self._nominal
            s2 = self.sigma[i] ** 2
            F[ab + aux.rhn:ab + aux.rhn + C, i] = np.maximum(np.asarray(m.rh_norm) * s2, 1e-300)
            F[ab + aux.cn:ab + aux.cn + C, i] = np.maximum(np.asarray(m.comfort_norm) * s2, 1e-300)
            rows = self.actuator.linear_part(m).C_out[td] @ self.actuator.stationary_factor(self.speed_kmh[i],
                                                                                            self.area[i])
            F[ab + aux.vn:ab + aux.vn + C, i] = np.maximum(np.einsum("cr,cr->c", rows, rows) * s2, 1e-300)

    # ------------------------------------------------------------------ reset
    def reset_cars(self, idx: np.ndarray, rngs: list[np.random.Generator], streams=None) -> None:
        """Reset the cars ``idx``, each drawing from its own generator ``rngs[k]``.

        ``streams`` (a :class:`aero_env.kernels.draws.CarStreams` of every car's generator, which
        the vector env keeps) makes the draws of a fixed condition one compiled pass."""
        cfg = self.config
        rnd = cfg.randomize
        idx = np.asarray(idx)
        F = self.F
        P_fixed = None if (self._per_car or self.profile_road) else self.actuator.stationary_factor(
            cfg.task.speed_kmh, cfg.airfoil.area)
        sigma = self.sigma
        # per car: its road-noise and sensor-noise keys, two full-range uint64 draws, i.e. two
        # raw words of the bit generator (= rng.integers(0, 2**64 - 1, endpoint=True,
        # dtype=np.uint64) twice, 10x cheaper; tests/test_env.py pins the equality), then any
        # randomised condition, then the stationary initial state's normals.  Everything goes
        # into preallocated rows: per-car Python containers would pile up for the cyclic garbage
        # collector and cost a full collection of several ms later on.
        keys = np.empty((idx.size, 2), dtype=np.uint64)
        if P_fixed is not None and not rnd.active:
            # fixed condition, shaped road (the common case): one product for all cars
            Z = np.empty((idx.size, P_fixed.shape[1]))
            draw_reset(rngs, idx, keys, Z, streams)
            xs = factor_times(P_fixed, Z.T)
            xs *= sigma[idx]
        else:
            xs = np.zeros((self.n_x, idx.size))
            for k, i in enumerate(idx):
                rng = rngs[k]
                keys[k] = rng.bit_generator.random_raw(2)
                if rnd.speed_kmh is not None:
                    self.speed_kmh[i] = float(np.round(rng.uniform(*rnd.speed_kmh)))
                if rnd.airfoil_area is not None:
                    self.area[i] = float(np.round(rng.uniform(*rnd.airfoil_area), 3))
                if rnd.iri is not None:
                    self.iri[i] = float(rng.uniform(*rnd.iri))
                    self.sigma[i] = self._sigma(self.iri[i])
                if self._per_car:
                    self.models[i] = self._condition_model(self.speed_kmh[i], self.area[i])
                if not self.profile_road:
                    P_f = P_fixed if P_fixed is not None else self.actuator.stationary_factor(
                        self.speed_kmh[i], self.area[i])
                    xs[:, k] = factor_times(P_f, rng.standard_normal(P_f.shape[1])[:, None])[:, 0] * sigma[i]
        # exact in exact arithmetic, as the model states it: the passive airfoil at rest, the twin
        # (and its weight filters) where the car is
        rules = self._state_rules
        xs[[i for chain in rules.chain_states for i in chain]] = 0.0  # the airfoil chains
        self.noise_keys[idx] = keys[:, 0]
        self.sensor_keys[idx] = keys[:, 1]
        F[:self.S, idx] = 0.0
        F[:xs.shape[0], idx] = xs
        for twin, car in rules.twin_copies:
            F[twin, idx] = F[car, idx]
        if self._per_car:
            self._assign_models(idx)
        F[self._ab + self.aux.act:self._ab + self.aux.act + self.C, idx] = self.rest_action
        self.t[idx] = 0
        F[self._sb:self._sb + self._n_sums, idx] = 0.0
        if self.profile_road:
            self._reset_profiles(idx, rngs)
        if self._per_car or rnd.iri is not None or not self._norms_set:
            self._set_norms(idx)  # (fixed condition: the normalisers never change)
        # (the Welch records need no clearing: every step writes its sample before it is read)

    def _reset_profiles(self, idx: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """Profile roads: each car's slope rates over its episode, its start on the local height at
        static equilibrium, and the normalisers of the passive car over its own road."""
        M = self.config.task.substeps
        if self.slopes is None:
            self.slopes = np.zeros((self.n, self.max_steps, M))
            self._slopes_arg = self.slopes
            self._bind()
            self.road_z0 = np.zeros(self.n)
        for k, i in enumerate(idx):
            self.slopes[i], self.road_z0[i] = profiles.episode_slopes(self.config, self.speed_kmh[i], rngs[k],
                                                                      self.max_steps)
            self.F[list(profiles.HEIGHT_STATES), i] = self.road_z0[i]
        sub = np.asarray(idx)
        models = [self.models[i] if self._per_car else self._nominal for i in sub]
        for m in {id(m): m for m in models}.values():
            g = sub[[mi is m for mi in models]]
            norms = profiles.passive_mean_squares(m, self.x[g], self.slopes[g], self.max_steps)
            for row, v in zip((self.rh_norm, self.comfort_norm, self.var_norm), norms, strict=True):
                row[g] = np.maximum(v, 1e-300)

    # ------------------------------------------------------------------ step
    def advance(self, obs: np.ndarray) -> tuple:
        """One kernel step of every car with the actions already in ``F[A_ACT]``.

        Writes the observations into ``obs`` (N, d) float32 and returns car 0's
        ``(reward, road term, comfort term, effort term, tyre deflection, command, steps)``.
        """
        return self.kfn(*self.kargs, obs)

    @property
    def action_row(self) -> int:
        """Row of ``F`` that holds the (first corner's) actions (the kernel's input)."""
        return self._ab + self.aux.act

    @property
    def action_rows(self) -> slice:
        """Rows of ``F`` that hold every corner's actions."""
        return slice(self.action_row, self.action_row + self.C)

    @property
    def reward_row(self) -> int:
        """Row of ``F`` that holds the last step's rewards."""
        return self._ab + self.aux.rew

    def set_actions(self, action) -> None:
        """Actions (N,) for one corner, (N, C) for more."""
        if self.C == 1:
            self.F[self.action_row] = action
        else:
            self.F[self.action_rows] = np.asarray(action).reshape(self.n, self.C).T

    @property
    def reward(self) -> np.ndarray:
        """Rewards of the last step (N,) (a view)."""
        return self.F[self.reward_row]

    @property
    def command(self) -> np.ndarray:
        """Angle command of the last step [rad] (N,); (N, C) for C corners."""
        if self.C > 1:
            a = np.clip(self.F[self.action_rows], -1.0, 1.0).T
            return self.F[self._ab + self.aux.cmd:self._ab + self.aux.cmd + self.C].T if self.store_outputs \
                else a * self.alpha_max
        if self.store_outputs:
            return self.F[self._ab + self.aux.cmd]
        return self.prev_action * self.alpha_max

    def outputs(self) -> np.ndarray:
        """Outputs of the last step (N, p) (a copy): ``dynamics.OUTPUT_NAMES`` (17), the full car's
        ``full_car.plant.OUTPUT_NAMES``."""
        if self.store_outputs:
            return self.F[self.S:self.S + self.n_out].T.copy()
        return self._outputs(self.x, self.command)

    def terms(self) -> dict[str, np.ndarray]:
        """Reward terms of the last step (copies)."""
        rows = self.__dict__.get("_term_rows")
        if rows is None:  # (once: the configuration and the layout never change)
            rows = self._term_rows = self._reward_term_rows()
        F = self.F
        return {name: F[row].copy() for name, row in rows}

    def _reward_term_rows(self) -> tuple[tuple[str, int], ...]:
        """(name, row of F) of each reward term (the road term alone is the reward's row)."""
        names = self.reward_term_names()
        only_road = not self.store_outputs and names == ["road_holding"]
        aux = self.aux
        rows = {"road_holding": aux.rew if only_road else aux.troad, "comfort": aux.tcomf, "effort": aux.teff}
        return tuple((name, self._ab + rows[name]) for name in names)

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
        self.set_actions(action)
        obs = np.empty((self.n, self.sensor_dim), dtype=np.float32)
        self.advance(obs)
        obs = self.with_preview(obs)
        return {"obs": obs, "reward": self.reward.copy(), "terms": self.terms(), "truncated": self.t >= self.max_steps,
                "outputs": self.outputs(), "command": self.command.copy()}

    def with_preview(self, sensors: np.ndarray) -> np.ndarray:
        """The observations (N, obs_dim) of a step whose sensor entries (N, sensor_dim) the step
        wrote: ``sensors`` itself without a preview, else with the preview's entries appended."""
        if self.preview is None:
            return sensors
        return self.preview.extend(sensors, self.t)

    def reward_term_names(self) -> list[str]:
        """Names of the reward terms this configuration reports."""
        return reward_mod.term_names(self.config.reward)

    def _outputs(self, x, command, sub=None):
        """Outputs (numpy) of states ``x`` (N, 21) under ``command`` (the damper: under the last action)."""
        if self.actuator.scheme == "sequential":
            return self._sequential_outputs(x, sub)
        cmd = np.asarray(command).reshape(x.shape[0], self.C)
        if not self._per_car:
            m = self._nominal
            # einsum, not matmul: at large N a matmul is a multithreaded BLAS call, whose worker
            # threads then spin for ~0.1 s and take the core the kernel's second thread needs
            D = np.asarray(m.D_u).reshape(m.C_out.shape[0], self.C)
            if self.C == 1:
                return np.einsum("ns,ps->np", x, m.C_out) + cmd * D[:, 0]
            return np.einsum("ns,ps->np", x, m.C_out) + np.einsum("nc,pc->np", cmd, D)
        s = range(self.n) if sub is None else sub
        return np.stack([x[j] @ self.models[i].C_out.T + np.asarray(self.models[i].D_u).reshape(-1, self.C) @ cmd[j]
                         for j, i in enumerate(s)])

    def _sequential_outputs(self, x, sub=None) -> np.ndarray:
        s = np.arange(self.n) if sub is None else np.asarray(sub)
        rows = self.I[kl.I_MODEL, s]
        y = np.empty((s.size, len(dyn.OUTPUT_NAMES)))
        for r in np.unique(rows):
            sel = rows == r
            u = self.table.unpacked[int(r)]
            xs = np.ascontiguousarray(x[sel])
            if xs.shape[1] != u["C_T"].shape[0]:  # the 21 states of a streaming model's 29
                xs = np.concatenate([xs, np.zeros((xs.shape[0], u["C_T"].shape[0] - xs.shape[1]))], axis=1)
            ctrl = u["model"].control(self.prev_action[s][sel])
            y[sel] = kn.substep_outputs(u, xs, ctrl)[:, :y.shape[1]]
        return y

    def lift_force(self, y: np.ndarray, sub=None) -> np.ndarray:
        """Lift force [N] at the sampling instants (static map of alpha_eff)."""
        af = self.config.airfoil
        kv = self.kv if sub is None else self.kv[sub]
        return kv * lift_coefficient(y[:, OUT["alpha_eff"]], af)

    def wheel_accel(self, y: np.ndarray, sub=None) -> np.ndarray:
        """Wheel acceleration [m/s^2] including the nonlinear lift residual."""
        kv = self.kv if sub is None else self.kv[sub]
        res = lift_residual_force_of(y[:, OUT["alpha_eff"]], kv, *lift_params(self.config.airfoil))
        return obs_mod.wheel_accel_of(y[:, OUT["wheel_accel_linear"]], res, 1.0 / self.config.car.unsprung_mass)

    def observe_reset(self, idx: np.ndarray | None = None) -> np.ndarray:
        """Observation right after reset (zero command, zero previous action) of cars ``idx`` (all).

        With the wheelbase preview it also starts the cars' preview record (the reset's first
        readings; the preview entries 0): call it once after :meth:`reset_cars`."""
        sub = np.arange(self.n) if idx is None else np.asarray(idx)
        if self.C > 1:
            sensors = self._observe_reset_corners(sub)
            if self.preview is None:
                return sensors
            return self.preview.reset(sub, self.speed_kmh[sub], sensors)
        zeros = np.zeros(sub.size)
        x = self.x[sub]
        y = self._outputs(x, zeros, sub)
        noise = None
        if self.config.observation.noise_std > 0:
            noise = counter_normals_rows(self.sensor_keys[sub], self.t[sub], self.sensor_dim)
            noise = noise * self.config.observation.noise_std
        rest = np.full(sub.size, self.rest_action)
        return obs_mod.build_observation(self.obs_kind, y, x, self.wheel_accel(y, sub), rest, self.scales, noise)

    def _observe_reset_corners(self, sub: np.ndarray) -> np.ndarray:
        """:meth:`observe_reset` of a model with C corners (the numpy backend's observation)."""
        x = self.x[sub]
        y = self._outputs(x, np.zeros((sub.size, self.C)), sub)
        rest = np.full((sub.size, self.C), self.rest_action)
        rows = self.I[kl.I_MODEL, sub]
        out = np.empty((sub.size, self.sensor_dim), dtype=np.float32)
        t = self.table
        for r in np.unique(rows):
            sel = rows == r
            out[sel] = kn.observe_numpy(t.layout, t.unpacked[int(r)], t.meta, self.I, y[sel], x[sel], rest[sel],
                                        int(t.meta[kl.M_LIFT]), sub[sel])
        return out

    def episode_metrics(self, idx: np.ndarray, length: int | None = None) -> list[dict[str, Any]]:
        """The paper's metrics of the finished episodes of cars ``idx`` (one dict per car).

        ``length`` is the number of recorded steps (default: the full episode).
        """
        idx = np.asarray(idx)
        if not self.record:
            return [dict(self.condition(i)) for i in idx]
        m = self._metric_arrays(idx, length)
        out = []
        for j, i in enumerate(idx):
            d = {k: (float(v[j]) if isinstance(v, np.ndarray) else v) for k, v in m.items()}
            d.update(self.condition(i))
            out.append(d)
        return out

    def _metric_arrays(self, idx: np.ndarray, length: int | None) -> dict[str, Any]:
        T = self.max_steps if length is None else int(length)
        if self.streaming:
            sums = self.F[self._sb:self._sb + self._n_sums][:, idx]
            return episode.streaming_metrics(sums, T, self.config.metric_convention, self.extra_signals, self.corners,
                                             self._body_metric_names)
        return episode.welch_metrics(self._rec[:, :T], idx, self.config, self.extra_signals, self.corners,
                                     self._body_metric_names)

    def episode_metric_arrays(self, idx: np.ndarray, length: int | None = None) -> dict[str, np.ndarray]:
        """The numeric entries of :meth:`episode_metrics` as arrays over the cars ``idx``
        (condition included; ``iri`` is NaN on profile roads): no per-car dicts for big batches."""
        idx = np.asarray(idx)
        out: dict[str, np.ndarray] = {}
        if self.record:
            for k, v in self._metric_arrays(idx, length).items():
                if isinstance(v, np.ndarray):
                    out[k] = np.asarray(v, dtype=float)
        out.update(self.condition_arrays(idx))
        return out

    def condition_arrays(self, idx: np.ndarray) -> dict[str, np.ndarray]:
        """The numeric condition of the cars ``idx`` (``iri`` NaN on profile roads)."""
        idx = np.asarray(idx)
        return {
            "speed_kmh": self.speed_kmh[idx].astype(float),
            "iri": self.iri[idx].astype(float) if not self.profile_road else np.full(idx.size, np.nan),
            "airfoil_area": self.area[idx].astype(float),
            "control_hz": np.full(idx.size, float(self.config.task.control_hz)),
        }

    def condition(self, i: int) -> dict[str, Any]:
        """The driving condition of car ``i`` (:meth:`condition_arrays` plus the road model and
        the metric convention; ``iri`` None on profile roads)."""
        c = {k: float(v[0]) for k, v in self.condition_arrays(np.array([i])).items()}
        cfg = self.config
        return {
            "speed_kmh": c["speed_kmh"], "iri": None if self.profile_road else c["iri"],
            "road_model": cfg.road.model, "airfoil_area": c["airfoil_area"], "control_hz": c["control_hz"],
            "metric_convention": cfg.metric_convention,
        }
