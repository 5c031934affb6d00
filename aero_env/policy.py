"""The controller interface: everything the evaluator asks of a policy, declared in one place.

Every policy (classical baseline, learned agent, a user's controller) is a :class:`Policy`.
:func:`aero_env.evaluation.evaluate_policy` reads these attributes and calls these methods
directly; nothing is probed by name.  The call is stable-baselines3's::

    action, state = policy.predict(observation, state=None, episode_start=None, deterministic=True)

for one observation ``(d,)`` or a batch ``(N, d)``; the action is normalised to ``[-1, 1]``.

An object that only has ``predict`` (e.g. a raw stable-baselines3 model) is adapted by
:func:`as_policy` with the defaults below (sensors observation, the airfoil environment, any
control rate).
"""

from __future__ import annotations

import abc
from typing import Any

from aero_env import ENV_ID


class Policy(abc.ABC):
    """Base class of every controller evaluated on ``AeroQuarterCar-v0`` and its variants.

    Subclasses implement :meth:`predict`; the attributes and the other methods have defaults
    that suit a stateless airfoil controller reading the sensors at any rate.

    Attributes
    ----------
    name : str
        Label of the policy in records and tables (default ``"policy"``).
    env_id : str
        The environment the policy acts on: ``"AeroQuarterCar-v0"`` (default, the airfoil) or
        ``"AeroQuarterCarDamper-v0"`` (the semi-active damper variant).
    observation_set : str
        The observation the policy reads: ``"sensors"`` (default) or ``"full_state"``.  The
        evaluator builds the environment with it unless told otherwise.
    control_hz : float or None
        The control rate the policy was designed or discretised for; ``None`` (default) for a
        policy that works at any rate.
    rate_specific : bool
        True if the policy must be rebuilt for another control rate (its constructor then takes
        ``control_hz``); default False.
    realisable : bool
        False for a reference that needs what a car cannot measure (the road height, the future
        road): the leaderboard shows it marked and leaves it out of the ranking; default True.
    """

    name: str = "policy"
    env_id: str = ENV_ID
    observation_set: str = "sensors"
    control_hz: float | None = None
    rate_specific: bool = False
    realisable: bool = True

    @abc.abstractmethod
    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Any, Any]:
        """The action for ``observation`` (stable-baselines3's signature).

        Parameters
        ----------
        observation : array_like, shape (d,) or (N, d)
            One observation or a batch (one row per car).
        state : object, optional
            The policy's recurrent state returned by the previous call (``None`` at the start).
        episode_start : array_like of bool, shape (N,), optional
            True for the cars whose episode starts with this observation (their state is reset).
        deterministic : bool
            Whether to return the deterministic action (the evaluator always passes True).

        Returns
        -------
        action : ndarray, shape (1,) or (N, 1)
            Normalised command(s) in ``[-1, 1]``.
        state : object
            The state to pass to the next call.
        """

    def reset(self) -> None:
        """Forget anything remembered between evaluations (default: nothing to forget).

        The per-episode state travels through ``predict``'s ``state``; this is for policies
        that keep more (caches, counters).  Called by the evaluator before each batch.
        """
        return None  # the default: nothing to do

    def reseed(self, seed: int | None) -> None:
        """Seed the policy's own randomness (default: it has none).

        The evaluator calls it with the first road seed of a batch, so a stochastic policy is
        reproducible per batch.
        """
        return None  # the default: nothing to do

    def check_config(self, config: Any) -> None:
        """Refuse an environment the policy cannot act on (default: accept every one).

        Parameters
        ----------
        config : aero_env.config.EnvConfig or aero_env.semi_active.DamperEnvConfig
            The resolved configuration of the environment about to be run.

        Raises
        ------
        ValueError
            With a message naming the mismatch (rate, observation set, actuator ...).
        """
        return None  # the default: nothing to do

    def env_kwargs(self) -> dict[str, Any]:
        """Environment keywords the policy needs beyond the caller's (default: none).

        E.g. a damper policy's damper range; the caller's keywords take precedence.
        """
        return {}


