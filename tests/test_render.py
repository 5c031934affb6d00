"""Tests of the pygame renderer (headless, rgb_array only)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("pygame")

from aero_env.render import FRAME_KEYS, QuarterCarRenderer  # noqa: E402

W, H = 600, 400


def make_frame(**overrides) -> dict:
    renderer = QuarterCarRenderer(None)
    dx = 0.02
    offsets = renderer.road_sample_offsets(dx)
    frame = {
        "body_z": 0.002,
        "wheel_z": 0.001,
        "road_z": 0.0,
        "road_ahead_z": 0.003 * np.sin(2.0 * np.pi * offsets / 0.8),
        "road_dx": dx,
        "alpha": math.radians(5.0),
        "alpha_command": math.radians(6.0),
        "lift_n": 80.0,
        "time_s": 0.5,
        "speed_kmh": 200.0,
        "tire_deflection": -0.001,
    }
    frame.update(overrides)
    return frame


@pytest.fixture
def renderer():
    r = QuarterCarRenderer("rgb_array", width=W, height=H)
    yield r
    r.close()


def test_frame_keys_cover_the_documented_frame():
    assert set(make_frame()) == set(FRAME_KEYS)


def test_rgb_array_shape_and_dtype(renderer):
    img = renderer.render(make_frame())
    assert isinstance(img, np.ndarray)
    assert img.shape == (H, W, 3)
    assert img.dtype == np.uint8


def test_custom_size():
    r = QuarterCarRenderer("rgb_array", width=320, height=240)
    try:
        assert r.render(make_frame()).shape == (240, 320, 3)
    finally:
        r.close()


def test_frame_is_not_blank(renderer):
    img = renderer.render(make_frame())
    colours = np.unique(img.reshape(-1, 3), axis=0)
    assert len(colours) >= 8
    # no single colour fills (almost) the whole frame
    _, counts = np.unique(img.reshape(-1, 3), axis=0, return_counts=True)
    assert counts.max() < 0.8 * W * H


def test_alpha_changes_the_frame(renderer):
    a = renderer.render(make_frame(alpha=math.radians(-10.0)))
    b = renderer.render(make_frame(alpha=math.radians(10.0)))
    diff = np.any(a != b, axis=2)
    assert diff.sum() > 200  # the airfoil outline moved, not just the text


def test_alpha_difference_is_at_the_airfoil(renderer):
    # The text overlay (which shows alpha) is in the top rows; the airfoil is drawn
    # right of the wheel in the lower two thirds of the frame.
    a = renderer.render(make_frame(alpha=math.radians(-10.0)))
    b = renderer.render(make_frame(alpha=math.radians(10.0)))
    lower = slice(H // 3, H)
    right_of_wheel = slice(W // 3, W)
    assert np.any(a[lower, right_of_wheel] != b[lower, right_of_wheel])


def test_body_z_changes_the_frame(renderer):
    a = renderer.render(make_frame(body_z=-0.005))
    b = renderer.render(make_frame(body_z=0.005))
    assert np.any(a != b, axis=2).sum() > 200


def test_same_frame_is_deterministic(renderer):
    frame = make_frame()
    assert np.array_equal(renderer.render(frame), renderer.render(frame))


def test_minimal_and_extreme_frames(renderer):
    # only the required keys
    img = renderer.render({"body_z": 0.0, "wheel_z": 0.0, "road_z": 0.0, "alpha": 0.0})
    assert img.shape == (H, W, 3)
    # huge displacements, lift and a non-finite value are clipped, not crashing
    img = renderer.render(
        make_frame(body_z=1.0, wheel_z=-1.0, lift_n=-1e6, alpha=float("nan"))
    )
    assert img.shape == (H, W, 3)


def test_missing_key_raises(renderer):
    frame = make_frame()
    del frame["body_z"]
    with pytest.raises(KeyError, match="body_z"):
        renderer.render(frame)


def test_none_render_mode_returns_none():
    r = QuarterCarRenderer(None)
    with pytest.warns(UserWarning):
        assert r.render(make_frame()) is None
    r.close()


def test_invalid_render_mode():
    with pytest.raises(ValueError):
        QuarterCarRenderer("ansi")


def test_close_is_idempotent(renderer):
    renderer.render(make_frame())
    renderer.close()
    renderer.close()
    # and it can render again after close
    assert renderer.render(make_frame()).shape == (H, W, 3)


def test_road_sample_offsets():
    r = QuarterCarRenderer("rgb_array")
    off = r.road_sample_offsets(0.02)
    assert off[0] == pytest.approx(-r.view_length_m / 3.0)
    assert off[-1] == pytest.approx(2.0 * r.view_length_m / 3.0, abs=0.02)
    assert np.allclose(np.diff(off), 0.02)


def test_missing_pygame_raises_dependency_not_installed(monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)  # makes `import pygame` fail
    r = QuarterCarRenderer("rgb_array")
    with pytest.raises(gym.error.DependencyNotInstalled, match=r"aero-env\[render\]"):
        r.render(make_frame())


def test_import_does_not_import_pygame():
    code = "import sys, aero_env.render; assert 'pygame' not in sys.modules"
    root = Path(__file__).resolve().parents[1]
    subprocess.run([sys.executable, "-c", code], check=True, cwd=root)


class _TinyRenderEnv(gym.Env):
    """Test-local env whose render() forwards a synthetic frame to the renderer."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, render_mode: str | None = None):
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.renderer = QuarterCarRenderer(render_mode, width=160, height=120)
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action):
        self.t += 1
        return np.zeros(1, dtype=np.float32), 0.0, False, False, {}

    def render(self):
        time_s = self.t / 50.0
        return self.renderer.render(
            make_frame(
                time_s=time_s,
                alpha=math.radians(15.0) * math.sin(2 * math.pi * 2 * time_s),
                body_z=0.004 * math.sin(2 * math.pi * 1.5 * time_s),
            )
        )

    def close(self):
        self.renderer.close()


def test_record_video_consumes_frames(tmp_path):
    pytest.importorskip("moviepy")
    video_dir = tmp_path / "videos"  # RecordVideo warns if the folder already exists
    env = gym.wrappers.RecordVideo(
        _TinyRenderEnv(render_mode="rgb_array"),
        video_folder=str(video_dir),
        episode_trigger=lambda episode: True,
        disable_logger=True,
    )
    env.reset(seed=0)
    for _ in range(30):
        env.step(env.action_space.sample())
    env.close()
    videos = list(video_dir.glob("*.mp4"))
    assert videos, f"no video written in {list(tmp_path.rglob('*'))}"
    assert all(v.stat().st_size > 0 for v in videos)


@pytest.mark.parametrize("control_hz", [100.0, 200.0])
def test_render_fps_is_the_control_rate(control_hz):
    """One frame per control step: a video recorded at render_fps plays in real time."""
    env = gym.make("AeroQuarterCar-v0", control_hz=control_hz, render_mode="rgb_array")
    assert env.metadata["render_fps"] == int(control_hz)
    assert env.unwrapped._renderer is None or env.unwrapped._renderer.fps == int(control_hz)
