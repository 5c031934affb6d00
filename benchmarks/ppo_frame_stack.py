"""Does memory help PPO?  PPO with the last K sensor observations (SB3's ``VecFrameStack``) against lqg.

Usage: python benchmarks/ppo_frame_stack.py --stack K [--timesteps N] [--seed S] [--width W]

Trains configs/ppo.yml's PPO (native vector env of 128 cars, passive-twin reward baseline, bounded-mean
Gaussian, gamma 0.995, 32-step rollouts, batch 1024, 5 epochs, lr 3e-4) on the K most recent normalised
observations (K = 1: the shipped agent's input), evaluates the deterministic actor every 262,144 steps on the
selection roads (seeds 10000..10019 x 10 s), keeps the best, and prints it on the leaderboard roads
(1000000..1000019 x 60 s, nominal) beside ``lqg`` on the same roads.  An experiment (issue 14), not a shipped
agent: the weights-only format has no frame stack.  Deterministic: the same seed gives the same numbers.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

ENV = dict(speed_kmh=200.0, iri=3.5, airfoil_area=0.1, control_hz=200.0, duration_s=10.0)
CHUNK = 262_144


class StackedActor:
    """The model's deterministic actor on the last K normalised observations (frozen statistics)."""

    observation_set = "sensors"

    def __init__(self, model, norm, stack: int) -> None:
        pol = model.policy_class(model.observation_space, model.action_space, lambda _: 0.0, **model.policy_kwargs)
        pol.load_state_dict(model.policy.state_dict())
        pol.set_training_mode(False)
        self.pol, self.k = pol, stack
        self.mean, self.clip = norm.obs_rms.mean.copy(), norm.clip_obs
        self.std = np.sqrt(norm.obs_rms.var + norm.epsilon)
        self.name = f"ppo-stack{stack}"

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        import torch as th

        o = np.clip((np.asarray(observation, dtype=np.float64) - self.mean) / self.std, -self.clip, self.clip)
        n, d = o.shape
        if state is None or (episode_start is not None and np.any(episode_start)):
            state = np.zeros((n, self.k * d))  # (VecFrameStack's zero fill at a reset)
        state = np.concatenate([state[:, d:], o], axis=1)
        with th.no_grad():
            a = self.pol._predict(th.as_tensor(state, dtype=th.float32), deterministic=True).numpy()
        return np.clip(a, -1.0, 1.0), state


def road_holding(policy, seeds, duration_s: float) -> tuple[float, float]:
    from aero_env.evaluation import evaluate_policy, summarize

    s = summarize(evaluate_policy(policy, seeds, dict(ENV, duration_s=duration_s)))
    return s["road_holding_improvement_pct"], s["road_holding_improvement_pct_ci95"]


def train(stack: int, timesteps: int, seed: int, width: int = 64):
    import torch as th
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

    from agents.envs import make_training_vec_env
    from agents.policies import BoundedMeanMlpPolicy

    th.set_num_threads(1)
    venv = make_training_vec_env(dict(ENV, record_metrics=False), 128, seed=seed, backend="native",
                                 reward_baseline="passive_twin")
    norm = VecNormalize(venv, norm_obs=True, norm_reward=False)
    model = PPO(BoundedMeanMlpPolicy, VecFrameStack(norm, stack), n_steps=32, batch_size=1024, n_epochs=5,
                gamma=0.995, gae_lambda=0.95, learning_rate=3e-4, clip_range=0.2, ent_coef=0.0, vf_coef=0.5,
                max_grad_norm=0.5, policy_kwargs=dict(net_arch=dict(pi=[width] * 2, vf=[width] * 2), log_std_init=-0.5),
                seed=seed, device="cpu")
    best, best_actor, t0 = -np.inf, None, time.perf_counter()
    while model.num_timesteps < timesteps:
        model.learn(CHUNK, reset_num_timesteps=False)
        actor = StackedActor(model, norm, stack)
        rh, _ = road_holding(actor, range(10_000, 10_020), 10.0)
        print(f"step {model.num_timesteps}: selection roads RH {rh:+.2f} % ({time.perf_counter() - t0:.0f} s)",
              flush=True)
        if rh > best:
            best, best_actor, best_step = rh, actor, model.num_timesteps
    return best_actor, best_step


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--stack", type=int, required=True, help="observations stacked (1 = the shipped agent's input)")
    p.add_argument("--timesteps", type=float, default=4e6)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--width", type=int, default=64, help="units of each of the two hidden layers (shipped: 64)")
    args = p.parse_args(argv)
    if args.stack < 1:
        p.error(f"--stack must be >= 1, got {args.stack}")
    from baselines.policies import make_policy

    actor, step = train(args.stack, int(args.timesteps), args.seed, args.width)
    seeds = range(1_000_000, 1_000_020)
    rh, ci = road_holding(actor, seeds, 60.0)
    lqg, lci = road_holding(make_policy("lqg"), seeds, 60.0)
    print(f"| stack | best step | RH % (leaderboard roads, 20 x 60 s) | lqg RH % |\n|---|---|---|---|\n"
          f"| {args.stack} | {step} | {rh:+.2f} ± {ci:.2f} | {lqg:+.2f} ± {lci:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
