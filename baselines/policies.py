"""The classical reference policies and their registry (``make_policy(name)``).

Every policy implements the controller interface :class:`aero_env.policy.Policy` (SB3's
``predict`` plus the attributes the evaluator reads).  :class:`ClassicalPolicy` adds the batch
handling the baselines share.  Learned agents are not known here: the benchmark application
(:mod:`aero_bench.registry`) resolves names across the baselines and the agents.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from aero_env.arrays import one_blas_thread
from aero_env.policy import Policy


class ClassicalPolicy(Policy):
    """Base class of the classical policies: batch handling around ``_act`` (stateless by default).

    Attributes
    ----------
    uses : tuple of str
        The observation entries the policy reads (documentation, checked by the tests).
    """

    uses: tuple[str, ...] = ()

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """See :meth:`aero_env.policy.Policy.predict`: one observation or a batch, float32 actions (N, 1)."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None, :] if single else obs
        actions, state = self._act(batch, state, episode_start)
        actions = np.asarray(actions, dtype=np.float32).reshape(batch.shape[0], 1)
        return (actions[0] if single else actions), state

    def _act(self, obs: np.ndarray, state: Any, episode_start: Any):
        """(actions (N, 1), new state) for a batch of observations (N, d); implemented by each policy."""
        raise NotImplementedError

    @staticmethod
    def _controller_state(state: Any, n: int, order: int, episode_start: Any) -> np.ndarray:
        """A linear controller's state (n, order) for this step: a fresh copy of ``state``
        (zeros when it is missing or of another shape), zeroed for the cars whose episode
        starts (``episode_start``: one flag per car, or one for all)."""
        if state is None or np.shape(state) != (n, order):
            x = np.zeros((n, order))
        else:
            x = np.array(state, dtype=float, copy=True)
        if episode_start is not None:
            reset = np.asarray(episode_start, dtype=bool).reshape(-1)
            if reset.size == 1 and n > 1:
                reset = np.repeat(reset, n)
            x[reset] = 0.0
        return x


class PassivePolicy(ClassicalPolicy):
    """alpha = 0: the passive car (the paper's nominal case)."""

    name = "passive"

    def _act(self, obs, state, episode_start):
        return np.zeros((obs.shape[0], 1)), state


class RandomPolicy(ClassicalPolicy):
    """Uniform random actions in [-1, 1], reproducible from ``seed``.

    A sanity floor: white-noise angle commands.
    """

    name = "random"

    def __init__(self, seed: int | None = 0) -> None:
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def reseed(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)

    def _act(self, obs, state, episode_start):
        return self.rng.uniform(-1.0, 1.0, size=(obs.shape[0], 1)), state


POLICIES = {"passive": PassivePolicy, "random": RandomPolicy}


class _LazyPolicyClass:
    """A registry entry that imports its class on first use (the classical baselines import
    this module for :class:`ClassicalPolicy`, so they cannot be imported here eagerly)."""

    def __init__(self, module: str, attr: str) -> None:
        self.module, self.attr = module, attr

    def resolve(self) -> type:
        import importlib

        return getattr(importlib.import_module(self.module), self.attr)

    def __call__(self, *args: Any, **kwargs: Any) -> Policy:
        return self.resolve()(*args, **kwargs)

    def __getattr__(self, name: str) -> Any:
        if name in ("module", "attr"):
            raise AttributeError(name)
        return getattr(self.resolve(), name)

    def __repr__(self) -> str:
        return f"<policy class {self.module}.{self.attr}>"


