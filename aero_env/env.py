"""The Gymnasium environment ``AeroQuarterCar-v0``."""

from __future__ import annotations

import math
import collections
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from aero_env.actuators import Actuator
from aero_env.config import DEFAULT_EPISODE_STEPS, EnvConfig, config_from
from aero_env.core import QuarterCarBatch
from aero_env.dynamics import OUT


#: Observation bound: the largest finite float32.  The observation is unbounded in
#: principle (Gaussian road), but an infinite Box bound makes Gymnasium's ``check_env``
#: warn; every finite float32 observation lies within this bound.
OBS_BOUND = float(np.finfo(np.float32).max)


def check_action(action: Any, n: int) -> np.ndarray:
    """Actions as a float64 array of n entries; NaN or infinite actions raise ValueError."""
    a = np.asarray(action, dtype=np.float64).reshape(-1)
    if a.size != n:
        raise ValueError(f"action must hold {n} value(s), got shape {np.shape(action)}")
    if not np.isfinite(a).all():
        raise ValueError(f"action must be finite, got {np.asarray(action).tolist()!r} (NaN or infinite)")
    return a


class AeroQuarterCarEnv(gym.Env):
    """## Description

    A quarter car at high speed (Corno et al., eq. 1, Table I) carries an airfoil on its
    wheel axle.  The agent sets the airfoil's angle of attack; the lift pushes on the
    wheel to reduce tyre-deflection variations (road holding, J_RH) without hurting
    comfort (J_C).  The road is the paper's eq. (6) process calibrated by IRI (or an
    ISO 8608 class, or a measured profile).  A passive twin car drives on the same road.
    Physics: ``docs/model.md``.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the angle command as a fraction of the stall angle
    (15 deg).  Values outside [-1, 1] are clipped (the physical stop); NaN or infinite
    values raise ``ValueError``.  The command goes through the 10 Hz servo and the
    unsteady-lift lag, held over each control period (``control_hz``, 200 Hz by default).

    ## Observation Space

    ``Box(-F, F, (8,), float32)`` (F the largest finite float32) for
    ``observation="sensors"`` (default): tyre deflection, suspension deflection and
    velocity, chassis and wheel acceleration, airfoil angle and rate, previous action,
    each divided by a fixed scale of order one (``aero_env.observation``).
    ``observation="full_state"`` gives the 21 simulator states and the previous action
    (22 entries).  ``sensor_noise`` adds Gaussian noise.

    ``AeroFullCar-v0``: ``Box(-F, F, (35,), float32)``, the eight sensors at every corner (FL, FR,
    RL, RR) and the body's IMU (``docs/full_car.md``).  ``preview=True`` (the wheelbase preview,
    :mod:`aero_env.preview`) appends 16 entries, ``Box(-F, F, (51,), float32)``:
    ``rl_preview_<sensor>`` are the front-left corner's eight entries, ``rr_preview_<sensor>`` the
    front-right's, as they read D = round(L f / V) control steps earlier (wheelbase L, control rate f,
    speed V: within half a control step of the time the rear wheel takes to reach the road the front
    wheel read; 9 steps at 200 km/h and 200 Hz), what a car can pass from its front corners to its
    rear ones; 0 until D steps have passed since the reset.  ``preview=[names]`` passes only those
    sensors.

    ## Rewards

    ``reward="j_rh"`` (default): -y^2 / E_passive[y^2], y the tyre deflection weighted by
    the inverse road-shaping filter and band-limited to 20 Hz, so the mean reward of an
    episode estimates -J_RH (0 is perfect, about -1 is passive).  ``reward="variance"``:
    normalised plain tyre-deflection variance.  ``comfort_weight`` and ``effort_weight``
    add comfort and effort terms.  ``info["reward_terms"]`` holds each term.

    ## Starting State

    The road, the car and its twin are drawn from their stationary distribution (eq. 6
    road; profile roads start at static equilibrium on the local height).

    ## Episode End

    No termination (a linear tyre keeps the model valid through wheel lift-off, which is
    counted in the metrics).  Truncation after ``duration_s`` (10 s: 2000 steps at
    200 Hz).  At the last step ``info["metrics"]`` holds the paper's indexes (J_RH, J_C,
    improvements in %, power RMS, RMS values, saturation and lift-off fractions) and the
    condition.

    ## Arguments

    ``gym.make("AeroQuarterCar-v0", speed_kmh=200, iri=3.5, airfoil_area=0.1,
    control_hz=200, physics_hz=1000, duration_s=10, road_model="shaped", iso_class="C",
    profile=None, alpha_r=0.15, observation="sensors", sensor_noise=0, reward="j_rh",
    comfort_weight=0, effort_weight=0, randomize=None, metric_convention="H2",
    record_metrics=True, car=None, airfoil=None, servo=None, render_mode=None)``;
    ``AeroFullCar-v0`` also takes ``full_car=None, two_track=None, preview=False``;
    see :func:`aero_env.config.make_config`.  When ``control_hz`` or ``duration_s``
    change the episode length, pass ``max_episode_steps`` to ``gym.make`` too (the
    registered 2000 is the default 10 s at 200 Hz); the environment also truncates by
    itself at ``duration_s``.  By default ``duration_s`` is 2000 control steps at any
    ``control_hz``, so the two agree; the environment warns when they cannot.

    Two keywords do not change the simulation: ``metrics="welch"`` (default: record the
    episode and compute the paper's Welch indexes at its end) or ``"streaming"`` (no
    recording; J_RH / J_C from running mean squares of the weighted signals of the car and
    its twin, see ``docs/model.md``; the native vector env's default), and
    ``backend="auto" | "numba" | "numpy"`` (the step implementation, :mod:`aero_env.kernels`).
    ``gym.make_vec(..., vectorization_mode="vector_entry_point")`` gives the native vector env
    (:class:`aero_env.vector_env.AeroQuarterCarVectorEnv`): car i equals this env seeded with
    ``seed + i`` and the same ``metrics``.

    ## Version History

    * v0: initial version.  Later within v0 (dynamics, observations and rewards unchanged): the
      native vector env's ``info["metrics"]`` default to the streaming estimate
      (``metrics="welch"`` gives the single env's); initial states are drawn with a fixed-order
      product (round-off level differences from earlier commits).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(self, render_mode: str | None = None, config: EnvConfig | None = None, backend: str | None = None,
                 metrics: str = "welch", **kwargs: Any) -> None:
        config = config_from(config, kwargs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        # one frame per control step: a recorded video plays in real time at the control rate
        self.metadata = {**type(self).metadata, "render_fps": int(round(config.task.control_hz))}
        self.core = QuarterCarBatch(config, 1, backend=backend, metrics=metrics)
        self._corners = self.core.C
        if self._corners > 1:  # (the renderer draws the quarter car)
            self.metadata["render_modes"] = []
            if render_mode is not None:
                raise ValueError(f"{self.core.actuator.env_id} does not render yet; got render_mode={render_mode!r}")
        if self.core.max_steps > DEFAULT_EPISODE_STEPS:
            gym.logger.warn(
                f"this episode is {self.core.max_steps} steps (duration_s={config.task.duration_s:g} at "
                f"control_hz={config.task.control_hz:g}); gym.make's TimeLimit is the registered "
                f"{DEFAULT_EPISODE_STEPS}: pass max_episode_steps={self.core.max_steps} to gym.make so that "
                "the episode ends by the environment and info['metrics'] is reported"
            )
        self.observation_names = self.core.observation_names
        d = len(self.observation_names)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (d,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (self._corners,), np.float32)
        self._action_shape = self.action_space.shape
        self._renderer = None
        self._last_command = 0.0
        # hot-path constants
        self._bind_views()
        self._obs_dim = self.core.sensor_dim  # (the step's entries; the wheelbase preview appends its own)
        self._preview = self.core.preview is not None
        self._max_steps = self.core.max_steps
        self._needs_reset = True  # (before the first reset and after truncation)
        r = config.reward
        self._term_flags = (r.comfort_weight > 0, r.effort_weight > 0)
        act = self.core.actuator  # (per-step info only from an actuator that defines it: none on the hot path)
        self._step_info = act.step_info if type(act).step_info is not Actuator.step_info else None

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._bind_views()  # views do not survive pickling

    def _bind_views(self) -> None:
        """Views of the core's rows the step reads and writes: the action(s); with several corners every
        corner's tyre deflection and command of the last step (what ``info`` reports; the kernel stores
        them, ``store_outputs``)."""
        core = self.core
        self._act_row = core.F[core.action_row]
        if self._corners > 1:
            td = [core.S + c * len(OUT) + OUT["tire_deflection"] for c in range(self._corners)]
            step = td[1] - td[0]
            self._acts = core.F[core.action_rows, 0]
            self._td_view = core.F[td[0]:td[-1] + 1:step, 0]
            cmd = core._ab + core.aux.cmd
            self._cmd_view = core.F[cmd:cmd + self._corners, 0]

    @property
    def condition(self) -> dict[str, Any]:
        return self.core.condition(0)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._needs_reset = False
        self.core.reset_cars(np.array([0]), [self.np_random])
        obs = self.core.observe_reset()[0]
        self._last_command = 0.0
        if self.render_mode == "human":
            self.render()
        return obs, {"condition": self.condition}

    def step(self, action):
        if self._needs_reset:
            raise ResetNeeded("AeroQuarterCarEnv: call reset() before step() (first, and after an episode ends)")
        if self._corners > 1:  # fast path: a finite float array of the action space's shape (gym.make, SB3)
            if type(action) is np.ndarray and action.shape == self._action_shape and \
                    math.isfinite(sum(action.tolist())):  # (a NaN or an infinity makes the sum non-finite)
                self._acts[:] = action
                a = action
            else:
                a = check_action(action, self._corners)
                self._acts[:] = a
        # fast path: a one-element array (what gym.make's wrappers and SB3 pass)
        elif type(action) is np.ndarray and action.size == 1:
            a = action.item()
            if not math.isfinite(a):
                check_action(action, 1)  # raises with the standard message
            self._act_row[0] = a
        else:
            a = float(check_action(action, 1)[0])
            self._act_row[0] = a
        obs = np.empty((1, self._obs_dim), dtype=np.float32)
        core = self.core
        reward, road, comfort, effort, tdef, command, steps = core.kfn(*core.kargs, obs)
        if self._preview:
            obs = core.with_preview(obs)
        if self._corners > 1:  # (the kernel reports the first corner's; info gives every corner's)
            tdef, command = self._td_view.copy(), self._cmd_view.copy()
        self._last_command = command
        terms = {"road_holding": road}
        if self._term_flags[0]:
            terms["comfort"] = comfort
        if self._term_flags[1]:
            terms["effort"] = effort
        info: dict[str, Any] = {"reward_terms": terms, "tire_deflection_m": tdef, "alpha_command_rad": command}
        if self._step_info is not None:
            info.update(self._step_info(a))
        truncated = steps >= self._max_steps
        self._needs_reset = truncated
        if truncated:
            info["metrics"] = self.core.episode_metrics(np.array([0]), steps)[0]
        if self.render_mode == "human":
            self.render()
        return obs[0], reward, False, truncated, info

    # ------------------------------------------------------------------ rendering
    def _frame(self) -> dict[str, Any]:
        core = self.core
        x = core.x[0]
        y = core.outputs()[0] if core.t[0] > 0 else core._outputs(core.x, np.zeros(1))[0]
        lift = float(core.lift_force(y[None, :])[0])
        # the road drawn: the heights met so far (one per rendered step) behind the wheel,
        # held at the current height ahead (the eq. 6 road is generated as it is driven)
        t = int(core.t[0])
        hist = self._road_hist
        if hist and hist[-1][0] >= t:
            hist.clear() if hist[-1][0] > t else hist.pop()
        hist.append((t, float(x[4])))
        dx = 0.02
        offsets = self._renderer.road_sample_offsets(dx)
        step_m = float(core.speed_kmh[0]) / 3.6 / core.task.control_hz
        past_d = np.array([(k - t) * step_m for k, _ in hist])
        past_z = np.array([z for _, z in hist])
        road = np.interp(offsets, past_d, past_z, left=past_z[0], right=past_z[-1])
        return {
            "road_ahead_z": road, "road_dx": dx,
            "body_z": float(x[0]), "wheel_z": float(x[2]), "road_z": float(x[4]),
            "alpha": float(y[OUT["alpha"]]), "alpha_command": self._last_command, "lift_n": lift,
            "time_s": float(core.t[0]) / core.task.control_hz, "speed_kmh": float(core.speed_kmh[0]),
            "tire_deflection": float(y[OUT["tire_deflection"]]),
        }

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array' or 'human' to gym.make")
            return None
        if self._renderer is None:
            from aero_env.render import QuarterCarRenderer

            self._renderer = QuarterCarRenderer(self.render_mode, fps=self.metadata["render_fps"])
            self._road_hist: collections.deque = collections.deque(maxlen=64)
        return self._renderer.render(self._frame())

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
