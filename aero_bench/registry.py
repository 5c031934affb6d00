"""Policy names across the layers: the classical baselines, the shipped agents, agent references.

The one place that knows both :mod:`baselines` and :mod:`agents` (neither imports the other).

* a name of :func:`baselines.policies.known_policies` (``passive``, ``lqg``, ...) builds that
  baseline, for the environment's control rate when it is rate-specific;
* ``ppo`` / ``sac`` / ``td3`` (:data:`agents.zoo.SHIPPED`) load the shipped agent;
* an existing path (a run directory, a model directory, a ``.zip``) loads that agent
  (:func:`agents.zoo.load_agent`; this unpickles the SB3 model).
"""

from __future__ import annotations

from aero_env.policy import Policy
from baselines import policies as classical


def known_policies() -> list[str]:
    """The classical policy names (agents are named by :data:`agents.zoo.SHIPPED` or a path)."""
    return classical.known_policies()


def make_policy(name: str, control_hz: float | None = None, device: str = "cpu") -> Policy:
    """The policy called ``name``, built for ``control_hz`` when it is rate-specific.

    Parameters
    ----------
    name : str
        A classical policy name, a shipped agent name or a path to an agent (see the module).
    control_hz : float, optional
        The environment's control rate; rate-specific baselines are designed for it
        (default: their own default rate).
    device : str
        Torch device of a learned agent.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the known ones) or an agent that cannot be loaded.
    """
    if name in classical.POLICIES:
        return classical.make_policy(name, **classical.policy_kwargs_for(name, control_hz))
    from agents.zoo import SHIPPED, is_agent_reference, load_agent

    if is_agent_reference(name):
        return load_agent(name, device=device)
    raise ValueError(f"unknown policy {name!r}; known policies: {', '.join(known_policies())}; "
                     f"agents: {', '.join(SHIPPED)} or a run directory / model path")
