"""The actuator power RMS is taken over every physics sample, not at the control instants.

Reference: the servo and lift-lag chain (``linear_model.aero_chain``) integrated exactly
(matrix exponential) from rest under the env's held commands, the power
(``airfoil.actuator_power``) sampled at K points per control step.  The env samples the sub-step
midpoints (K = substeps); the continuous-time RMS is the limit K -> infinity.
"""

import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg

import aero_env  # noqa: F401
from aero_env.airfoil import actuator_power
from aero_env.linear_model import aero_chain

STEPS = 400


def _actions(kind: str) -> np.ndarray:
    rng = np.random.default_rng(0)
    if kind == "white":  # a new command every step, as the H-infinity and LQG policies give
        a = rng.normal(0.0, 0.5, STEPS)
    else:
        a = np.cumsum(rng.normal(0.0, 0.3, STEPS)) * 0.3
    return a.clip(-1.2, 1.2).astype(np.float32)


def _env_power(backend: str, metrics: str, acts: np.ndarray):
    env = gym.make("AeroQuarterCar-v0", backend=backend, duration_s=STEPS * 0.005, metrics=metrics)
    env.reset(seed=1)
    for a in acts:
        _, _, _, _, info = env.step(np.array([a], dtype=np.float32))
    return env.unwrapped.config, info["metrics"]["power_rms_w"]


def _chain_power_rms(cfg, acts: np.ndarray, offsets: np.ndarray) -> float:
    """RMS of the power sampled at ``offsets`` (fractions of the control period) of every step."""
    speed = cfg.task.speed_kmh / 3.6
    ch = aero_chain(cfg.airfoil, cfg.servo, speed)
    T = cfg.task.control_dt

    def flow(t):
        M = scipy.linalg.expm(np.block([[ch.A * t, ch.B * t], [np.zeros((1, 5))]]))
        return M[:4, :4], M[:4, 4]

    samples = [flow(f * T) for f in offsets]
    Phi, gam = flow(T)
    x = np.zeros(4)
    p2 = []
    for a in acts.astype(float):
        u = np.clip(a, -1.0, 1.0) * cfg.airfoil.stall_angle
        for P, g in samples:
            y = ch.C @ (P @ x + g * u) + ch.D[:, 0] * u
            p2.append(actuator_power(y[0], y[2], y[3], cfg.airfoil, speed) ** 2)
        x = Phi @ x + gam * u
    return float(np.sqrt(np.mean(p2)))


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("metrics", ["welch", "streaming"])
def test_power_rms_is_the_physics_rate_rms(backend, metrics):
    acts = _actions("white")
    cfg, got = _env_power(backend, metrics, acts)
    M = cfg.task.substeps
    want = _chain_power_rms(cfg, acts, (np.arange(M) + 0.5) / M)  # the sub-step midpoints
    np.testing.assert_allclose(got, want, rtol=1e-12)


@pytest.mark.parametrize("kind", ["white", "smooth"])
def test_power_rms_close_to_continuous_time_and_not_the_control_instants(kind):
    acts = _actions(kind)
    cfg, got = _env_power("numba", "welch", acts)
    continuous = _chain_power_rms(cfg, acts, (np.arange(200) + 0.5) / 200)
    instants = _chain_power_rms(cfg, acts, np.array([1.0]))  # the old sampling: the step's end only
    # midpoint rule over the 5 physics samples of a step: measured -0.57 % (white), -0.02 % (smooth)
    assert abs(got / continuous - 1.0) < 0.01
    if kind == "white":  # the acceleration has decayed by the step's end: measured -15 %
        assert instants / continuous < 0.9


@pytest.mark.parametrize("env_id", ["AeroQuarterCar-v0", "AeroFullCar-v0"])
def test_power_rms_beyond_the_first_octant(env_id):
    """The kernels' power takes cos / sin without range reduction while every angle of a chunk lies
    in |alpha_eff| < pi/4 and redoes the chunk otherwise: a lightly damped servo driven at its
    resonance swings the angle past pi/4, and the RMS still equals the exact chain's (the full car:
    every corner driven alike, each corner's RMS; its block-sparse kernel has its own power pass)."""
    steps = 400
    acts = np.where((np.arange(steps) // 10) % 2 == 0, 1.0, -1.0).astype(np.float32)  # 10 Hz square wave
    env = gym.make(env_id, backend="numba", duration_s=steps * 0.005, metrics="streaming",
                   servo={"damping": 0.02})
    env.reset(seed=1)
    corners = env.action_space.shape[0]
    for a in acts:
        _, _, _, _, info = env.step(np.full(corners, a, dtype=np.float32))
    cfg = env.unwrapped.config
    speed = cfg.task.speed_kmh / 3.6
    ch = aero_chain(cfg.airfoil, cfg.servo, speed)
    Phi = scipy.linalg.expm(np.block([[ch.A, ch.B], [np.zeros((1, 5))]]) * cfg.task.control_dt)
    x, peak = np.zeros(4), 0.0
    for a in acts.astype(float):
        x = Phi[:4, :4] @ x + Phi[:4, 4] * a * cfg.airfoil.stall_angle
        peak = max(peak, abs(ch.C[0] @ x))
    assert peak > np.pi / 4  # the general path is exercised (measured: 6.5 rad)
    want = _chain_power_rms(cfg, acts, (np.arange(cfg.task.substeps) + 0.5) / cfg.task.substeps)
    np.testing.assert_allclose(info["metrics"]["power_rms_w"], want, rtol=1e-12)
    for corner in ("fl", "fr", "rl", "rr")[:corners if corners > 1 else 0]:
        np.testing.assert_allclose(info["metrics"][f"{corner}_power_rms_w"], want, rtol=1e-12)