class PrivilegedPolicy(Policy):
    """A policy that is given the realised road of its episodes before they are driven: not realisable.

    The one evaluator (:func:`aero_env.evaluation.run_episodes`) calls :meth:`receive_road` with the
    :class:`aero_env.privileged.RoadPreview` of the batch right after the reset, and only for
    instances of this class: an ordinary policy never receives it (and a wrapper around a privileged
    policy is not one: the privileged policy then has no road and says so).
    """

    realisable = False

    @abc.abstractmethod
    def receive_road(self, preview: Any) -> None:
        """Take the realised road of the batch about to be driven (:class:`aero_env.privileged.RoadPreview`)."""


class PredictOnlyPolicy(Policy):
    """Adapter giving an object with only ``predict`` (a raw SB3 model, a test stub) the interface.

    Parameters
    ----------
    model : object
        Anything with ``predict(observation, state=None, episode_start=None, deterministic=True)``.
    name : str, optional
        Label (default: the class name of ``model``).
    """

    def __init__(self, model: Any, name: str | None = None) -> None:
        self.model = model
        self.name = name or type(model).__name__

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        return self.model.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)


class PolicyWrapper(Policy):
    """A policy around another one: its attributes copied, ``reset``, ``reseed``, ``check_config`` and
    ``env_kwargs`` delegated; subclasses implement :meth:`predict` (and may override the rest)."""

    def __init__(self, policy: Any) -> None:
        self.policy = as_policy(policy)
        p = self.policy
        self.name, self.env_id, self.observation_set = p.name, p.env_id, p.observation_set
        self.control_hz, self.rate_specific, self.realisable = p.control_hz, p.rate_specific, p.realisable

    def reset(self) -> None:
        self.policy.reset()

    def reseed(self, seed: int | None) -> None:
        self.policy.reseed(seed)

    def check_config(self, config: Any) -> None:
        self.policy.check_config(config)

    def env_kwargs(self) -> dict[str, Any]:
        return self.policy.env_kwargs()


class PerCorner(PolicyWrapper):
    """A one-corner policy at every corner of ``AeroFullCar-v0``, each on its own corner's sensors
    (the paper's decentralised use of the quarter-car controller, Sec. IV).

    Corner c's controller reads observation entries ``c d .. (c + 1) d - 1`` (d the quarter car's
    sensor count: ``fl_*`` first, then ``fr_*``, ``rl_*``, ``rr_*``) and sets action c; the body's
    entries are not read.  Each corner keeps its own recurrent state.

    Parameters
    ----------
    policy : Policy
        A quarter-car policy on the sensors (one action).
    corners : int
        Number of corners (4).
    """

    def __init__(self, policy: Any, corners: int = 4) -> None:
        from aero_env.observation import SENSOR_NAMES

        super().__init__(policy)
        if self.policy.observation_set != "sensors":
            raise ValueError(f"PerCorner needs a policy on the 'sensors' observation, got "
                             f"{self.policy.observation_set!r}")
        self.corners = int(corners)
        self.d = len(SENSOR_NAMES)
        self.name = f"{self.policy.name} (per corner)"
        self.env_id = "AeroFullCar-v0"

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        import numpy as np

        obs = np.asarray(observation)
        single = obs.ndim == 1
        batch = obs[None, :] if single else obs
        states = state if isinstance(state, tuple) and len(state) == self.corners else (None,) * self.corners
        actions, new = [], []
        for c in range(self.corners):
            a, s = self.policy.predict(batch[:, c * self.d:(c + 1) * self.d], states[c], episode_start,
                                       deterministic)
            actions.append(np.asarray(a, dtype=np.float32).reshape(batch.shape[0]))
            new.append(s)
        out = np.stack(actions, axis=1)
        return (out[0] if single else out), tuple(new)


def as_policy(obj: Any) -> Policy:
    """``obj`` itself if it is a :class:`Policy`, else a :class:`PredictOnlyPolicy` around it.

    Raises
    ------
    TypeError
        If ``obj`` has no callable ``predict``.
    """
    if isinstance(obj, Policy):
        return obj
    if not callable(getattr(obj, "predict", None)):
        raise TypeError(f"a policy needs predict(observation, state, episode_start, deterministic); "
                        f"got {type(obj).__name__}")
    return PredictOnlyPolicy(obj)
