"""Learning-rate schedules that are functions of the run's env-step count (``aero-bench.learning_rate_floor``).

SB3 calls a schedule with ``progress_remaining = 1 - t / total`` (``t`` env steps so far, ``total`` the
step count the current ``learn`` call trains to, resumed steps included).  :class:`FloorSchedule` turns
that back into ``t``, so the rate is the same function of the step count in a fresh and a resumed run.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FloorSchedule:
    """Linear from ``start`` to ``floor`` over the first ``steps`` env steps, then ``floor`` (never 0).

    Attributes
    ----------
    start, floor : float
        Learning rate at step 0 and from step ``steps`` on; ``start >= floor > 0``.
    steps : int
        Env steps of the linear part (>= 1).
    total : int
        Env steps the ``learn`` call trains to (SB3's ``_total_timesteps``): maps progress to steps.
    """

    start: float
    floor: float
    steps: int
    total: int

    def __post_init__(self) -> None:
        if not self.start >= self.floor > 0.0:
            raise ValueError(f"FloorSchedule: need start >= floor > 0, got start={self.start!r}, floor={self.floor!r}")
        for name in ("steps", "total"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"FloorSchedule: {name} must be >= 1, got {getattr(self, name)!r}")

    def at_step(self, t: float) -> float:
        """The learning rate after ``t`` env steps."""
        return self.start + min(1.0, max(0.0, t) / self.steps) * (self.floor - self.start)

    def __call__(self, progress_remaining: float) -> float:
        return self.at_step((1.0 - float(progress_remaining)) * self.total)
