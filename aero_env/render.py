"""Pygame renderer of the quarter car with an active airfoil on the wheel axle.

The renderer follows the Gymnasium classic-control conventions (see CartPole):
pygame is imported lazily, so ``import aero_env`` works without it, and a missing
pygame raises :class:`gymnasium.error.DependencyNotInstalled` only when a frame is
first drawn.  ``render_mode="rgb_array"`` draws on an off-screen
:class:`pygame.Surface` (no display is ever initialised, so it works headless);
``render_mode="human"`` opens a window and ticks a clock at ``fps``.

Drawing conventions
-------------------
* The picture is a schematic side view; the car drives to the **right**, so the road
  scrolls to the left.  The wheel sits at 1/3 of the screen width.
* **Vertical displacements are amplified** by ``vertical_gain`` (default
  :data:`DEFAULT_VERTICAL_GAIN` = 20x) relative to the drawing scale of the car,
  ``height / 1.6`` px per metre (250 px/m at 600x400), so at the defaults one
  millimetre of displacement is 5 px.  The camera rides with the road under the
  wheel (``road_z`` is drawn at a fixed screen height), so what moves on screen is
  the road profile relative to the contact point, the tyre deflection and the
  suspension stroke.
* ``road_ahead_z`` spans the whole screen width: its first sample is at the left
  edge (1/3 of the screen behind the wheel), its last at the right edge, so the
  horizontal road scale is ``width / ((len - 1) * road_dx)`` px/m.
  :meth:`QuarterCarRenderer.road_sample_offsets` gives the offsets (m, relative to
  the wheel) that match the car's own drawing scale.
* The airfoil (symmetric NACA 0012 outline) is hinged on a strut ahead of the wheel
  centre and rotated by ``alpha`` (positive = nose up); a thin line shows the
  commanded chord ``alpha_command``.  The lift arrow starts at the pivot, points up
  for positive ``lift_n`` and is ``lift_px_per_n`` px per newton long (capped).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import logger
from gymnasium.error import DependencyNotInstalled

__all__ = [
    "DEFAULT_VERTICAL_GAIN",
    "FRAME_KEYS",
    "RENDER_FPS",
    "RENDER_MODES",
    "QuarterCarRenderer",
]

RENDER_MODES: tuple[str, ...] = ("human", "rgb_array")
RENDER_FPS: int = 50
DEFAULT_VERTICAL_GAIN: float = 20.0

#: Keys a frame dict may hold (SI units, deviations from static equilibrium).
#: ``body_z``, ``wheel_z``, ``road_z`` and ``alpha`` are required, the rest optional.
FRAME_KEYS: tuple[str, ...] = (
    "body_z",
    "wheel_z",
    "road_z",
    "road_ahead_z",
    "road_dx",
    "alpha",
    "alpha_command",
    "lift_n",
    "time_s",
    "speed_kmh",
    "tire_deflection",
)
_REQUIRED_KEYS: tuple[str, ...] = ("body_z", "wheel_z", "road_z", "alpha")

_INSTALL_HINT = 'pygame is not installed, run `pip install "aero-env[render]"`'

# Colours (RGB).
_SKY = (236, 242, 250)
_GROUND = (170, 150, 120)
_ROAD_LINE = (60, 55, 50)
_TICK = (235, 225, 205)
_CHASSIS = (70, 110, 170)
_CHASSIS_EDGE = (30, 50, 90)
_TYRE = (35, 35, 38)
_RIM = (150, 155, 165)
_HUB = (90, 90, 95)
_SPRING = (200, 60, 40)
_DAMPER = (80, 80, 80)
_TYRE_SPRING = (240, 200, 40)
_FOIL = (240, 140, 30)
_FOIL_EDGE = (120, 60, 10)
_COMMAND = (40, 160, 200)
_LIFT_UP = (30, 160, 60)
_LIFT_DOWN = (200, 40, 40)
_TEXT = (20, 20, 20)


def _naca_outline(thickness: float = 0.12, n: int = 24) -> np.ndarray:
    """Closed outline of a symmetric NACA 00xx foil, chord 1, leading edge at x = 0.

    Returns an array (2 n, 2) of (x, y) points, upper surface from the leading to
    the trailing edge, then the lower surface back.
    """
    beta = np.linspace(0.0, math.pi, n)
    x = 0.5 * (1.0 - np.cos(beta))  # cosine spacing, dense at the nose
    yt = 5.0 * thickness * (
        0.2969 * np.sqrt(x) - 0.1260 * x - 0.3516 * x**2 + 0.2843 * x**3 - 0.1036 * x**4
    )
    upper = np.column_stack([x, yt])
    lower = np.column_stack([x[::-1], -yt[::-1]])
    return np.vstack([upper, lower])


_FOIL_OUTLINE = _naca_outline()


def _num(frame: Mapping[str, Any], key: str, default: float = 0.0) -> float:
    """Frame value as a finite float (non-finite values are drawn as ``default``)."""
    value = frame.get(key, default)
    try:
        value = float(value)
    except (TypeError, ValueError) as e:
        raise TypeError(f"frame[{key!r}] must be a number, got {value!r}") from e
    return value if math.isfinite(value) else default


class QuarterCarRenderer:
    """Draws frames of the quarter car with the active airfoil.

    Parameters
    ----------
    render_mode : {"human", "rgb_array", None}
        Gymnasium render mode.  ``None`` makes :meth:`render` warn and return None.
    width, height : int
        Frame size in pixels.
    fps : int
        Frame rate of the ``"human"`` window (the clock ticks at it).
    vertical_gain : float
        Amplification of all vertical displacements (body, wheel, road) relative to
        the drawing scale of the car (keyword only, default 20x).
    lift_px_per_n : float or None
        Length of the lift arrow per newton; ``None`` = ``height / 1000`` (0.4 px/N at
        400 px, i.e. 200 N -> 80 px).  The arrow is capped at 30 % of the height.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": RENDER_FPS}

    def __init__(
        self,
        render_mode: str | None,
        width: int = 600,
        height: int = 400,
        fps: int = RENDER_FPS,
        *,
        vertical_gain: float = DEFAULT_VERTICAL_GAIN,
        lift_px_per_n: float | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode must be one of {RENDER_MODES} or None, got {render_mode!r}"
            )
        width, height, fps = int(width), int(height), int(fps)
        if width < 64 or height < 64:
            raise ValueError(f"width and height must be >= 64 px, got {width}x{height}")
        if fps <= 0:
            raise ValueError(f"fps must be positive, got {fps}")
        if not (math.isfinite(vertical_gain) and vertical_gain > 0):
            raise ValueError(f"vertical_gain must be positive, got {vertical_gain!r}")
        self.render_mode = render_mode
        self.width = width
        self.height = height
        self.fps = fps
        self.vertical_gain = float(vertical_gain)
        self.lift_px_per_n = float(height / 1000.0 if lift_px_per_n is None else lift_px_per_n)

        #: Drawing scale of the car geometry [px/m].
        self.px_per_m = height / 1.6
        #: Screen pixels per metre of vertical displacement (amplified).
        self.disp_px_per_m = self.vertical_gain * self.px_per_m

        self.window = None  # pygame display surface ("human")
        self.surface = None  # off-screen canvas
        self.clock = None
        self._font = None
        self._pygame = None

    # ------------------------------------------------------------------ geometry
    @property
    def wheel_x(self) -> float:
        """Screen x of the wheel centre [px] (1/3 of the width)."""
        return self.width / 3.0

    @property
    def view_length_m(self) -> float:
        """Road length across the screen at the car's drawing scale [m]."""
        return self.width / self.px_per_m

    def road_sample_offsets(self, road_dx: float) -> np.ndarray:
        """Offsets [m] from the wheel at which to sample ``road_ahead_z``.

        From 1/3 of the screen behind the wheel to the right edge, step ``road_dx``,
        at the car's own drawing scale (2.4 m across the screen at 600x400).
        """
        if not (math.isfinite(road_dx) and road_dx > 0):
            raise ValueError(f"road_dx must be positive, got {road_dx!r}")
        n = max(2, int(round(self.view_length_m / road_dx)) + 1)
        return -self.view_length_m / 3.0 + road_dx * np.arange(n)

    # ------------------------------------------------------------------ pygame
    def _import_pygame(self):
        if self._pygame is None:
            os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
            try:
                import pygame
                from pygame import gfxdraw  # noqa: F401  (checks the optional module)
            except ImportError as e:
                raise DependencyNotInstalled(_INSTALL_HINT) from e
            self._pygame = pygame
        return self._pygame

    def _setup(self, pygame) -> None:
        if self.render_mode == "human" and self.window is None:
            pygame.display.init()
            pygame.display.set_caption("aero_env: quarter car with active airfoil")
            self.window = pygame.display.set_mode((self.width, self.height))
        if self.surface is None:
            self.surface = pygame.Surface((self.width, self.height))
        if self.clock is None:
            self.clock = pygame.time.Clock()
        if self._font is None:
            if not pygame.font.get_init():
                pygame.font.init()
            self._font = pygame.font.Font(None, max(12, int(self.height * 0.05)))

    # ------------------------------------------------------------------ API
    def render(self, frame: Mapping[str, Any]) -> np.ndarray | None:
        """Draw one frame; return an (height, width, 3) uint8 array for ``rgb_array``."""
        if self.render_mode is None:
            logger.warn(
                "You are calling render method without specifying any render mode. "
                'You can specify the render_mode at initialization, e.g. render_mode="rgb_array"'
            )
            return None
        missing = [k for k in _REQUIRED_KEYS if k not in frame]
        if missing:
            raise KeyError(f"frame is missing the keys {missing}; expected keys: {FRAME_KEYS}")

        pygame = self._import_pygame()
        self._setup(pygame)
        self._draw(pygame, self.surface, frame)

        if self.render_mode == "human":
            self.window.blit(self.surface, (0, 0))
            pygame.event.pump()
            self.clock.tick(self.fps)
            pygame.display.flip()
            return None
        # rgb_array: surfarray is (width, height, 3); images are (height, width, 3).
        return np.ascontiguousarray(
            np.transpose(pygame.surfarray.array3d(self.surface), axes=(1, 0, 2)),
            dtype=np.uint8,
        )

    def close(self) -> None:
        """Close the window, if one was opened (safe to call repeatedly)."""
        if self.window is not None and self._pygame is not None:
            self._pygame.display.quit()
            self._pygame.quit()
        self.window = None
        self.surface = None
        self.clock = None
        self._font = None

    # ------------------------------------------------------------------ drawing
    def _draw(self, pygame, surf, frame: Mapping[str, Any]) -> None:
        from pygame import gfxdraw

        W, H = self.width, self.height
        s = self.px_per_m
        g = self.disp_px_per_m
        xw = self.wheel_x

        body_z = _num(frame, "body_z")
        wheel_z = _num(frame, "wheel_z")
        road_z = _num(frame, "road_z")
        alpha = _num(frame, "alpha")
        alpha_cmd = _num(frame, "alpha_command", alpha)
        lift = _num(frame, "lift_n")
        time_s = _num(frame, "time_s")
        speed_kmh = _num(frame, "speed_kmh")

        # Static layout (screen y grows downwards); camera rides with road_z.
        y_road0 = 0.82 * H  # road under the wheel
        r_wheel = 0.09 * H
        y_wheel0 = y_road0 - r_wheel
        body_h = 0.10 * H
        body_w = 0.36 * W
        y_body0 = y_wheel0 - 0.44 * H  # chassis bottom
        limit = 0.45 * H  # clip displacements so that everything stays near the screen

        def dy(z: float) -> float:
            return float(np.clip(-(z - road_z) * g, -limit, limit))

        y_wheel = y_wheel0 + dy(wheel_z)
        y_body = y_body0 + dy(body_z)
        y_link = y_wheel - r_wheel - 0.02 * H
        y_body = min(y_body, y_link - 0.03 * H)  # drawn bump stop

        surf.fill(_SKY)

        # --- road profile and ground
        road = frame.get("road_ahead_z")
        road = None if road is None else np.asarray(road, dtype=float).ravel()
        if road is not None and road.size >= 2:
            road = np.where(np.isfinite(road), road, road_z)
            xs = np.linspace(0.0, W - 1.0, road.size)
            ys = y_road0 + np.clip(-(road - road_z) * g, -limit, limit)
            road_dx = _num(frame, "road_dx", 0.0)
            hscale = W / ((road.size - 1) * road_dx) if road_dx > 0 else s
        else:
            xs = np.array([0.0, W - 1.0])
            ys = np.array([y_road0, y_road0])
            hscale = s
        pts = [(float(x), float(y)) for x, y in zip(xs, ys, strict=True)]
        pygame.draw.polygon(surf, _GROUND, pts + [(W - 1.0, H - 1.0), (0.0, H - 1.0)])
        # Distance ticks every metre so that the motion is visible on a smooth road.
        travelled = time_s * speed_kmh / 3.6
        k0 = math.floor(travelled - xw / hscale) - 1
        k1 = math.ceil(travelled + (W - xw) / hscale) + 1
        if k1 - k0 < 400:
            for k in range(k0, k1 + 1):
                x = xw + (k - travelled) * hscale
                if 0 <= x < W:
                    y = float(np.interp(x, xs, ys))
                    pygame.draw.line(surf, _TICK, (x, y + 4), (x, min(H - 1, y + 0.05 * H)), 2)
        pygame.draw.lines(surf, _ROAD_LINE, False, pts, 3)

        # --- tyre (wheel disc), rim and hub
        cx, cy = int(round(xw)), int(round(y_wheel))
        for radius, colour in ((r_wheel, _TYRE), (0.62 * r_wheel, _RIM), (0.18 * r_wheel, _HUB)):
            gfxdraw.filled_circle(surf, cx, cy, int(radius), colour)
            gfxdraw.aacircle(surf, cx, cy, int(radius), colour)

        # --- tyre spring: wheel centre to the contact point on the road
        self._zigzag(pygame, surf, (xw, y_wheel + 0.18 * r_wheel), (xw, y_road0), _TYRE_SPRING, 6, 0.12 * r_wheel, 2)

        # --- unsprung link (axle carrier) above the tyre
        x_spring = xw - 0.25 * body_w
        x_damper = xw + 0.25 * body_w
        pygame.draw.line(surf, _HUB, (xw, y_wheel), (xw, y_link), 4)
        pygame.draw.line(surf, _HUB, (x_spring, y_link), (x_damper, y_link), 5)

        # --- suspension spring (zig-zag) and damper (cylinder + rod)
        self._zigzag(pygame, surf, (x_spring, y_link), (x_spring, y_body), _SPRING, 8, 0.025 * W, 3)
        static_len = (y_wheel0 - r_wheel - 0.02 * H) - y_body0
        self._damper(pygame, surf, x_damper, y_link, y_body, 0.035 * W, static_len)

        # --- chassis block
        body_rect = pygame.Rect(int(xw - body_w / 2), int(y_body - body_h), int(body_w), int(body_h))
        pygame.draw.rect(surf, _CHASSIS, body_rect, border_radius=6)
        pygame.draw.rect(surf, _CHASSIS_EDGE, body_rect, 2, border_radius=6)

        # --- airfoil on a strut ahead of the wheel centre
        chord = 0.25 * H
        pivot_frac = 0.30  # hinge from the leading edge, fraction of chord
        px_ = xw + r_wheel + 0.85 * chord
        py_ = y_wheel
        pygame.draw.line(surf, _HUB, (xw, y_wheel), (px_, py_), 4)
        foil = self._foil_points(px_, py_, chord, pivot_frac, alpha)
        gfxdraw.filled_polygon(surf, foil, _FOIL)
        gfxdraw.aapolygon(surf, foil, _FOIL_EDGE)
        # commanded chord line
        ca, sa = math.cos(alpha_cmd), math.sin(alpha_cmd)
        le = (px_ + pivot_frac * chord * ca, py_ - pivot_frac * chord * sa)
        te = (px_ - (1 - pivot_frac) * chord * ca, py_ + (1 - pivot_frac) * chord * sa)
        pygame.draw.aaline(surf, _COMMAND, le, te)
        gfxdraw.filled_circle(surf, int(px_), int(py_), 3, _FOIL_EDGE)

        # --- lift arrow (up for positive lift)
        length = float(np.clip(lift * self.lift_px_per_n, -0.30 * H, 0.30 * H))
        if abs(length) >= 2.0:
            self._arrow(pygame, surf, (px_, py_), (px_, py_ - length), _LIFT_UP if length > 0 else _LIFT_DOWN)

        # --- text overlay
        lines = [
            f"t = {time_s:6.2f} s   v = {speed_kmh:5.1f} km/h",
            f"alpha = {math.degrees(alpha):+6.2f} deg  (cmd {math.degrees(alpha_cmd):+6.2f})",
            f"lift = {lift:+7.1f} N",
        ]
        if "tire_deflection" in frame:
            lines.append(f"tyre defl. = {1e3 * _num(frame, 'tire_deflection'):+6.2f} mm")
        lines.append(f"(vertical motion x{self.vertical_gain:g})")
        # Top right, clear of the chassis (which spans the left half of the screen).
        rendered = [self._font.render(text, True, _TEXT) for text in lines]
        x_text = W - max(r.get_width() for r in rendered) - 8
        lh = self._font.get_linesize()
        for i, image in enumerate(rendered):
            surf.blit(image, (x_text, 6 + i * lh))

    @staticmethod
    def _foil_points(px_: float, py_: float, chord: float, pivot_frac: float, alpha: float):
        # Outline with the leading edge pointing right (driving direction), hinge at
        # the origin, y up; rotate nose-up by alpha, then flip to screen y.
        x = (pivot_frac - _FOIL_OUTLINE[:, 0]) * chord
        y = _FOIL_OUTLINE[:, 1] * chord
        ca, sa = math.cos(alpha), math.sin(alpha)
        xr = x * ca - y * sa
        yr = x * sa + y * ca
        return [(float(px_ + a), float(py_ - b)) for a, b in zip(xr, yr, strict=True)]

    @staticmethod
    def _zigzag(pygame, surf, p0, p1, colour, n_coils: int, amp: float, width: int) -> None:
        (x0, y0), (x1, y1) = p0, p1
        length = math.hypot(x1 - x0, y1 - y0)
        if length < 1.0:
            return
        ux, uy = (x1 - x0) / length, (y1 - y0) / length
        nx, ny = -uy, ux
        end = 0.12 * length  # straight end pieces
        pts = [(x0, y0), (x0 + ux * end, y0 + uy * end)]
        n = 2 * n_coils
        for i in range(n):
            t = end + (length - 2 * end) * (i + 0.5) / n
            side = amp if i % 2 == 0 else -amp
            pts.append((x0 + ux * t + nx * side, y0 + uy * t + ny * side))
        pts += [(x1 - ux * end, y1 - uy * end), (x1, y1)]
        pygame.draw.lines(surf, colour, False, pts, width)

    @staticmethod
    def _damper(pygame, surf, x: float, y_low: float, y_high: float, w: float, static_len: float) -> None:
        # Cylinder (fixed length) on the unsprung link, rod + piston (fixed length) from
        # the chassis: the piston slides in the cylinder with the suspension stroke.
        if y_low - y_high < 2.0:
            return
        cyl_top = y_low - 0.55 * static_len
        pygame.draw.rect(surf, _DAMPER, pygame.Rect(int(x - w / 2), int(cyl_top), int(w), int(y_low - cyl_top)), 2)
        piston_y = float(np.clip(y_high + 0.6 * static_len, cyl_top + 2, y_low - 2))
        pygame.draw.line(surf, _DAMPER, (x, y_high), (x, piston_y), 3)
        pygame.draw.line(surf, _DAMPER, (x - w / 2 + 3, piston_y), (x + w / 2 - 3, piston_y), 4)

    @staticmethod
    def _arrow(pygame, surf, p0, p1, colour) -> None:
        (x0, y0), (x1, y1) = p0, p1
        length = math.hypot(x1 - x0, y1 - y0)
        ux, uy = (x1 - x0) / length, (y1 - y0) / length
        head = min(12.0, 0.5 * length)
        base = (x1 - ux * head, y1 - uy * head)
        pygame.draw.line(surf, colour, p0, base, 4)
        nx, ny = -uy, ux
        pygame.draw.polygon(
            surf,
            colour,
            [
                (x1, y1),
                (base[0] + nx * head * 0.6, base[1] + ny * head * 0.6),
                (base[0] - nx * head * 0.6, base[1] - ny * head * 0.6),
            ],
        )
