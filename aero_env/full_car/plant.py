"""The full car's augmented continuous plant, analogous to :func:`aero_env.dynamics.continuous_plant`.

State layout (one block after the other, names in :attr:`FullCarPlant.states`)::

    CAR      14   active car  q = [z, theta, phi, z_t FL..RR] then q'
    ROAD     nr   front tracks, then the rear-wheel delay chain(s)  (road.two_track_road)
    AERO     16   corner i's airfoil chain [alpha, alpha_rate, x1, x2] at 4 i .. 4 i + 3
    RH       16   corner i's road-holding weight filter (input z_t,i - z_r,i)
    COMFORT  16   corner i's comfort weight filter (input the body point u_i above the corner)
    TWIN     14   passive twin car (same road, no airfoil)

The lift of corner i is split as in the quarter car: its linear part k_v C_La alpha_eff,i is in
the state matrix, the residual enters through the input column ``b_res[:, i]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aero_env.airfoil import dynamic_pressure_area
from aero_env.dynamics import OUTPUT_NAMES as CORNER_OUTPUTS
from aero_env.full_car.blocks import full_car
from aero_env.full_car.params import CORNERS, FullCarParams, TwoTrackRoadParams
from aero_env.full_car.road import RoadBlock, two_track_road
from aero_env.linear_model import NamedStateSpace, aero_chain, band_weight_filter
from aero_env.params import AirfoilParams, ServoParams

BODY_SIGNALS = ("heave", "pitch", "roll", "heave_accel", "pitch_accel", "roll_accel", "pitch_rate", "roll_rate")
#: What the car measures of its body (an IMU at the CG: vertical accelerometer, pitch and roll gyros).
BODY_SENSORS = ("heave_accel", "pitch_rate", "roll_rate")
#: Outputs: the quarter car's ``dynamics.OUTPUT_NAMES`` per corner (prefixed), then the body's.
OUTPUT_NAMES = (tuple(f"{c}_{name}" for c in CORNERS for name in CORNER_OUTPUTS) + BODY_SIGNALS
                + tuple(f"passive_{name}" for name in BODY_SIGNALS))


@dataclass(frozen=True)
class FullCarPlant:
    """Continuous matrices of the augmented full-car plant.

    Attributes
    ----------
    A : (n, n) ndarray
    b_u : (n, 4) ndarray
        Angle command of each corner [per rad].
    b_res : (n, 4) ndarray
        Residual lift force on each corner's wheel [per N].
    b_noise : (n, r) ndarray
        Road white noises, each of intensity 2 alpha_r V sigma^2.
    C_out : (p, n) ndarray, D_u : (p, 4) ndarray
        Outputs ``OUTPUT_NAMES``.
    c_eff : (4,) ndarray
        alpha_eff from a chain's state.
    kv : float
        1/2 rho V^2 S [N].
    road : RoadBlock
    slices : dict of str to slice
        ``CAR``, ``ROAD``, ``AERO``, ``RH``, ``COMFORT``, ``TWIN``.
    states : tuple of str
    """

    A: np.ndarray
    b_u: np.ndarray
    b_res: np.ndarray
    b_noise: np.ndarray
    C_out: np.ndarray
    D_u: np.ndarray
    c_eff: np.ndarray
    kv: float
    road: RoadBlock
    slices: dict
    states: tuple

    @property
    def outputs(self) -> tuple[str, ...]:
        return OUTPUT_NAMES

    def aero(self, i: int) -> slice:
        """States of corner i's airfoil chain."""
        s = self.slices["AERO"].start + 4 * i
        return slice(s, s + 4)


def _layout(nr: int) -> dict:
    sizes = (("CAR", 14), ("ROAD", nr), ("AERO", 16), ("RH", 16), ("COMFORT", 16), ("TWIN", 14))
    out, k = {}, 0
    for name, size in sizes:
        out[name] = slice(k, k + size)
        k += size
    return out


def _state_names(fc: NamedStateSpace, road: NamedStateSpace, ae: NamedStateSpace, filt: int) -> tuple:
    names = list(fc.states) + list(road.states)
    names += [f"{c}_{s}" for c in CORNERS for s in ae.states]
    for kind in ("rh_filter", "comfort_filter"):
        names += [f"{c}_{kind}_{j}" for c in CORNERS for j in range(filt)]
    names += [f"passive_{s}" for s in fc.states]
    return tuple(names)


class _Rows:
    """Rows of the car's outputs in the augmented state (active car or twin)."""

    def __init__(self, fc: NamedStateSpace, road: NamedStateSpace, lay: dict, lift_row: np.ndarray, n: int):
        self.fc, self.road, self.lay, self.lift_row, self.n = fc, road, lay, lift_row, n

    def row(self, name: str, twin: bool = False) -> np.ndarray:
        fc, o = self.fc, self.fc.output_index(name)
        r = np.zeros(self.n)
        r[self.lay["TWIN" if twin else "CAR"]] = fc.C[o]
        r[self.lay["ROAD"]] = fc.D[o, :4] @ self.road.C
        if not twin:
            for i in range(4):
                s = self.lay["AERO"].start + 4 * i
                r[s:s + 4] += fc.D[o, 4 + i] * self.lift_row
        return r


