"""Semi-active suspension references of Fig. 4 (Corno et al.), on ``AeroQuarterCarDamper-v0``.

They act on the damper coefficient c in [c_min, c_max] (:class:`aero_env.semi_active.DamperParams`),
not on the airfoil, and are evaluated on the damper variant of the environment (``env_id``).

``damper-passive``
    A fixed coefficient ``c`` (default Table I's 2500 N s/m, i.e. the passive car; the Fig. 4
    passive-damper curve sweeps c over [c_min, c_max]).
``sky-hook``
    Two-state sky-hook (Karnopp): c = c_max when z_dot (z_dot - z_t_dot) > 0 (the damper can
    push the chassis towards an inertial "sky" damper), else c_min.
``ground-hook``
    Two-state ground-hook: c = c_max when -z_t_dot (z_dot - z_t_dot) > 0 (the damper can push
    the wheel towards a fictitious damper to the ground), else c_min.

Sky-hook and ground-hook read the absolute chassis and wheel velocities (``full_state``
entries 1 and 3, ``z_dot`` and ``z_t_dot``, multiplied back by their scales); on a car these
come from integrating the body and hub accelerometers.  They are stateless and rate-free.
The ``continuous`` variants (``gain`` [N s/m]) ask for the force -gain z_dot (sky-hook) or
-gain z_t_dot (ground-hook) and clip the coefficient that gives it to [c_min, c_max]: a
curve in the Fig. 4 plane as the gain varies.
"""

from __future__ import annotations

import numpy as np

from aero_env.semi_active import DAMPER_ENV_ID, DamperParams
from baselines.policies import ClassicalPolicy


class _DamperPolicy(ClassicalPolicy):
    env_id = DAMPER_ENV_ID

    def __init__(self, c_min: float | None = None, c_max: float | None = None) -> None:
        d = DamperParams()
        self.damper = DamperParams(c_min=d.c_min if c_min is None else float(c_min),
                                   c_max=d.c_max if c_max is None else float(c_max))

    def check_config(self, config) -> None:
        damper = getattr(config, "damper", None)
        if damper is None:
            raise ValueError(f"policy {self.name!r} acts on the damper: evaluate it on {DAMPER_ENV_ID}")
        if damper != self.damper:
            raise ValueError(f"policy {self.name!r} was built for {self.damper}, the environment has {damper}")
        if config.observation.kind != self.observation_set:
            raise ValueError(f"policy {self.name!r} needs observation={self.observation_set!r}, "
                             f"the environment gives {config.observation.kind!r}")

    def env_kwargs(self) -> dict:
        """Keyword arguments the damper environment needs for this policy."""
        return {"damper": {"c_min": self.damper.c_min, "c_max": self.damper.c_max}}


class PassiveDamperPolicy(_DamperPolicy):
    """``damper-passive``: fixed damper coefficient ``c`` [N s/m]."""

    name = "damper-passive"
    observation_set = "sensors"
    uses = ()

    def __init__(self, c: float = 2500.0, c_min: float | None = None, c_max: float | None = None) -> None:
        super().__init__(c_min, c_max)
        if not self.damper.c_min <= c <= self.damper.c_max:
            raise ValueError(f"c={c!r} outside the damper range [{self.damper.c_min}, {self.damper.c_max}]")
        self.c = float(c)

    def _act(self, obs, state, episode_start):
        return np.full((obs.shape[0], 1), float(self.damper.action(self.c))), state


class _HookPolicy(_DamperPolicy):
    observation_set = "full_state"
    uses = ("z_dot", "z_t_dot")

    def __init__(self, mode: str = "on-off", gain: float = 2500.0, c_min: float | None = None,
                 c_max: float | None = None) -> None:
        from aero_env.observation import observation_scales

        super().__init__(c_min, c_max)
        if mode not in ("on-off", "continuous"):
            raise ValueError(f"mode must be 'on-off' or 'continuous', got {mode!r}")
        self.mode = mode
        self.gain = float(gain)
        sc = observation_scales("full_state")
        self.s_zd, self.s_ztd = float(sc[1]), float(sc[3])

    def _reference(self, zd, ztd):
        raise NotImplementedError

    def _act(self, obs, state, episode_start):
        zd = obs[:, 1] * self.s_zd
        ztd = obs[:, 3] * self.s_ztd
        v = zd - ztd
        ref = self._reference(zd, ztd)  # absolute velocity the damper should oppose
        # force on the chassis of the damper: -c v; wanted (sky-hook): -gain zd
        if self.mode == "on-off":
            c = np.where(ref * v > 0.0, self.damper.c_max, self.damper.c_min)
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                c = np.where(ref * v > 0.0, self.gain * ref / np.where(v == 0.0, 1.0, v), self.damper.c_min)
            c = np.clip(c, self.damper.c_min, self.damper.c_max)
        return self.damper.action(c)[:, None], state


class SkyHookPolicy(_HookPolicy):
    """``sky-hook``: c_max when z_dot (z_dot - z_t_dot) > 0, else c_min."""

    name = "sky-hook"

    def _reference(self, zd, ztd):
        return zd


class GroundHookPolicy(_HookPolicy):
    """``ground-hook``: c_max when -z_t_dot (z_dot - z_t_dot) > 0, else c_min."""

    name = "ground-hook"

    def _reference(self, zd, ztd):
        # the force on the wheel is +c v; wanted -gain z_t_dot, i.e. c v = -gain ztd
        return -ztd
