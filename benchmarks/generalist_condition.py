"""Does seeing the condition help a generalist?  PPO over the paper's grid, with and without speed and area observed.

Usage: python benchmarks/generalist_condition.py [--timesteps 2e6] [--seed 0] [--out results/generalist_condition]
                                                [--observer]

Two PPO agents with ``configs/ppo_generalist.yml``'s hyperparameters and randomisation (every car draws speed
150-250 km/h, IRI 2-5 m/km and airfoil area 0.05-0.15 m^2 at every reset), the same seed and roads:

* ``blind``: the sensor observation, as the config trains;
* ``sighted``: the sensors plus what a car knows of its condition, ``speed_kmh / 200 - 1`` and
  ``airfoil_area / 0.1 - 1`` (not the IRI: a car does not know the road's roughness), read per car from the core
  at every step (:class:`ConditionVecEnv`) and, at evaluation, from the environment's configuration
  (:class:`ConditionPolicy`).

Every 262,144 steps each agent is scored on suite v3's 7 quarter-car conditions on the selection roads
(10000-10009 x 10 s); the best (mean J_RH over the 7) is scored on the leaderboard roads (1000000-1000019 x 60 s)
at the 7 conditions, beside the shipped nominal-only ``ppo``.  Printed: road holding % per condition, the mean
over the six off-nominal ones, and the paired difference sighted - blind.  A measurement, not a shipped agent
(the weights-only format has no condition features).

``--observer``: both agents also read ``lqg``'s Kalman estimate (``aero-bench.observer: kalman``, the shipped
``ppo``'s memory; :class:`agents.residual.FrontEndVecEnv` in training, :class:`agents.residual.FrontEndAgent` at
evaluation), the condition appended after it.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from aero_env.evaluation import evaluate_policy  # noqa: E402
from aero_env.policy import Policy  # noqa: E402
import aero_bench  # noqa: E402, F401  (registers the observer "kalman")
from agents.envs import AppendedObservationVecEnv, make_training_vec_env, native_core  # noqa: E402
from agents.policies import BoundedMeanMlpPolicy  # noqa: E402
from agents.residual import FrontEndAgent, front_of  # noqa: E402
from grid_paired import CONDITIONS  # noqa: E402  (benchmarks/grid_paired.py)

OBSERVER = {"observer": "kalman"}
ENV_KWARGS = {"speed_kmh": 200.0, "iri": 3.5, "airfoil_area": 0.1, "control_hz": 200.0, "duration_s": 10.0,
              "record_metrics": False,
              "randomize": {"speed_kmh": [150.0, 250.0], "iri": [2.0, 5.0], "airfoil_area": [0.05, 0.15]}}


def condition_features(speed_kmh: np.ndarray, area: np.ndarray) -> np.ndarray:
    """(N, 2) float32: ``speed_kmh / 200 - 1``, ``area / 0.1 - 1``."""
    return np.stack([np.asarray(speed_kmh) / 200.0 - 1.0, np.asarray(area) / 0.1 - 1.0], axis=1).astype(np.float32)


def ConditionVecEnv(venv):  # noqa: N802  (a wrapper's constructor)
    """The observation plus each car's :func:`condition_features`, read from the native core (the condition of
    the episode the observation starts or continues; a terminal observation gets its own episode's)."""
    core = native_core(venv)
    return AppendedObservationVecEnv(venv, lambda: condition_features(core.speed_kmh, core.area), 2)


class ConditionPolicy(Policy):
    """A trained model (and its VecNormalize) acting on a fixed-condition environment: the condition
    features from the configuration (``check_config``), appended when ``sighted``."""

    name = "generalist"

    def __init__(self, model, vec_normalize, sighted: bool) -> None:
        self.model, self.vec_normalize, self.sighted = model, vec_normalize, sighted
        self.features = None

    def check_config(self, config) -> None:
        self.features = condition_features([config.task.speed_kmh], [config.airfoil.area])[0]

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float32)
        if self.sighted:
            obs = np.concatenate([obs, np.broadcast_to(self.features, (obs.shape[0], 2))], axis=1)
        a, _ = self.model.predict(self.vec_normalize.normalize_obs(obs), deterministic=True)
        return a.astype(np.float32), None


class ObserverConditionPolicy(FrontEndAgent):
    """:class:`ConditionPolicy` behind the Kalman observer: the features, then the condition."""

    def check_config(self, config) -> None:
        super().check_config(config)
        self.actor.check_config(config)


def _normal_half_width(d: np.ndarray) -> float:
    """95 % half-width of the mean of ``d``, normal approximation."""
    return 1.96 * d.std(ddof=1) / np.sqrt(len(d))


