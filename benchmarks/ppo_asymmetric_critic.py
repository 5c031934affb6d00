"""Does a privileged critic help PPO?  The actor on the sensors, the critic also on the simulator's states.

Usage: python benchmarks/ppo_asymmetric_critic.py [--critic sensors|state] [--gae-lambda L] [--seed S]
       [--timesteps N] [--fixed-std SD] [--lr LR] [--lr-floor FLOOR STEPS] [--clip-range C] [--n-envs N]
       [--n-steps T] [--batch-size B]

configs/ppo.yml's PPO before the privileged critic (native vector env of 128 cars, passive-twin reward baseline,
bounded-mean Gaussian, gamma 0.995, 32-step rollouts, batch 1024, 5 epochs, lr 3e-4, log_std_init -0.5), with
the options changing one thing each.  ``--critic state`` (``aero-bench.critic_observation: state``): the value
network also reads the car's 21 simulator states and its passive twin's (:class:`agents.envs.
PrivilegedCriticVecEnv`: the road height, the airfoil's chain and the road-holding weight filter the reward is
made of), the actor the 8 sensors only (:class:`agents.policies.ActorCriticExtractor`).  ``--critic sensors``:
SB3's critic on the sensors.  ``--fixed-std``: an exploration std that is not learnt.

Every 262,144 steps the deterministic actor (its weights-only form, what ships) is scored on the selection roads
(10000..10019 x 10 s) and the model saved; at the end the best, the step 3x the best (when trained) and the last
are scored on the leaderboard roads (1000000..1000019 x 60 s, nominal), paired against ``lqg`` on the same roads.
Deterministic: the same arguments give the same numbers.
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

from aero_env.evaluation import evaluate_policy, summarize  # noqa: E402
from agents.envs import make_training_vec_env  # noqa: E402
from agents.policies import BoundedMeanMlpPolicy  # noqa: E402
from agents.schedules import FloorSchedule  # noqa: E402
from agents.weights_only import policy_from_sb3  # noqa: E402

ENV = dict(speed_kmh=200.0, iri=3.5, airfoil_area=0.1, control_hz=200.0, duration_s=10.0)
CHUNK = 262_144


def road_holding(policy, seeds, duration_s: float) -> tuple[float, float, np.ndarray]:
    """Mean RH %, its 95 % half-width, and the per-road values."""
    rows = evaluate_policy(policy, seeds, dict(ENV, duration_s=duration_s))
    s = summarize(rows)
    return (s["road_holding_improvement_pct"], s["road_holding_improvement_pct_ci95"],
            np.array([r["road_holding_improvement_pct"] for r in rows]))


def build(args) -> tuple[PPO, VecNormalize]:
    th.set_num_threads(1)
    venv = make_training_vec_env(dict(ENV, record_metrics=False), args.n_envs, seed=args.seed, backend="native",
                                 reward_baseline="passive_twin", critic_observation=args.critic)
    pk = {"net_arch": {"pi": [64, 64], "vf": [64, 64]},
          "log_std_init": -0.5 if args.fixed_std is None else float(np.log(args.fixed_std))}
    if args.critic == "state":
        pk["actor_inputs"] = venv.sensor_dim
    norm = VecNormalize(venv, norm_obs=True, norm_reward=False, gamma=0.995)
    lr, holder = args.lr, []
    if args.lr_floor is not None:  # linear from lr to the floor over the first steps, then the floor (the
        # schedule of the model's step count: this script learns in chunks, each its own learn call)
        floor = FloorSchedule(args.lr, args.lr_floor[0], int(args.lr_floor[1]), 1)
        lr = lambda _: floor.at_step(holder[0].num_timesteps if holder else 0)  # noqa: E731
    model = PPO(BoundedMeanMlpPolicy, norm, n_steps=args.n_steps, batch_size=args.batch_size, n_epochs=5,
                gamma=0.995, gae_lambda=args.gae_lambda, learning_rate=lr, clip_range=args.clip_range, ent_coef=0.0,
                vf_coef=0.5, max_grad_norm=0.5, seed=args.seed, policy_kwargs=pk, device="cpu")
    holder.append(model)
    if args.fixed_std is not None:
        model.policy.log_std.requires_grad_(False)  # (Adam skips a parameter without a gradient)
    return model, norm


def train(args, out: str, build=build, actor=policy_from_sb3) -> list[tuple[int, float]]:
    """Train in chunks of CHUNK steps to ``args.timesteps``; (step, selection RH %) of every chunk.  ``build(args)
    -> (model, VecNormalize)`` and ``actor(model, VecNormalize) -> policy`` (what is scored) are this script's or a
    variant's (benchmarks/ppo_drift_variants.py)."""
    model, norm = build(args)
    t0, log = time.perf_counter(), []
    while model.num_timesteps < args.timesteps:
        model.learn(CHUNK, reset_num_timesteps=False)
        step = model.num_timesteps
        rh, _, _ = road_holding(actor(model, norm), range(10_000, 10_020), 10.0)
        model.save(os.path.join(out, f"step_{step:010d}"))
        norm.save(os.path.join(out, f"step_{step:010d}_vecnormalize.pkl"))
        log.append((step, rh))
        std = float(th.exp(model.policy.log_std.detach()).mean())
        print(f"{args.critic} step {step}: selection roads RH {rh:+.2f} % std {std:.3f} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
    return log


def saved_model(out: str, step: int, custom_objects: dict | None = None):
    """(model, VecNormalize) saved at ``step`` (this script's own files)."""
    model = PPO.load(os.path.join(out, f"step_{step:010d}"), device="cpu", custom_objects=custom_objects)
    with open(os.path.join(out, f"step_{step:010d}_vecnormalize.pkl"), "rb") as f:
        import pickle

        norm = pickle.load(f)  # noqa: S301  (this script's own file)
    return model, norm


def parser(doc: str = __doc__) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--critic", choices=("sensors", "state"), default="state")
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--timesteps", type=float, default=3e6)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--lr-floor", type=float, nargs=2, default=None, metavar=("FLOOR", "STEPS"))
    p.add_argument("--clip-range", type=float, default=0.2)
    p.add_argument("--fixed-std", type=float, default=None, help="a fixed exploration std (not learnt)")
    p.add_argument("--n-envs", type=int, default=128)
    p.add_argument("--n-steps", type=int, default=32)
    p.add_argument("--batch-size", type=int, default=1024)
    p.add_argument("--out", default=None, help="where the models go (default: results/ppo_asymmetric/<arguments>)")
    return p


