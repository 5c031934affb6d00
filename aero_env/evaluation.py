"""One evaluator for every policy: batched over road seeds on the native vector env."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from aero_env.actuators import env_kwargs_for_env_id
from aero_env.config import make_config
from aero_env.policy import Policy, PrivilegedPolicy, as_policy
from aero_env.stats import t_halfwidth
from aero_env.vector_env import AeroQuarterCarVectorEnv

SUMMARY_KEYS = (
    "road_holding_improvement_pct", "comfort_improvement_pct", "J_RH", "J_C", "power_rms_w",
    "tire_deflection_rms_m", "passive_tire_deflection_rms_m", "chassis_accel_rms_mps2",
    "passive_chassis_accel_rms_mps2", "road_height_rms_m", "alpha_saturation_fraction",
    "wheel_liftoff_fraction", "mean_reward",
)

#: The full car's corners, in the order of its actions and of its ``<corner>_`` metric keys.
CORNERS = ("fl", "fr", "rl", "rr")
#: Per-episode means over the corners of the full car (``corner_mean_<key>``, :func:`add_corner_means`).
CORNER_MEAN_KEYS = ("J_RH", "road_holding_improvement_pct", "J_C", "comfort_improvement_pct")


def evaluate_policy(
    policy: Any,
    seeds: Iterable[int],
    env_kwargs: dict[str, Any] | None = None,
    policy_name: str | None = None,
) -> list[dict[str, Any]]:
    """Run one episode per road seed, all seeds at once, and return per-episode records.

    Parameters
    ----------
    policy : aero_env.policy.Policy
        Any controller; an object with only ``predict`` (e.g. a stable-baselines3 model) is
        adapted by :func:`aero_env.policy.as_policy`.  Its ``observation_set``, ``env_id``,
        ``env_kwargs()``, ``check_config`` and ``reseed`` are applied.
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
    policy = as_policy(policy)
    env_kwargs = dict(env_kwargs or {})
    # the policy's observation set, unless the caller chose one
    env_kwargs.setdefault("observation", policy.observation_set)
    env, config = _make_vector_env(policy, env_kwargs, len(seeds))
    try:
        policy.check_config(config)  # e.g. refuses a controller discretised for another rate
        metrics, total, steps = run_episodes(policy, env, seeds)
    finally:
        env.close()
    name = policy_name or policy.name
    records = []
    for i, seed in enumerate(seeds):
        rec: dict[str, Any] = {"policy": name, "seed": seed}
        for k, v in metrics.items():
            rec[k] = float(v[i])
        rec["mean_reward"] = float(total[i] / steps)
        rec["env_id"] = policy.env_id
        rec["iri"] = config.road.iri if config.road.model == "shaped" else None
        rec["road_model"] = config.road.model
        rec["metric_convention"] = config.metric_convention
        records.append(rec)
    return records


def _make_vector_env(policy: Policy, env_kwargs: dict[str, Any], n: int) -> tuple[Any, Any]:
    """(vector env, its config) of ``policy.env_id`` for ``n`` cars (the policy's own keywords first)."""
    try:
        vehicle = env_kwargs_for_env_id(policy.env_id)
    except ValueError as exc:
        raise ValueError(f"policy {policy.name!r}: {exc}") from None
    config = make_config(**{**policy.env_kwargs(), **vehicle, **env_kwargs})
    # the paper's Welch indexes (the vector env's own default is the streaming estimate)
    return AeroQuarterCarVectorEnv(num_envs=n, config=config, metrics="welch"), config


def run_episodes(policy: Any, env: Any, seeds: list[int]) -> tuple[dict[str, np.ndarray], np.ndarray, int]:
    """One episode per car of the vector ``env`` (car i reset with ``seeds[i]``) under ``policy``.

    Returns the episode-end ``info["metrics"]`` (one array entry per car), each car's summed
    reward and the number of steps.  The policy is reset and reseeded with ``seeds[0]``; a
    :class:`aero_env.policy.PrivilegedPolicy` (only) then receives the batch's realised road
    (:func:`aero_env.privileged.road_preview`).
    """
    policy = as_policy(policy)
    policy.reset()
    policy.reseed(seeds[0])
    n = len(seeds)
    obs, _ = env.reset(seed=seeds)
    if isinstance(policy, PrivilegedPolicy):
        from aero_env.privileged import road_preview

        policy.receive_road(road_preview(env.core))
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
    """Mean over episodes of each summary metric and the half-width of its 95 % Student-t interval."""
    out: dict[str, float] = {"episodes": float(len(records))}
    for k in SUMMARY_KEYS:
        vals = np.array([r[k] for r in records if r.get(k) is not None], dtype=float)
        if vals.size == 0:
            continue
        out[k] = float(vals.mean())
        out[k + "_ci95"] = t_halfwidth(vals) if vals.size > 1 else float("nan")  # (Student's t, n - 1 dof)
    return out


def add_corner_means(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The full car's records with ``corner_mean_<key>`` (mean over ``fl/fr/rl/rr_<key>``) for
    each of :data:`CORNER_MEAN_KEYS` (records without the corner keys are returned unchanged)."""
    for r in records:
        for k in CORNER_MEAN_KEYS:
            vals = [r.get(f"{c}_{k}") for c in CORNERS]
            if all(isinstance(v, (int, float)) for v in vals):
                r[f"corner_mean_{k}"] = float(sum(vals) / len(vals))
    return records


def summarize_corners(records: list[dict[str, Any]]) -> dict[str, float]:
    """:func:`summarize` plus the mean and 95 % half-width (Student's t) of each ``corner_mean_<key>``
    and of each corner's ``<corner>_<key>`` (full car; :data:`CORNER_MEAN_KEYS`)."""
    out = summarize(records)
    keys = [f"corner_mean_{k}" for k in CORNER_MEAN_KEYS] + [f"{c}_{k}" for c in CORNERS for k in CORNER_MEAN_KEYS]
    for key in keys:
        vals = np.array([r[key] for r in records if isinstance(r.get(key), (int, float))], dtype=float)
        if vals.size:
            out[key] = float(vals.mean())
            out[key + "_ci95"] = t_halfwidth(vals) if vals.size > 1 else float("nan")
    return out