def grid_rh(policy, seeds, duration_s: float) -> dict[str, np.ndarray]:
    """Road holding % per condition (one entry per road)."""
    return {cid: np.array([r["road_holding_improvement_pct"] for r in
                           evaluate_policy(policy, seeds, {**kw, "duration_s": duration_s})])
            for cid, kw in CONDITIONS.items()}


def make_policy_of(model, vec_normalize, sighted: bool, observer: bool) -> Policy:
    """The evaluated agent: :class:`ConditionPolicy`, behind the Kalman observer with ``observer``."""
    pol = ConditionPolicy(model, vec_normalize, sighted)
    return ObserverConditionPolicy(pol, front_of(OBSERVER)) if observer else pol


def train(sighted: bool, timesteps: int, seed: int, out: str, observer: bool = False) -> tuple[PPO, object, float]:
    venv = make_training_vec_env(ENV_KWARGS, 128, seed=seed, backend="native", reward_baseline="passive_twin",
                                 front=OBSERVER if observer else None)
    if sighted:
        venv = ConditionVecEnv(venv)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=False, gamma=0.995)
    model = PPO(BoundedMeanMlpPolicy, venv, n_steps=32, batch_size=1024, n_epochs=5, gamma=0.995, gae_lambda=0.95,
                learning_rate=3e-4, clip_range=0.2, ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5, seed=seed,
                policy_kwargs={"net_arch": {"pi": [64, 64], "vf": [64, 64]}, "log_std_init": -0.5}, device="cpu")
    tag = ("sighted" if sighted else "blind") + ("_observer" if observer else "")
    best, done, t0 = (np.inf, 0), 0, time.time()
    sel = list(range(10000, 10010))
    while done < timesteps:
        model.learn(262144, reset_num_timesteps=False)
        done += 262144
        rh = grid_rh(make_policy_of(model, venv, sighted, observer), sel, 10.0)
        j = -np.mean([v.mean() for v in rh.values()])  # (the mean RH over the grid: same order as mean J_RH)
        print(f"{tag} {done:>8d} {time.time() - t0:5.0f} s  grid mean RH {-j:+.3f} %", flush=True)
        if j < best[0]:
            best = (j, done)
            model.save(os.path.join(out, f"{tag}_best"))
            venv.save(os.path.join(out, f"{tag}_best_vecnormalize.pkl"))
    print(f"{tag}: best at {best[1]} steps, grid mean RH {-best[0]:+.3f} % (selection roads)", flush=True)
    m = PPO.load(os.path.join(out, f"{tag}_best"), device="cpu")
    vn = VecNormalize.load(os.path.join(out, f"{tag}_best_vecnormalize.pkl"), venv)
    vn.training = False
    return m, vn, time.time() - t0


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--timesteps", type=float, default=2e6)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="results/generalist_condition")
    p.add_argument("--observer", action="store_true", help="both agents also read lqg's Kalman estimate")
    a = p.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    th.set_num_threads(1)
    lb = list(range(1000000, 1000020))
    rows = {}
    for sighted in (False, True):
        m, vn, wall = train(sighted, int(a.timesteps), a.seed, a.out, a.observer)
        rows["sighted" if sighted else "blind"] = grid_rh(make_policy_of(m, vn, sighted, a.observer), lb, 60.0)
    from aero_bench.registry import make_policy

    rows["ppo (shipped, nominal-only)"] = grid_rh(make_policy("ppo"), lb, 60.0)
    rows["lqg"] = grid_rh(make_policy("lqg"), lb, 60.0)
    off = [c for c in CONDITIONS if c != "nominal"]
    print("\n| policy | " + " | ".join(CONDITIONS) + " | off-nominal mean |")
    print("|---|" + "---|" * (len(CONDITIONS) + 1))
    for name, rh in rows.items():
        cells = [f"{rh[c].mean():+.2f}" for c in CONDITIONS]
        offm = np.mean([rh[c] for c in off], axis=0)
        print(f"| {name} | " + " | ".join(cells) + f" | {offm.mean():+.2f} |")
    print("\npaired over the 20 roads (95 %, normal):")
    for other in ("blind", "ppo (shipped, nominal-only)"):
        d = {c: rows["sighted"][c] - rows[other][c] for c in CONDITIONS}
        doff = np.mean([d[c] for c in off], axis=0)
        print(f"  sighted - {other}: " + ", ".join(f"{c} {d[c].mean():+.3f} ± {_normal_half_width(d[c]):.3f}"
                                                    for c in CONDITIONS)
              + f"; off-nominal mean {doff.mean():+.3f} ± {_normal_half_width(doff):.3f}")


if __name__ == "__main__":
    main()
