"""Aggregation: suite-level and per-condition estimates of every policy, with bootstrap intervals."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from aero_env import ENV_ID

from aero_env.stats import iqm, stratified_bootstrap

from aero_bench.leaderboard.suite import Suite

N_BOOT = 2000

METRICS = ("road_holding_improvement_pct", "comfort_improvement_pct", "power_rms_w", "alpha_saturation_fraction",
           "corner_mean_road_holding_improvement_pct")
#: Estimated when every episode has it (the full car's mean over corners; :func:`runner.with_derived`).
OPTIONAL_METRICS = ("corner_mean_road_holding_improvement_pct",)


def _matrix(records: list[dict[str, Any]], policy: str, key: str, cond_ids: Sequence[str],
            seeds: Sequence[int]) -> np.ndarray:
    """``key`` of ``policy``'s records as a (conditions, seeds) array; NaN where missing."""
    idx = {(r["condition_id"], int(r["seed"])): r for r in records if r["policy"] == policy}
    m = np.full((len(cond_ids), len(seeds)), np.nan)
    for i, c in enumerate(cond_ids):
        for j, s in enumerate(seeds):
            r = idx.get((c, s))
            if r is not None and r.get(key) is not None:
                m[i, j] = float(r[key])
    return m


def _mean_est(m: np.ndarray, seed: int = 0) -> dict[str, float]:
    """The suite mean of ``m`` with its stratified bootstrap interval."""
    return stratified_bootstrap([m], lambda a: a.mean(axis=(-2, -1)), n_boot=N_BOOT, seed=seed)


def _score(rh: np.ndarray, ref_m: np.ndarray | None) -> tuple[dict[str, float], dict[str, float]]:
    """(score, score IQM) of a road-holding matrix: normalised by ``ref_m`` (paired), or raw when None."""
    if ref_m is not None:
        score = stratified_bootstrap(
            [rh, ref_m], lambda a, b: a.mean(axis=(-2, -1)) / b.mean(axis=(-2, -1)), n_boot=N_BOOT, seed=1)
        score_iqm = stratified_bootstrap(
            [rh, ref_m], lambda a, b: iqm(a / b.mean(axis=(-2, -1))[..., None, None], axis=(-2, -1)),
            n_boot=N_BOOT, seed=2)
        return score, score_iqm
    return _mean_est(rh), stratified_bootstrap([rh], lambda a: iqm(a, axis=(-2, -1)), n_boot=N_BOOT, seed=2)


def _per_condition(mats: dict[str, np.ndarray], cids: Sequence[str]) -> dict[str, dict[str, dict[str, float]]]:
    """Per condition: the mean of every metric over the seeds, with its bootstrap interval."""
    return {c: {k: stratified_bootstrap([mats[k][i:i + 1]], lambda a: a.mean(axis=(-2, -1)), n_boot=N_BOOT,
                                        seed=3 + i)
                for k in METRICS if not np.isnan(mats[k][i]).any()}
            for i, c in enumerate(cids)}


def _reference(records: list[dict[str, Any]], suite: Suite, policies: Sequence[str], seeds: Sequence[int],
               notes: list[str]) -> np.ndarray | None:
    """The reference policy's road-holding matrix if the score can be normalised by it, else None (with a note)."""
    ref = suite.reference_policy
    cids = [c.id for c in suite.conditions]
    ref_m = _matrix(records, ref, "road_holding_improvement_pct", cids, seeds) if ref in policies else None
    if ref_m is None:
        notes.append(f"reference policy {ref!r} is not on the leaderboard: the score is the raw road-holding "
                     f"improvement in % (not normalised)")
        return None
    if np.isnan(ref_m).any() or not ref_m.mean() > 0:
        notes.append(f"reference policy {ref!r} does not improve road holding on average here: the score is the "
                     f"raw road-holding improvement in % (not normalised)")
        return None
    return ref_m


#: The ceiling the "headroom captured" column is relative to (when it is on the leaderboard).
CEILING = "clairvoyant"
RH = "road_holding_improvement_pct"


def _headroom(rh: np.ndarray, ceiling: np.ndarray) -> tuple[dict[str, float], dict[int, dict[str, float]]]:
    """(overall, per condition index) headroom captured: mean RH(policy) / mean RH(ceiling), paired bootstrap
    (the same resampled roads for both)."""
    def ratio(a, b):
        return a.mean(axis=(-2, -1)) / b.mean(axis=(-2, -1))

    overall = stratified_bootstrap([rh, ceiling], ratio, n_boot=N_BOOT, seed=4)
    per = {i: stratified_bootstrap([rh[i:i + 1], ceiling[i:i + 1]], ratio, n_boot=N_BOOT, seed=5 + i)
           for i in range(rh.shape[0])}
    return overall, per


