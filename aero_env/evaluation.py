"""One evaluator for every policy: batched over road seeds on the native vector env."""

from __future__ import annotations

import math
from typing import Any, Iterable

import numpy as np

from aero_env.config import make_config
from aero_env.vector_env import AeroQuarterCarVectorEnv

SUMMARY_KEYS = (
    "road_holding_improvement_pct", "comfort_improvement_pct", "J_RH", "J_C", "power_rms_w",
    "tire_deflection_rms_m", "passive_tire_deflection_rms_m", "chassis_accel_rms_mps2",
    "passive_chassis_accel_rms_mps2", "road_height_rms_m", "alpha_saturation_fraction",
    "wheel_liftoff_fraction", "mean_reward",
)


def evaluate_policy(
    policy: Any,
    seeds: Iterable[int],
    env_kwargs: dict[str, Any] | None = None,
    policy_name: str | None = None,
) -> list[dict[str, Any]]:
    """Run one episode per road seed, all seeds at once, and return per-episode records.

    Parameters
    ----------
    policy : object with ``predict(obs, state, episode_start, deterministic)``
        A classical policy or a stable-baselines3 model.
    seeds : iterable of int
        Road seeds; car i is reset with seed ``seeds[i]`` (as a single env would be).
    env_kwargs : dict
        Keyword arguments of the environment (condition, rates, duration ...).

    Returns
    -------
    list of dict
        One record per seed: ``policy``, ``seed``, the condition and ``info["metrics"]``,
        plus ``mean_reward``.
    """
    seeds = [int(s) for s in seeds]
    env_kwargs = dict(env_kwargs or {})
    # a policy may declare the observation set and the environment it needs (classical
    # baselines: ``observation_set``, ``env_id``, ``env_kwargs()``, ``check_config``)
    obs_set = getattr(policy, "observation_set", None)
    if isinstance(obs_set, str) and "observation" not in env_kwargs:
        env_kwargs["observation"] = obs_set
    env_id = getattr(policy, "env_id", None)
    extra = policy.env_kwargs() if hasattr(policy, "env_kwargs") else {}
    if env_id == "AeroQuarterCarDamper-v0":
        extra = {**extra, "actuator": "damper"}
    config = make_config(**{**extra, **env_kwargs})
    # the paper's Welch indexes (the vector env's own default is the streaming estimate)
    env = AeroQuarterCarVectorEnv(num_envs=len(seeds), config=config, metrics="welch")
    if hasattr(policy, "check_config"):
        policy.check_config(config)  # e.g. refuses a controller discretised for another rate
    metrics, total, steps = run_episodes(policy, env, seeds)
    name = policy_name or getattr(policy, "name", type(policy).__name__)
    records = []
    for i, seed in enumerate(seeds):
        rec: dict[str, Any] = {"policy": name, "seed": seed}
        for k, v in metrics.items():
            rec[k] = float(v[i])
        rec["mean_reward"] = float(total[i] / steps)
        rec["env_id"] = env_id or "AeroQuarterCar-v0"
        rec["iri"] = config.road.iri if config.road.model == "shaped" else None
        rec["road_model"] = config.road.model
        rec["metric_convention"] = config.metric_convention
        records.append(rec)
    env.close()
    return records


def run_episodes(policy: Any, env: Any, seeds: list[int]) -> tuple[dict[str, np.ndarray], np.ndarray, int]:
    """One episode per car of the vector ``env`` (car i reset with ``seeds[i]``) under ``policy``.

    Returns the episode-end ``info["metrics"]`` (one array entry per car), each car's summed
    reward and the number of steps.  A policy with ``reseed`` is reseeded with ``seeds[0]``.
    """
    if hasattr(policy, "reseed"):
        policy.reseed(seeds[0])
    n = len(seeds)
    obs, _ = env.reset(seed=seeds)
    state = None
    episode_start = np.ones(n, dtype=bool)
    total = np.zeros(n)
    steps = 0
    while True:
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(np.asarray(action).reshape(n, -1))
        total += reward
        steps += 1
        episode_start = terminated | truncated
        if episode_start.all():
            return info["metrics"], total, steps


def summarize(records: list[dict[str, Any]]) -> dict[str, float]:
    """Mean over episodes of each summary metric (and the 95 % normal half-width)."""
    out: dict[str, float] = {"episodes": float(len(records))}
    for k in SUMMARY_KEYS:
        vals = np.array([r[k] for r in records if r.get(k) is not None], dtype=float)
        if vals.size == 0:
            continue
        out[k] = float(vals.mean())
        out[k + "_ci95"] = float(1.96 * vals.std(ddof=1) / math.sqrt(vals.size)) if vals.size > 1 else float("nan")
    return out
