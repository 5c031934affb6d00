"""Policy names across the layers: the classical baselines, the shipped agents, agent references.

The one place that knows both :mod:`baselines` and :mod:`agents` (neither imports the other).

* a name of :func:`baselines.policies.known_policies` (``passive``, ``lqg``, ...) builds that
  baseline, for the environment's control rate when it is rate-specific;
* ``ppo`` / ``sac`` / ``td3`` / ``ppo-generalist`` / ``ppo-fullcar`` (:data:`agents.zoo.SHIPPED_NAMES`) load the
  shipped agent (its weights-only files);
* an existing path loads that agent with the one agent loader of every command,
  :func:`agents.weights_only.load_agent`: a weights-only agent (``NAME.json`` +
  ``NAME.safetensors``, or a directory holding ``policy.json``) by default; SB3 pickles (a run
  directory, a model directory, a ``.zip``, ``vecnormalize.pkl``) only with ``trust_pickle``
  (``--trust-pickle``), else refused before any file is opened.
"""

from __future__ import annotations

from aero_env.policy import Policy
from baselines import policies as classical


def for_env(policy: Policy, env_id: str | None, name: str | None = None) -> Policy:
    """``policy`` for the environment ``env_id``; ``None`` keeps the policy's own environment.

    On ``AeroFullCar-v0`` a classical name with a design on the full car
    (:data:`baselines.policies.FULL_CAR_DESIGNS`: ``lqg`` -> ``lqg-fullcar``) is that design, built for
    the policy's control rate; any other quarter-car airfoil policy runs at every corner on that
    corner's sensors (:class:`aero_env.policy.PerCorner`, the paper's decentralised use; the quarter
    car's ``lqg`` so is ``lqg-per-corner``)."""
    from aero_env import ENV_ID, FULL_CAR_ENV_ID
    from aero_env.policy import PerCorner

    if env_id is None or env_id == policy.env_id:
        return policy
    if env_id == FULL_CAR_ENV_ID and policy.env_id == ENV_ID:
        full = classical.FULL_CAR_DESIGNS.get(name) if name in classical.POLICIES else None
        if full is not None:
            return classical.make_policy(full, **classical.policy_kwargs_for(full, policy.control_hz))
        return PerCorner(policy)
    raise ValueError(f"policy {name or policy.name!r} acts on {policy.env_id}, not on {env_id}")


def full_car_design(name: str) -> str | None:
    """The full-car design a quarter-car policy name stands for on ``AeroFullCar-v0`` (``lqg`` ->
    ``lqg-fullcar``), or None (it runs at every corner)."""
    return classical.FULL_CAR_DESIGNS.get(name) if name in classical.POLICIES else None


def adaptation(policy_env_id: str, observation: str, env_id: str) -> str | None:
    """How a policy acting on ``policy_env_id`` with ``observation`` runs on ``env_id`` without building
    it: ``"native"`` (its own environment), ``"per corner"`` (:func:`for_env` wraps it in
    :class:`aero_env.policy.PerCorner`), or None (:func:`for_env` would refuse it)."""
    from aero_env import ENV_ID, FULL_CAR_ENV_ID

    if policy_env_id == env_id:
        return "native"
    if env_id == FULL_CAR_ENV_ID and policy_env_id == ENV_ID and observation == "sensors":
        return "per corner"
    return None


def known_policies() -> list[str]:
    """The classical policy names (agents are named by :data:`agents.zoo.SHIPPED_NAMES` or a path)."""
    return classical.known_policies()


def make_policy(name: str, control_hz: float | None = None, device: str = "cpu",
                trust_pickle: bool = False) -> Policy:
    """The policy called ``name``, built for ``control_hz`` when it is rate-specific.

    Parameters
    ----------
    name : str
        A classical policy name, a shipped agent name or a path to an agent (see the module).
    control_hz : float, optional
        The environment's control rate; rate-specific baselines are designed for it
        (default: their own default rate).
    device : str
        Unused (learned agents run their weights-only actor on the CPU); kept for compatibility.
    trust_pickle : bool
        Also load SB3 pickles (``model.zip``, ``vecnormalize.pkl``): they can run code.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the known ones) or an agent that cannot be loaded
        (:class:`agents.weights_only.UnsafeAgentFile` for a pickle without ``trust_pickle``).
    """
    if name in classical.POLICIES:
        return classical.make_policy(name, **classical.policy_kwargs_for(name, control_hz))
    from agents.weights_only import load_agent
    from agents.zoo import SHIPPED_NAMES, is_agent_reference

    if is_agent_reference(name):
        return load_agent(name, trust_pickle=trust_pickle)
    raise ValueError(f"unknown policy {name!r}; known policies: {', '.join(known_policies())}; "
                     f"agents: {', '.join(SHIPPED_NAMES)} or a run directory / model path")