def _add_headroom(out: dict[str, Any], records, cids: Sequence[str], seeds: Sequence[int]) -> None:
    """Every policy's ``headroom`` (and per condition) when the ceiling :data:`CEILING` is present."""
    if CEILING not in out["policies"]:
        return
    ceiling = _matrix(records, CEILING, RH, cids, seeds)
    if not (ceiling.mean(axis=1) > 0).all():
        return
    out["headroom_policy"] = CEILING
    for p, s in out["policies"].items():
        overall, per = _headroom(_matrix(records, p, RH, cids, seeds), ceiling)
        s["headroom"] = overall
        for i, c in enumerate(cids):
            s["conditions"][c]["headroom"] = per[i]


def aggregate(records: list[dict[str, Any]], suite: Suite, policies: Sequence[str], seeds: Sequence[int],
              notes: list[str] | None = None, unrealisable: Sequence[str] = ()) -> dict[str, Any]:
    """Suite-level and per-condition estimates of every policy.

    Score (when the reference policy is present and improves road holding on average):
    ``mean_{c,s} RH(policy) / mean_{c,s} RH(reference)`` — passive = 0, reference = 1 — with a
    paired stratified bootstrap (the same resampled roads for both); its IQM is the IQM of the
    per-episode normalised improvements ``RH_{c,s}(policy) / mean RH(reference)``.  Otherwise
    the score is the raw suite-mean road-holding improvement in %.  A policy with a missing
    road-holding record is left out.  ``unrealisable`` policies (``lqr``, ``clairvoyant``) are marked
    (``realisable: False``) and not ranked (:func:`ranked`, :func:`not_realisable`).  With the ceiling
    :data:`CEILING` present, every policy has ``headroom`` (overall and per condition): its road-holding
    improvement over the ceiling's on the same roads.
    """
    notes = notes if notes is not None else []
    cids = [c.id for c in suite.conditions]
    ref_m = _reference(records, suite, policies, seeds, notes)
    out: dict[str, Any] = {"score_kind": "normalised" if ref_m is not None else "raw_rh_pct",
                           "reference_policy": suite.reference_policy, "policies": {}}
    if suite.env_id != ENV_ID:
        out["env_id"] = suite.env_id  # the vehicle's environment: its policies are ranked (ranked())
    for p in policies:
        mats = {k: _matrix(records, p, k, cids, seeds) for k in METRICS}
        rh = mats["road_holding_improvement_pct"]
        if np.isnan(rh).any():
            notes.append(f"{p}: left out of the leaderboard: {int(np.isnan(rh).sum())} of {rh.size} episodes "
                         f"have no finite road_holding_improvement_pct")
            continue
        s: dict[str, Any] = {"episodes": int(rh.size)}
        s.update({k: _mean_est(mats[k]) for k in METRICS if not np.isnan(mats[k]).any()})
        s["score"], s["score_iqm"] = _score(rh, ref_m)
        s["conditions"] = _per_condition(mats, cids)
        s["env_id"] = next((r.get("env_id") for r in records if r.get("policy") == p and r.get("env_id")), ENV_ID)
        s["realisable"] = p not in unrealisable
        out["policies"][p] = s
    _add_headroom(out, records, cids, seeds)
    return out


def ranked(summary: dict[str, Any]) -> list[str]:
    """The ranked policies of an :func:`aggregate` summary, best score first: those acting through the
    vehicle's airfoils (its ``env_id``: ``AeroQuarterCar-v0`` unless the summary says another).
    References that act through another actuator (the damper's) are not comparable in a ranking:
    :func:`other_actuators`."""
    env = summary.get("env_id", ENV_ID)
    pols = [p for p in summary["policies"] if summary["policies"][p].get("env_id", ENV_ID) == env
            and summary["policies"][p].get("realisable", True)]
    return sorted(pols, key=lambda p: -summary["policies"][p]["score"]["point"])


def not_realisable(summary: dict[str, Any]) -> list[str]:
    """The vehicle's airfoil references a car cannot run (``lqr``: the road height; ``clairvoyant``: the
    future road), best score first: shown marked, not ranked."""
    env = summary.get("env_id", ENV_ID)
    pols = [p for p in summary["policies"] if summary["policies"][p].get("env_id", ENV_ID) == env
            and not summary["policies"][p].get("realisable", True)]
    return sorted(pols, key=lambda p: -summary["policies"][p]["score"]["point"])


def other_actuators(summary: dict[str, Any]) -> list[str]:
    """The policies that act through another actuator than the airfoil, best score first (not ranked)."""
    env = summary.get("env_id", ENV_ID)
    pols = [p for p in summary["policies"] if summary["policies"][p].get("env_id", ENV_ID) != env]
    return sorted(pols, key=lambda p: -summary["policies"][p]["score"]["point"])
