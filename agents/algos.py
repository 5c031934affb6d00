"""The stable-baselines3 algorithms behind ``--algo``."""

from __future__ import annotations

OFF_POLICY = ("sac", "td3")


def algo_class(algo: str):
    """The SB3 class of ``algo`` ("ppo", "sac", "td3")."""
    from stable_baselines3 import PPO, SAC, TD3

    classes = {"ppo": PPO, "sac": SAC, "td3": TD3}
    try:
        return classes[algo]
    except KeyError:
        raise ValueError(f"algo must be one of {sorted(classes)}, got {algo!r}") from None
