"""The episode-end metrics of a batch: from the Welch records or from the streaming sums.

``"welch"``: the recorded signals (``kernels.layout.RECORDED``, plus a model's extra task
signals) go through the paper's indexes (:func:`aero_env.metrics.episode_metrics`).
``"streaming"``: J_RH and J_C are the ratios of the mean squares of the weighted, band-limited
signals of the car and of its twin (the reward's filters, exact in the state; the twin's from
its own two weight filters, ``dynamics.streaming_model``); the RMS values and the saturation /
lift-off fractions are running sums.  An actuator's extra task signals
(``semi_active.EXTRA_METRICS``) are episode means in both modes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from aero_env import metrics
from aero_env.config import EnvConfig
from aero_env.kernels import layout as kl
from aero_env.semi_active import EXTRA_METRICS


def _extra_metrics(means: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    if not means:
        return {}
    return {metric: means[name] for metric, name in EXTRA_METRICS.items()}


def welch_metrics(rec: np.ndarray, idx: np.ndarray, config: EnvConfig, extra_signals: tuple[str, ...],
                  corners: tuple[str, ...] = ("",), body: tuple[str, ...] = ()) -> dict[str, Any]:
    """Metrics of cars ``idx`` from the time-major records ``rec`` (signals, T, cars).

    ``rec`` holds ``kernels.layout.RECORDED`` per corner, then the ``body`` signals, then the
    actuator's extra ones.  A vehicle with several ``corners`` reports each corner's metrics with
    its prefix (``fr_J_RH``) and the first corner's also unprefixed (the paper's tables are the
    front-left corner's), and the RMS of each body signal (``heave_accel_rms``)."""
    nr = len(kl.RECORDED)
    out: dict[str, Any] = {}
    C = len(corners)  # every corner in one batch (C, cars, T): one spectral estimate per signal
    sig = {name: np.ascontiguousarray(np.stack([rec[c * nr + k][:, idx] for c in range(C)]).transpose(0, 2, 1))
           for k, name in enumerate(kl.RECORDED)}
    m = metrics.episode_metrics(
        sig, config.task.control_hz, config.car.static_tire_compression, config.airfoil.stall_angle,
        convention=config.metric_convention,
    )
    arrays = {k: v for k, v in m.items() if isinstance(v, np.ndarray)}
    out.update({k: v[0] for k, v in arrays.items()})
    out.update({k: v for k, v in m.items() if not isinstance(v, np.ndarray)})
    for c, corner in enumerate(corners):
        if corner:
            out.update({f"{corner}_{k}": v[c] for k, v in arrays.items()})
    base = len(corners) * nr
    for j, name in enumerate(body):
        v = rec[base + j][:, idx]
        out[f"{name}_rms"] = np.sqrt(np.mean(v * v, axis=0))
    base += len(body)
    extra = {name: np.ascontiguousarray(rec[base + k][:, idx].T).mean(axis=-1) for k, name in enumerate(extra_signals)}
    out.update(_extra_metrics(extra))
    return out


def streaming_metrics(sums: np.ndarray, T: int, convention: str, extra_signals: tuple[str, ...],
                      corners: tuple[str, ...] = ("",), body: tuple[str, ...] = ()) -> dict[str, Any]:
    """Metrics from the running sums over ``T`` steps: each corner's ``kernels.layout.ST_*`` rows, then
    the ``body`` signals' and the extra signals'; J_RH, J_C are NaN for the ``psd_ratio_squared``
    reading (the weighted-signal ratio estimates the |H|^2 reading only).  Several corners: as
    :func:`welch_metrics` (the first corner's keys unprefixed, every corner's prefixed)."""
    out: dict[str, Any] = {}
    for c, corner in enumerate(corners):
        m = _corner_streaming(sums[c * kl.N_STREAM:(c + 1) * kl.N_STREAM], T, convention)
        if c == 0:
            out.update(m)
        if corner:
            out.update({f"{corner}_{k}": v for k, v in m.items() if isinstance(v, np.ndarray)})
    base = len(corners) * kl.N_STREAM
    for j, name in enumerate(body):
        out[f"{name}_rms"] = np.sqrt(sums[base + j] / T)
    base += len(body)
    extra = sums[base:base + len(extra_signals)] / T
    out.update(_extra_metrics(dict(zip(extra_signals, extra, strict=True))))
    return out


def _corner_streaming(s: np.ndarray, T: int, convention: str) -> dict[str, Any]:
    """One corner's metrics from its ``ST_*`` sums."""
    with np.errstate(divide="ignore", invalid="ignore"):
        j_rh = np.where(s[kl.ST_RHP] > 0, s[kl.ST_RH] / s[kl.ST_RHP], np.nan)
        j_c = np.where(s[kl.ST_CP] > 0, s[kl.ST_C] / s[kl.ST_CP], np.nan)
    if convention != "H2":
        j_rh = np.full(s.shape[1], np.nan)
        j_c = np.full(s.shape[1], np.nan)

    def rms(row):
        return np.sqrt(s[row] / T)

    return {
        "J_RH": j_rh, "J_C": j_c,
        "road_holding_improvement_pct": 100.0 * (1.0 - j_rh), "comfort_improvement_pct": 100.0 * (1.0 - j_c),
        "power_rms_w": rms(kl.ST_PW), "tire_deflection_rms_m": rms(kl.ST_TD),
        "passive_tire_deflection_rms_m": rms(kl.ST_PTD), "chassis_accel_rms_mps2": rms(kl.ST_CA),
        "passive_chassis_accel_rms_mps2": rms(kl.ST_PCA), "road_height_rms_m": rms(kl.ST_ZR),
        "alpha_saturation_fraction": s[kl.ST_SAT] / T, "wheel_liftoff_fraction": s[kl.ST_LIFT] / T,
        "passive_wheel_liftoff_fraction": s[kl.ST_PLIFT] / T,
        "metric_convention": convention,
        "metrics_mode": "streaming",
    }
