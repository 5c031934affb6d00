"""PPO as a residual on ``lqg`` (quarter car, nominal): can PPO improve the Kalman filter's policy?

Usage: python benchmarks/ppo_residual_lqg.py --scale 0.3 --log-std -1.0 --timesteps 1.5e6 [--seed 0]
                                             [--lr 3e-4] [--n-steps 32]
                                             [--critic sensors|state] [--gae-lambda 0.95]

The agent acts ``a = clip(a_lqg + scale * r, -1, 1)`` where ``a_lqg`` is ``lqg``'s command on its own Kalman
estimate (updated with the applied ``a``) and ``r`` the policy's output (``BoundedMeanMlpPolicy``, so ``r = 0``
at the start: the agent starts as ``lqg``).  It observes the sensors, ``a_lqg`` and the scaled estimate
(:mod:`agents.residual`, the shipped ``ppo-residual``'s definition).  Otherwise configs/ppo.yml's PPO before the
privileged critic (128 native cars, passive-twin reward, gamma 0.995).  Every 131,072 steps the residual policy
is scored on the selection roads (10000-10019 x 10 s) paired with ``lqg``; the best is then scored on the
leaderboard roads (1000000-1000019 x 60 s, nominal).  ``--critic state``: the privileged critic of
``aero-bench.critic_observation: state`` (``agents.envs.PrivilegedCriticVecEnv``; the actor reads the features
above only).  A study; ``configs/ppo_residual.yml`` trains the shipped agent.
"""
import argparse
import os
import time

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from agents.envs import make_training_vec_env
from agents.envs import PrivilegedCriticVecEnv
from agents.policies import BoundedMeanMlpPolicy, with_critic_entries
from aero_env.evaluation import evaluate_policy
from agents.residual import FrontEndAgent, FrontEndVecEnv
from baselines.residual import LQGResidual
from baselines.lqg import LQGPolicy

th.set_num_threads(1)
_p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
_p.add_argument("--scale", type=float, default=0.3)
_p.add_argument("--log-std", type=float, default=-1.0)
_p.add_argument("--timesteps", type=float, default=1.5e6)
_p.add_argument("--seed", type=int, default=0)
_p.add_argument("--lr", type=float, default=3e-4)
_p.add_argument("--n-steps", type=int, default=32)
_p.add_argument("--critic", choices=["sensors", "state"], default="sensors")
_p.add_argument("--gae-lambda", type=float, default=0.95)
_p.add_argument("--out", default="results/ppo_residual_lqg", help="where the best model is saved")
_a = _p.parse_args()
SCALE, STEPS, SEED, LOGSTD, LR, NST = _a.scale, int(_a.timesteps), _a.seed, _a.log_std, _a.lr, _a.n_steps
os.makedirs(_a.out, exist_ok=True)
BEST = os.path.join(_a.out, f"best_scale{SCALE}_seed{SEED}_xf_{_a.critic}_lambda{_a.gae_lambda}")
RES = LQGResidual(SCALE)
EK = dict(speed_kmh=200.0, iri=3.5, airfoil_area=0.1, control_hz=200.0, duration_s=10.0, record_metrics=False)


class SB3Actor:
    """The model's deterministic actor on the normalised features (SB3's own predict)."""

    name = "ppo-residual"

    def __init__(self, model, vec_normalize):
        self.model, self.vec_normalize = model, vec_normalize

    def predict(self, features, state=None, episode_start=None, deterministic=True):
        z = self.vec_normalize.normalize_obs(with_critic_entries(features, self.model))
        return self.model.predict(z, deterministic=True)


def ResidualPolicy(model, vec_normalize):  # noqa: N802
    return FrontEndAgent(SB3Actor(model, vec_normalize), RES)


def half(d):
    """95 % half-width of the mean of the paired differences ``d`` (normal approximation)."""
    return 1.96 * d.std(ddof=1) / np.sqrt(len(d))


def rh(policy, seeds, dur):
    recs = evaluate_policy(policy, seeds, dict(duration_s=dur))
    return np.array([r["road_holding_improvement_pct"] for r in recs])


venv = make_training_vec_env(EK, 128, seed=SEED, backend="native", reward_baseline="passive_twin")
venv = FrontEndVecEnv(venv, RES)
pk = dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=LOGSTD)
if _a.critic == "state":
    pk["actor_inputs"] = venv.observation_space.shape[0]
    venv = PrivilegedCriticVecEnv(venv)
venv = VecNormalize(venv, norm_obs=True, norm_reward=False, gamma=0.995)
model = PPO(BoundedMeanMlpPolicy, venv, n_steps=NST, batch_size=1024, n_epochs=5, gamma=0.995,
            gae_lambda=_a.gae_lambda, learning_rate=LR, clip_range=0.2, ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5,
            seed=SEED, policy_kwargs=pk, device="cpu")
sel = list(range(10000, 10020))
lqg_sel = rh(LQGPolicy(), sel, 10.0)
print(f"lqg sel {lqg_sel.mean():+.3f}", flush=True)
t0 = time.time()
best = (-1e9, None)
chunk = 131072
done = 0
while done < STEPS:
    model.learn(chunk, reset_num_timesteps=False)
    done += chunk
    pol = ResidualPolicy(model, venv)
    v = rh(pol, sel, 10.0)
    d = v - lqg_sel
    print(f"{done:>8d} {time.time()-t0:6.0f}s sel {v.mean():+.3f} vs lqg {d.mean():+.3f} +- {half(d):.3f}",
          flush=True)
    if v.mean() > best[0]:
        best = (v.mean(), done)
        model.save(BEST)
        venv.save(BEST + "_vecnormalize.pkl")
print("best", best)
m = PPO.load(BEST, device="cpu")
vn = VecNormalize.load(BEST + "_vecnormalize.pkl", venv)
lb = list(range(1000000, 1000020))
a = rh(ResidualPolicy(m, vn), lb, 60.0)
b = rh(LQGPolicy(), lb, 60.0)
d = a - b
print(f"leaderboard roads, nominal: residual {a.mean():+.3f} %, lqg {b.mean():+.3f} %, paired {d.mean():+.3f} "
      f"+- {half(d):.3f} points (95 %, normal)")
