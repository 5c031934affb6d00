"""Parameters of the full car and of its two-track road (frozen, units in the docstrings).

The corner's suspension spring, damper, tyre and unsprung mass are Table I's quarter car
(:class:`aero_env.params.QuarterCarParams`); everything the paper leaves open for a full
car is a named field with its reason in the docstring and in ``docs/full_car.md``.
Derived values (CG distances, corner masses) are properties, not stored fields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from aero_env.params import QuarterCarParams

#: Corners in the order of every per-corner array: front-left, front-right, rear-left, rear-right.
CORNERS = ("fl", "fr", "rl", "rr")

#: Plausibility bounds [low, high] of the full car's open parameters (a road car), SI units.
FULL_CAR_BOUNDS = {
    "wheelbase": (1.5, 4.5),  # m
    "front_weight_fraction": (0.2, 0.8),  # -
    "track_front": (0.8, 2.5),  # m
    "track_rear": (0.8, 2.5),  # m
    "pitch_inertia": (50.0, 2.0e4),  # kg m^2
    "roll_inertia": (20.0, 1.0e4),  # kg m^2
    "front_roll_stiffness": (0.0, 1.0e6),  # N m/rad (0: no anti-roll bar)
    "rear_roll_stiffness": (0.0, 1.0e6),  # N m/rad
    "coherence_wavenumber": (1e-3, 10.0),  # cycles/m
    "delay_band_hz": (1.0, 500.0),  # Hz
    "delay_tolerance": (1e-9, 0.1),  # - (absolute error of the delay's frequency response)
    "max_pade_order": (1, 36),  # - (the Pade denominator's roots are reliable up to ~36)
}

TRACK_RELATIONS = ("independent", "identical", "coherent")


def _check_bounded(obj: object, name: str) -> None:
    """ValueError naming ``Class.name`` and the value unless it lies in ``FULL_CAR_BOUNDS[name]``."""
    lo, hi = FULL_CAR_BOUNDS[name]
    value = getattr(obj, name)
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not (ok and lo <= value <= hi):
        raise ValueError(
            f"{type(obj).__name__}.{name} must lie in [{lo:g}, {hi:g}] (the plausible range of a road car), "
            f"got {value!r}"
        )


@dataclass(frozen=True)
class FullCarParams:
    """Rigid-body full car on four Table I corners (ISO 8855 axes: x forward, y left, z up).

    Attributes
    ----------
    corner : QuarterCarParams
        Spring k [N/m], damper c [N s/m], tyre k_t [N/m] and unsprung mass m [kg] of every
        corner (Table I); its ``sprung_mass`` [kg] is a quarter of the body mass, so the
        body mass is M_s = 4 M = 1240 kg and the unsprung total 4 m = 160 kg.
    wheelbase : float
        L [m] (2.6: a compact sports car; the paper gives none).
    front_weight_fraction : float
        f, share of the sprung weight on the front axle [-] (0.5: puts Table I's corner
        load M = 310 kg at all four corners).
    track_front, track_rear : float
        Track widths t_f, t_r [m] (1.55 both: a compact car's).
    pitch_inertia : float
        I_y, body pitch inertia about the CG [kg m^2] (2300: dynamic index I_y / (M_s a b)
        = 1.10 at the defaults, inside the 0.9-1.2 of road cars; 1 decouples front and rear).
    roll_inertia : float
        I_x, body roll inertia about the CG [kg m^2] (500: I_x / (M_s (t/2)^2) = 0.67, a
        radius of gyration of 0.64 m, typical of a saloon's sprung mass).
    front_roll_stiffness, rear_roll_stiffness : float
        Anti-roll bar roll stiffness K_f, K_r [N m/rad] added to the axle's springs (0: no
        bars, as the paper's quarter car has none).
    """

    corner: QuarterCarParams = field(default_factory=QuarterCarParams)
    wheelbase: float = 2.6  # m
    front_weight_fraction: float = 0.5  # -
    track_front: float = 1.55  # m
    track_rear: float = 1.55  # m
    pitch_inertia: float = 2300.0  # kg m^2
    roll_inertia: float = 500.0  # kg m^2
    front_roll_stiffness: float = 0.0  # N m/rad
    rear_roll_stiffness: float = 0.0  # N m/rad

    def __post_init__(self) -> None:
        if not isinstance(self.corner, QuarterCarParams):
            raise ValueError(f"FullCarParams.corner must be a QuarterCarParams, got {self.corner!r}")
        for name in ("wheelbase", "front_weight_fraction", "track_front", "track_rear", "pitch_inertia",
                     "roll_inertia", "front_roll_stiffness", "rear_roll_stiffness"):
            _check_bounded(self, name)

    @property
    def sprung_mass(self) -> float:
        """M_s = 4 M, body (sprung) mass [kg]."""
        return 4.0 * self.corner.sprung_mass

    @property
    def a(self) -> float:
        """a = (1 - f) L, distance from the CG forward to the front axle [m]."""
        return (1.0 - self.front_weight_fraction) * self.wheelbase

    @property
    def b(self) -> float:
        """b = f L, distance from the CG back to the rear axle [m]."""
        return self.front_weight_fraction * self.wheelbase

    @property
    def corner_sprung_masses(self) -> tuple[float, float, float, float]:
        """Static sprung load of each corner FL, FR, RL, RR [kg]: M_s f / 2 front, M_s (1 - f) / 2 rear."""
        front = 0.5 * self.sprung_mass * self.front_weight_fraction
        rear = 0.5 * self.sprung_mass * (1.0 - self.front_weight_fraction)
        return (front, front, rear, rear)

    @property
    def corner_x(self) -> tuple[float, float, float, float]:
        """Longitudinal position of each corner from the CG [m] (+a front, -b rear)."""
        return (self.a, self.a, -self.b, -self.b)

    @property
    def corner_y(self) -> tuple[float, float, float, float]:
        """Lateral position of each corner from the CG [m] (+t/2 left, -t/2 right)."""
        hf, hr = 0.5 * self.track_front, 0.5 * self.track_rear
        return (hf, -hf, hr, -hr)

    @property
    def pitch_dynamic_index(self) -> float:
        """I_y / (M_s a b) [-]; 1 decouples the front and rear axles."""
        return self.pitch_inertia / (self.sprung_mass * self.a * self.b)

    @property
    def roll_dynamic_index(self) -> float:
        """I_x / (M_s t_f t_r / 4) [-]; 1 (with t_f = t_r) decouples left and right in roll."""
        return self.roll_inertia / (self.sprung_mass * 0.25 * self.track_front * self.track_rear)

    def decoupled(self) -> FullCarParams:
        """The same car with I_y = M_s a b, I_x = M_s (t/2)^2 (t_r = t_f) and no anti-roll bars.

        With ``front_weight_fraction`` 0.5 every heave, pitch and roll corner pattern then moves
        each corner like Table I's quarter car (``docs/full_car.md``, "Decoupling").
        """
        import dataclasses

        m_s, t = self.sprung_mass, self.track_front
        return dataclasses.replace(
            self, track_rear=t, pitch_inertia=m_s * self.a * self.b, roll_inertia=m_s * 0.25 * t * t,
            front_roll_stiffness=0.0, rear_roll_stiffness=0.0,
        )

    def corner_quarter_car(self, i: int) -> QuarterCarParams:
        """Table I's quarter car with corner ``i``'s static sprung load (0-3: FL, FR, RL, RR)."""
        import dataclasses

        return dataclasses.replace(self.corner, sprung_mass=self.corner_sprung_masses[i])


@dataclass(frozen=True)
class TwoTrackRoadParams:
    """The left and right tracks of the road and the rear wheels' delay.

    Each track is the eq. (6) process (spatial pole ``alpha_r`` of :class:`aero_env.params.RoadParams`,
    variance sigma^2); the rear wheels meet the front wheels' tracks a wheelbase later.

    Attributes
    ----------
    track_relation : str
        ``"coherent"`` (default): left = common + differential, right = common - differential,
        with coherence gamma(n) = 1 / (1 + (n / n_c)^2) between the tracks (``docs/full_car.md``);
        ``"independent"``: two independent eq. (6) tracks; ``"identical"``: one track under both
        sides (a crowned, perfectly two-dimensional road: no roll input).
    coherence_wavenumber : float
        n_c [cycles/m], where the coherence is 1/2 (0.2: a 5 m wavelength, about three track
        widths; long waves are common to both tracks, short ones are not).
    delay_band_hz : float
        Band [Hz] in which the Pade delay must meet ``delay_tolerance`` (30: 1.5 times the reward's
        20 Hz band, above the 13 Hz wheel hop).
    delay_tolerance : float
        Largest |P(j w) - exp(-j w tau)| allowed in the band [-] (1e-3).
    pade_order : int or None
        The delay's Pade order [-]; None (default): the smallest that meets ``delay_tolerance`` at the
        speed.  A batch of cars at several speeds (randomisation, ``conditions=``) fixes it to the
        lowest speed's (the longest delay), so that every car has the same states.
    max_pade_order : int
        Largest Pade order tried [-]; a delay that needs more raises ValueError (lower the speed's
        delay, the band or the tolerance).
    """

    track_relation: str = "coherent"
    coherence_wavenumber: float = 0.2  # cycles/m
    delay_band_hz: float = 30.0  # Hz
    delay_tolerance: float = 1e-3  # -
    max_pade_order: int = 32  # -
    pade_order: int | None = None  # -

    def __post_init__(self) -> None:
        if self.track_relation not in TRACK_RELATIONS:
            raise ValueError(
                f"TwoTrackRoadParams.track_relation must be one of {TRACK_RELATIONS}, got {self.track_relation!r}"
            )
        for name in ("coherence_wavenumber", "delay_band_hz", "delay_tolerance"):
            _check_bounded(self, name)
        if not isinstance(self.max_pade_order, int) or isinstance(self.max_pade_order, bool):
            raise ValueError(f"TwoTrackRoadParams.max_pade_order must be an int, got {self.max_pade_order!r}")
        _check_bounded(self, "max_pade_order")
        if self.pade_order is not None:
            if not isinstance(self.pade_order, int) or isinstance(self.pade_order, bool) or not (
                    1 <= self.pade_order <= self.max_pade_order):
                raise ValueError(f"TwoTrackRoadParams.pade_order must be None or an int in [1, max_pade_order = "
                                 f"{self.max_pade_order}], got {self.pade_order!r}")


__all__ = ["CORNERS", "FULL_CAR_BOUNDS", "TRACK_RELATIONS", "FullCarParams", "TwoTrackRoadParams"]
