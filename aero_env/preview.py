"""The full car's wheelbase preview: the rear corners observe what the front corners measured one
wheelbase earlier (``gym.make("AeroFullCar-v0", preview=True)``).

A real car can pass its front corners' sensor readings back to the rear corners' controllers over
its bus: the rear wheel meets the road the front wheel met L / V earlier (wheelbase L [m], speed V
[m/s]), so the front corner's reading of that stretch of road is known before the rear wheel gets
there.  The preview holds exactly those readings:

* **Signals.** ``EnvConfig.observation.preview`` names the front corners' sensors passed back
  (:data:`aero_env.observation.SENSOR_NAMES`; ``preview=True`` is all eight).  The rear-left corner
  gets the front-left corner's, the rear-right the front-right's, as the observation entries
  ``rl_preview_<sensor>`` then ``rr_preview_<sensor>`` appended after the 35 sensor entries: the
  same scaled values the front corner's entries held (with the same sensor-noise sample: it is the
  same measurement, passed on).
* **Delay.** D = floor(L f / V + 1/2) control steps (f the control rate; at least one), the
  wheelbase's travel time rounded to the nearest control step: the preview at step t is the front
  entries of step t - D, within half a control period of t - L / V (at 200 km/h and 200 Hz:
  D = 9 steps = 45.0 ms for L / V = 46.8 ms).  Per car, from its own speed (randomised speeds and
  ``conditions=`` included); the batch's ring buffer has the slowest car's length.
* **Reset.** Before D steps have passed since a car's reset the preview entries are 0 (each
  sensor's stationary mean: nothing measured yet, as on a car that just started to record).
* **Where.** Outside the step kernel: the kernel writes the 35 sensor entries, this module copies
  the front blocks into a ring buffer (D_max, N, k) float32 and reads the delayed ones, one
  vectorised gather and one scatter per step for the whole batch.

The rear road in the model is the front road through the Pade delay of
:mod:`aero_env.full_car.road` (within ``TwoTrackRoadParams.delay_tolerance`` over its band); the
preview is the measured front signal delayed by whole control steps.
"""

from __future__ import annotations

import numpy as np

#: The front corner whose readings each rear corner gets, in the order of the appended entries.
PREVIEW_PAIRS = (("rl", "fl"), ("rr", "fr"))


def preview_names(signals: tuple[str, ...]) -> tuple[str, ...]:
    """The appended observation entries: ``rl_preview_<sensor>`` ..., then ``rr_preview_<sensor>`` ..."""
    return tuple(f"{rear}_preview_{s}" for rear, _ in PREVIEW_PAIRS for s in signals)


def preview_steps(wheelbase_m: float, speed_kmh, control_hz: float) -> np.ndarray:
    """D: the wheelbase's travel time L / V in control steps, rounded to the nearest (at least 1).

    Parameters
    ----------
    wheelbase_m : float
        L [m].
    speed_kmh : float or array_like
        V [km/h], one per car.
    control_hz : float
        Control rate f [Hz].

    Returns
    -------
    ndarray of int64
        floor(L f / V + 1/2), at least 1.
    """
    v = np.asarray(speed_kmh, dtype=float) / 3.6
    return np.maximum(np.floor(wheelbase_m * control_hz / v + 0.5), 1.0).astype(np.int64)


class WheelbasePreview:
    """The ring buffer of the front corners' readings of N cars (module doc).

    Parameters
    ----------
    sensor_names : tuple of str
        The observation entries the kernel writes (``full_car.models.observation_names()``).
    signals : tuple of str
        The sensors passed back (``EnvConfig.observation.preview``).
    wheelbase_m, control_hz : float
        L [m] and the control rate [Hz].
    lowest_speed_kmh : float
        The slowest speed a car of the batch may drive (the buffer's length).
    n : int
        Cars.
    """

    def __init__(self, sensor_names: tuple[str, ...], signals: tuple[str, ...], wheelbase_m: float,
                 control_hz: float, lowest_speed_kmh: float, n: int) -> None:
        self.signals = tuple(signals)
        self.names = preview_names(self.signals)
        self.src = np.array([sensor_names.index(f"{front}_{s}") for _, front in PREVIEW_PAIRS for s in self.signals])
        self.d0 = len(sensor_names)
        self.dim = self.d0 + self.src.size
        self.wheelbase_m = float(wheelbase_m)
        self.control_hz = float(control_hz)
        self.length = int(preview_steps(self.wheelbase_m, lowest_speed_kmh, self.control_hz))
        self.n = int(n)
        self.steps = np.full(self.n, self.length, dtype=np.int64)  # D per car (set at each reset)
        self.buf = np.zeros((self.length, self.n, self.src.size), dtype=np.float32)
        self._cars = np.arange(self.n)

    def reset(self, idx: np.ndarray, speed_kmh: np.ndarray, sensors: np.ndarray) -> np.ndarray:
        """Forget cars ``idx`` (their delay from ``speed_kmh`` (len(idx),)) and record their first
        readings ``sensors`` (len(idx), d0) float32; returns their observations (len(idx), dim)."""
        idx = np.asarray(idx)
        d = preview_steps(self.wheelbase_m, speed_kmh, self.control_hz)
        if np.any(d > self.length):
            raise AssertionError(f"preview delay {int(d.max())} steps beyond the buffer's {self.length}: "
                                 "a car drives slower than the batch's slowest speed")
        self.steps[idx] = d
        self.buf[:, idx] = 0.0
        self.buf[0, idx] = sensors[:, self.src]
        out = np.zeros((idx.size, self.dim), dtype=np.float32)
        out[:, :self.d0] = sensors
        return out

    def extend(self, sensors: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The observations (N, dim) of a step: ``sensors`` (N, d0) float32 written by the kernel at
        step ``t`` (N,) (steps since each car's reset), then the front readings of step t - D
        (0 before D steps); records this step's front readings."""
        out = np.empty((self.n, self.dim), dtype=np.float32)
        out[:, :self.d0] = sensors
        t = np.asarray(t, dtype=np.int64)
        past = t - self.steps
        old = self.buf[past % self.length, self._cars]
        old[past < 0] = 0.0
        out[:, self.d0:] = old
        self.buf[t % self.length, self._cars] = sensors[:, self.src]
        return out