def _assemble_dynamics(A, fc, road, ae, lay, lift_row, filt):
    """Fill A with the car, road, chains, twin and filter blocks (the filters' inputs from rows)."""
    car, rd, twin = lay["CAR"], lay["ROAD"], lay["TWIN"]
    A[rd, rd] = road.A
    for blk in (car, twin):
        A[blk, blk] = fc.A
        A[blk, rd] = fc.B[:, :4] @ road.C
    for i in range(4):
        s = lay["AERO"].start + 4 * i
        A[s:s + 4, s:s + 4] = ae.A
        A[car, s:s + 4] = np.outer(fc.B[:, 4 + i], lift_row)
    rows = _Rows(fc, road, lay, lift_row, A.shape[0])
    Af, bf, cw = filt
    nf = Af.shape[0]
    for i, c in enumerate(CORNERS):
        for kind, signal in (("RH", "tire_deflection"), ("COMFORT", "chassis_position")):
            s = lay[kind].start + nf * i
            # the filter's input row is taken before the filter's own block is written
            u = rows.row(f"{c}_{signal}")
            A[s:s + nf] += np.outer(bf, u)
            A[s:s + nf, s:s + nf] += Af
    return rows


def _outputs(rows: _Rows, ae: NamedStateSpace, lay: dict, cw: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    C, D = np.zeros((len(OUTPUT_NAMES), n)), np.zeros((len(OUTPUT_NAMES), 4))
    nf = cw.size
    for i, c in enumerate(CORNERS):
        s = lay["AERO"].start + 4 * i
        own = {"tire_deflection": "tire_deflection", "suspension_deflection": "suspension_deflection",
               "suspension_velocity": "suspension_velocity", "chassis_accel": "chassis_accel",
               "wheel_accel_linear": "wheel_accel", "wheel_velocity": "wheel_velocity",
               "chassis_velocity": "chassis_velocity"}
        passive = {"passive_tire_deflection": "tire_deflection", "passive_chassis_accel": "chassis_accel",
                   "passive_suspension_deflection": "suspension_deflection"}
        for name in CORNER_OUTPUTS:
            k = OUTPUT_NAMES.index(f"{c}_{name}")
            if name in own:
                C[k] = rows.row(f"{c}_{own[name]}")
            elif name in passive:
                C[k] = rows.row(f"{c}_{passive[name]}", twin=True)
            elif name == "road_height":
                C[k, lay["ROAD"]] = rows.road.C[i]
            elif name in ("road_holding_signal", "comfort_signal"):
                f = lay["RH" if name == "road_holding_signal" else "COMFORT"].start + nf * i
                C[k, f:f + nf] = cw
            else:  # alpha, alpha_rate, alpha_eff, alpha_accel
                C[k, s:s + 4] = ae.C[ae.output_index(name)]
                D[k, i] = ae.D[ae.output_index(name), 0]
    for name in BODY_SIGNALS:
        C[OUTPUT_NAMES.index(name)] = rows.row(name)
        C[OUTPUT_NAMES.index(f"passive_{name}")] = rows.row(name, twin=True)
    return C, D


def continuous_full_car_plant(
    car: FullCarParams,
    road: TwoTrackRoadParams,
    airfoil: AirfoilParams,
    servo: ServoParams,
    speed_mps: float,
    alpha_r: float,
    band_hz: float = 20.0,
) -> FullCarPlant:
    """The augmented plant: car + two-track road + one aero chain and two weight filters per corner + twin.

    Parameters
    ----------
    car, road, airfoil, servo
        The full car, the road's tracks and delay, each corner's airfoil and servo.
    speed_mps : float
        V [m/s].
    alpha_r : float
        Spatial pole of eq. (6) [1/m]; the weight filters' corner is alpha_r V [1/s].
    band_hz : float
        Cut-off of the weight filters' Butterworth band [Hz] (the paper's 0-20 Hz).
    """
    fc = full_car(car)
    rb = two_track_road(road, alpha_r, speed_mps, car.wheelbase)
    ae = aero_chain(airfoil, servo, speed_mps)
    kv = dynamic_pressure_area(airfoil, speed_mps)
    c_eff = ae.C[ae.output_index("alpha_eff")]
    filt = band_weight_filter(alpha_r * speed_mps, band_hz)
    lay = _layout(rb.system.A.shape[0])
    n = lay["TWIN"].stop
    A = np.zeros((n, n))
    rows = _assemble_dynamics(A, fc, rb.system, ae, lay, kv * airfoil.lift_slope * c_eff, filt)
    b_u, b_res = np.zeros((n, 4)), np.zeros((n, 4))
    for i in range(4):
        s = lay["AERO"].start + 4 * i
        b_u[s:s + 4, i] = ae.B[:, 0]
        b_res[lay["CAR"], i] = fc.B[:, 4 + i]
    b_noise = np.zeros((n, rb.system.B.shape[1]))
    b_noise[lay["ROAD"]] = rb.system.B
    C, D = _outputs(rows, ae, lay, filt[2], n)
    return FullCarPlant(A=A, b_u=b_u, b_res=b_res, b_noise=b_noise, C_out=C, D_u=D, c_eff=c_eff, kv=float(kv),
                        road=rb, slices=lay, states=_state_names(fc, rb.system, ae, filt[0].shape[0]))


__all__ = ["OUTPUT_NAMES", "BODY_SIGNALS", "BODY_SENSORS", "FullCarPlant", "continuous_full_car_plant"]