# the classical references of issue 3: H-infinity, LQ and semi-active (damper) policies
for _name, _module, _attr in (
    ("hinf-paper", "baselines.hinf", "HinfPaperPolicy"),
    ("hinf-wheelhop", "baselines.hinf", "HinfWheelhopPolicy"),
    ("hinf-comfort", "baselines.hinf", "HinfComfortPolicy"),
    ("hinf-comfort-fullcar", "baselines.hinf", "HinfComfortFullCarPolicy"),
    ("lqr", "baselines.lqg", "LQRPolicy"),
    ("lqg", "baselines.lqg", "LQGPolicy"),
    ("mpc", "baselines.mpc", "MPCPolicy"),
    ("clairvoyant", "baselines.clairvoyant", "ClairvoyantPolicy"),
    ("clairvoyant-fullcar", "baselines.clairvoyant_full_car", "FullCarClairvoyantPolicy"),
    ("lqg-fullcar", "baselines.lqg_full_car", "FullCarLQGPolicy"),
    ("lqg-per-corner", "baselines.lqg_full_car", "LQGPerCornerPolicy"),
    ("mpc-fullcar", "baselines.mpc_full_car", "FullCarMPCPolicy"),
    ("mpc-per-corner", "baselines.mpc_full_car", "MPCPerCornerPolicy"),
    ("lqg-preview", "baselines.lqg_preview", "FullCarPreviewLQGPolicy"),
    ("lqr-fullcar", "baselines.lqg_full_car", "FullStateLQRPolicy"),
    ("damper-passive", "baselines.semi_active", "PassiveDamperPolicy"),
    ("sky-hook", "baselines.semi_active", "SkyHookPolicy"),
    ("ground-hook", "baselines.semi_active", "GroundHookPolicy"),
):
    POLICIES.setdefault(_name, _LazyPolicyClass(_module, _attr))


#: References a leaderboard suite runs only when it lists them (its ``references``: suite v3) or when asked for
#: by name (``--policy``): their cost (an OSQP solve per car and step) and, for the clairvoyant, its privilege
#: keep them out of the suites that predate them (suites v1 and v2 stay as they were; so for ``hinf-comfort``).
#: ``mpc-fullcar``, ``clairvoyant-fullcar`` and ``hinf-comfort-fullcar`` are suite v3's ``mpc``, ``clairvoyant`` and
#: ``hinf-comfort`` rows on the full car (:data:`FULL_CAR_DESIGNS`), not rows of their own; ``mpc-per-corner`` (what
#: suite v3's full-car ``mpc`` row ran before ``mpc-fullcar``) only when asked for by name.
SUITE_OPT_IN = ("mpc", "clairvoyant", "hinf-comfort", "mpc-fullcar", "mpc-per-corner", "clairvoyant-fullcar",
                "hinf-comfort-fullcar")

#: Names whose design on ``AeroFullCar-v0`` is another policy: ``lqg`` there is the LQG designed on the
#: full car (``lqg-fullcar``); the quarter car's ``lqg`` at every corner is ``lqg-per-corner``.  ``mpc`` there is
#: the centralised MPC on ``lqg-fullcar``'s estimate (``mpc-fullcar``); the quarter car's ``mpc`` at every corner
#: is ``mpc-per-corner``.
#: ``clairvoyant`` there is the full car's centralised ceiling (``clairvoyant-fullcar``; the quarter car's
#: reads the true state, so it has no per-corner form); ``hinf-comfort`` there is the same H-infinity
#: synthesis at the full car's comfort gain, at every corner (``hinf-comfort-fullcar``,
#: :data:`baselines.hinf.COMFORT_GAIN_FULL_CAR`).
FULL_CAR_DESIGNS = {"lqg": "lqg-fullcar", "mpc": "mpc-fullcar", "clairvoyant": "clairvoyant-fullcar",
                    "hinf-comfort": "hinf-comfort-fullcar"}


def policy_kwargs_for(name: str, control_hz: float | None = None) -> dict[str, Any]:
    """Constructor keywords that adapt policy ``name`` to an environment's control rate.

    Controllers designed or discretised for one rate (``control_hz`` attribute) are built
    for ``control_hz``; other policies get no keywords.
    """
    cls = POLICIES.get(name)
    if cls is None or control_hz is None or not cls.rate_specific:
        return {}
    return {"control_hz": float(control_hz)}


def known_policies() -> list[str]:
    """Names accepted by :func:`make_policy`."""
    return sorted(POLICIES)


def make_policy(name: str, **kwargs: Any) -> ClassicalPolicy:
    """A classical policy by name, designed on one BLAS thread; an unknown name lists the known ones."""
    try:
        cls = POLICIES[name]
    except KeyError:
        raise ValueError(f"unknown policy {name!r}; known policies: {', '.join(known_policies())}") from None
    return one_blas_thread(cls)(**kwargs)  # a design's bits do not depend on the BLAS thread count