def run(args, build=build, actor=policy_from_sb3, custom_objects: dict | None = None) -> int:
    """Train (:func:`train`), then score the best, the step 3x past it and the last on the leaderboard roads."""
    tag = "_".join(f"{k}{v}" for k, v in sorted(vars(args).items()) if k != "out").replace(" ", "")
    out = args.out or os.path.join("results", "ppo_asymmetric", tag)
    os.makedirs(out, exist_ok=True)
    log = train(args, out, build, actor)
    best_step = max(log, key=lambda r: r[1])[0]
    later = [s for s, _ in log if s >= 3 * best_step]
    seeds = range(1_000_000, 1_000_020)
    from baselines.policies import make_policy

    lqg, lci, lrows = road_holding(make_policy("lqg"), seeds, 60.0)
    print(f"lqg: {lqg:+.2f} ± {lci:.2f}")
    for step in dict.fromkeys([best_step] + later[:1] + [log[-1][0]]):
        rh, ci, rows = road_holding(actor(*saved_model(out, step, custom_objects)), seeds, 60.0)
        d = rows - lrows
        print(f"{args.critic} seed {args.seed} step {step}: leaderboard roads RH {rh:+.2f} ± {ci:.2f}; minus lqg "
              f"{d.mean():+.3f} ± {1.96 * d.std(ddof=1) / np.sqrt(len(d)):.3f}", flush=True)
    return 0


def main(argv=None) -> int:
    return run(parser().parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
