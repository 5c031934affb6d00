"""PPO as a residual on ``lqg`` (quarter car, nominal): can PPO improve the Kalman filter's policy?

Usage: python benchmarks/ppo_residual_lqg.py --scale 0.3 --log-std -1.0 --timesteps 1.5e6 [--seed 0]
                                             [--lr 3e-4] [--n-steps 32] [--features xf|action]

The agent acts ``a = clip(a_lqg + scale * r, -1, 1)`` where ``a_lqg`` is ``lqg``'s command on its own Kalman
estimate (updated with the applied ``a``) and ``r`` the policy's output (``BoundedMeanMlpPolicy``, so ``r = 0``
at the start: the agent starts as ``lqg``).  It observes the sensors, ``a_lqg`` and (``--features xf``) the
scaled estimate.  Otherwise configs/ppo.yml's PPO (128 native cars, passive-twin reward, gamma 0.995).  Every
131,072 steps the residual policy is scored on the selection roads (10000-10019 x 10 s) paired with ``lqg``;
the best is then scored on the leaderboard roads (1000000-1000019 x 60 s, nominal).  Uses ``LQGPolicy``'s
filter steps (``_estimate``, ``_predict``): a study, not a shipped policy.
"""
import argparse
import os
import time

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

from agents.envs import make_training_vec_env
from agents.policies import BoundedMeanMlpPolicy
from aero_env.evaluation import evaluate_policy
from aero_env.policy import Policy
from baselines.lqg import LQGPolicy, _state_scale

th.set_num_threads(1)
_p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
_p.add_argument("--scale", type=float, default=0.3)
_p.add_argument("--log-std", type=float, default=-1.0)
_p.add_argument("--timesteps", type=float, default=1.5e6)
_p.add_argument("--seed", type=int, default=0)
_p.add_argument("--lr", type=float, default=3e-4)
_p.add_argument("--n-steps", type=int, default=32)
_p.add_argument("--features", choices=["xf", "action"], default="xf")
_p.add_argument("--out", default="results/ppo_residual_lqg", help="where the best model is saved")
_a = _p.parse_args()
SCALE, STEPS, SEED, FEATS, LOGSTD, LR, NST = (_a.scale, int(_a.timesteps), _a.seed, _a.features, _a.log_std,
                                              _a.lr, _a.n_steps)
os.makedirs(_a.out, exist_ok=True)
BEST = os.path.join(_a.out, f"best_scale{SCALE}_seed{SEED}_{FEATS}")
EK = dict(speed_kmh=200.0, iri=3.5, airfoil_area=0.1, control_hz=200.0, duration_s=10.0, record_metrics=False)


class Base:
    def __init__(self):
        self.lqg = LQGPolicy()
        self.sx = 1.0 / _state_scale()[: self.lqg.n]

    def features(self, obs, xp, start):
        xf = self.lqg._estimate(obs.astype(np.float64), xp, start)
        a0 = -(xf @ self.lqg.K)
        parts = [obs, a0[:, None]]
        if FEATS == "xf":
            parts.append(xf * self.sx)
        return np.concatenate(parts, axis=1).astype(np.float32), xf, a0

    def applied(self, a0, r):
        return np.clip(a0 + SCALE * np.asarray(r, dtype=np.float64).reshape(-1), -1.0, 1.0)


class Residual(VecEnvWrapper):
    def __init__(self, venv):
        self.base = Base()
        d = venv.observation_space.shape[0] + 1 + (self.base.lqg.n if FEATS == "xf" else 0)
        super().__init__(venv, observation_space=spaces.Box(-np.inf, np.inf, (d,), np.float32))
        self.xp = None

    def reset(self):
        obs = self.venv.reset()
        f, self.xf, self.a0 = self.base.features(obs, None, np.ones(self.num_envs, bool))
        return f

    def step_async(self, actions):
        a = self.base.applied(self.a0, actions)
        self.xp = self.base.lqg._predict(self.xf, a)
        self.venv.step_async(a[:, None].astype(np.float32))

    def step_wait(self):
        obs, rew, dones, infos = self.venv.step_wait()
        for i in np.flatnonzero(dones):
            t = infos[i].get("terminal_observation")
            if t is not None:
                infos[i]["terminal_observation"] = self.base.features(
                    np.asarray(t, np.float32)[None], self.xp[i:i + 1], np.zeros(1, bool))[0][0]
        f, self.xf, self.a0 = self.base.features(obs, self.xp, dones)
        return f, rew, dones, infos


class ResidualPolicy(Policy):
    name = "ppo-residual"

    def __init__(self, model, vec_normalize):
        self.model, self.vec_normalize, self.base = model, vec_normalize, Base()

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float32)
        n = obs.shape[0]
        start = np.ones(n, bool) if episode_start is None else np.asarray(episode_start, bool).reshape(-1)
        xp = state
        f, xf, a0 = self.base.features(obs, xp, start)
        z = self.vec_normalize.normalize_obs(f)
        r, _ = self.model.predict(z, deterministic=True)
        a = self.base.applied(a0, r)
        return a[:, None].astype(np.float32), self.base.lqg._predict(xf, a)


def half(d):
    """95 % half-width of the mean of the paired differences ``d`` (normal approximation)."""
    return 1.96 * d.std(ddof=1) / np.sqrt(len(d))


def rh(policy, seeds, dur):
    recs = evaluate_policy(policy, seeds, dict(duration_s=dur))
    return np.array([r["road_holding_improvement_pct"] for r in recs])


venv = make_training_vec_env(EK, 128, seed=SEED, backend="native", reward_baseline="passive_twin")
venv = VecNormalize(Residual(venv), norm_obs=True, norm_reward=False, gamma=0.995)
model = PPO(BoundedMeanMlpPolicy, venv, n_steps=NST, batch_size=1024, n_epochs=5, gamma=0.995, gae_lambda=0.95,
            learning_rate=LR, clip_range=0.2, ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5, seed=SEED,
            policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=LOGSTD), device="cpu")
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
