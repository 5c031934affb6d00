"""Does a privileged critic help PPO?  The actor on the sensors, the critic also on the simulator's state.

Usage: python benchmarks/ppo_asymmetric_critic.py [--critic sensors|state] [--timesteps N] [--seed S]

configs/ppo.yml's PPO (native vector env of 128 cars, passive-twin reward baseline, bounded-mean Gaussian,
gamma 0.995, 32-step rollouts, batch 1024, 5 epochs, lr 3e-4).  ``--critic state``: the value network also reads
the car's 21 simulator states and its passive twin's (``AeroQuarterCarVectorEnv.core.x``: the road height, the
airfoil's chain and the road-holding weight filter that the reward is made of), which the sensors do not show;
the actor still reads the 8 sensors only, so the deployed policy needs nothing a car cannot measure (an
"asymmetric actor-critic").  ``--critic sensors``: the shipped agent's critic (the control run).

Every 262,144 steps the deterministic actor is scored on the selection roads (10000..10019 x 10 s) and saved;
at the end the best and the step 3x the best (if trained) are scored on the leaderboard roads
(1000000..1000019 x 60 s, nominal) beside ``lqg``.  Deterministic: the same seed gives the same numbers.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import MlpExtractor
from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from aero_env.evaluation import evaluate_policy, summarize  # noqa: E402
from aero_env.policy import Policy  # noqa: E402
from agents.envs import make_training_vec_env  # noqa: E402
from agents.policies import BoundedMeanMlpPolicy  # noqa: E402

ENV = dict(speed_kmh=200.0, iri=3.5, airfoil_area=0.1, control_hz=200.0, duration_s=10.0)
CHUNK = 262_144
N_SENSORS = 8


class PrivilegedVecEnv(VecEnvWrapper):
    """The sensors, then the car's simulator states and its passive twin's (float32)."""

    def __init__(self, venv) -> None:
        chain, v = [], venv
        while v is not None:
            chain.append(v)
            v = v.__dict__.get("venv")
        self.core = next(c.core for c in chain if "core" in c.__dict__)
        self.twin_core = next(c.twin.core for c in chain if c.__dict__.get("twin") is not None)
        d = venv.observation_space.shape[0] + 2 * self.core.x.shape[1]
        super().__init__(venv, observation_space=spaces.Box(-np.inf, np.inf, (d,), np.float32))

    def _state(self) -> np.ndarray:
        return np.concatenate([self.core.x, self.twin_core.x], axis=1).astype(np.float32)

    def reset(self):
        return np.concatenate([self.venv.reset(), self._state()], axis=1)

    def step_async(self, actions) -> None:
        self._before = self._state()  # (a terminal observation gets the state one step before its end)
        self.venv.step_async(actions)

    def step_wait(self):
        obs, rew, dones, infos = self.venv.step_wait()
        for i in np.flatnonzero(dones):
            t = infos[i].get("terminal_observation")
            if t is not None:
                infos[i]["terminal_observation"] = np.concatenate([t, self._before[i]])
        return np.concatenate([obs, self._state()], axis=1), rew, dones, infos


class AsymmetricExtractor(th.nn.Module):
    """SB3's MlpExtractor with the actor on the first ``n_actor`` features and the critic on all."""

    def __init__(self, feature_dim: int, n_actor: int, net_arch, activation_fn) -> None:
        super().__init__()
        self.n_actor = n_actor
        self.actor = MlpExtractor(n_actor, dict(pi=net_arch["pi"], vf=[]), activation_fn)
        self.critic = MlpExtractor(feature_dim, dict(pi=[], vf=net_arch["vf"]), activation_fn)
        self.latent_dim_pi, self.latent_dim_vf = self.actor.latent_dim_pi, self.critic.latent_dim_vf

    def forward(self, features):
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features):
        return self.actor.forward_actor(features[:, :self.n_actor])

    def forward_critic(self, features):
        return self.critic.forward_critic(features)


class AsymmetricPolicy(BoundedMeanMlpPolicy):
    """The bounded-mean policy with :class:`AsymmetricExtractor` (``n_actor`` sensors for the actor)."""

    def __init__(self, *args, n_actor: int = N_SENSORS, **kwargs) -> None:
        self._n_actor = n_actor
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = AsymmetricExtractor(self.features_dim, self._n_actor, self.net_arch, self.activation_fn)


class Actor(Policy):
    """A model's deterministic actor on the sensors (the privileged entries padded with zeros: the actor
    does not read them), with the VecNormalize statistics frozen."""

    name = "ppo"

    def __init__(self, model, norm, pad: int, stack: int = 1) -> None:
        self.model, self.pad, self.k = model, pad, stack
        self.mean, self.std = norm.obs_rms.mean.copy(), np.sqrt(norm.obs_rms.var + norm.epsilon)
        self.clip = norm.clip_obs

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        o = np.asarray(observation, dtype=np.float64)
        n, d = o.shape
        if self.k > 1:
            if state is None or (episode_start is not None and np.any(episode_start)):
                state = np.zeros((n, self.k * d))  # (VecFrameStack's zero fill at a reset)
            state = np.concatenate([state[:, d:], o], axis=1)
            o = state
        o = np.concatenate([o, np.zeros((o.shape[0], self.pad))], axis=1)
        o = np.clip((o - self.mean) / self.std, -self.clip, self.clip).astype(np.float32)
        with th.no_grad():
            a = self.model.policy._predict(th.as_tensor(o), deterministic=True).numpy()
        return np.clip(a, -1.0, 1.0), (state if self.k > 1 else None)


def road_holding(policy, seeds, duration_s: float) -> tuple[float, float, np.ndarray]:
    rows = evaluate_policy(policy, seeds, dict(ENV, duration_s=duration_s))
    s = summarize(rows)
    return (s["road_holding_improvement_pct"], s["road_holding_improvement_pct_ci95"],
            np.array([r["road_holding_improvement_pct"] for r in rows]))


def train(critic: str, timesteps: int, seed: int, out: str, lr: float, n_envs: int, fixed_std: float | None,
          batch_size: int = 1024, lr_floor: tuple[float, int] | None = None, stack: int = 1,
          gae_lambda: float = 0.95, n_steps: int = 32, extra: dict | None = None, vf_width: int = 64):
    th.set_num_threads(1)
    venv = make_training_vec_env(dict(ENV, record_metrics=False), n_envs, seed=seed, backend="native",
                                 reward_baseline="passive_twin")
    policy, kw = BoundedMeanMlpPolicy, {}
    if stack > 1:
        from stable_baselines3.common.vec_env import VecFrameStack

        venv = VecFrameStack(venv, stack)
    if critic == "state":
        venv, policy, kw = PrivilegedVecEnv(venv), AsymmetricPolicy, {"n_actor": N_SENSORS * stack}
    pad = venv.observation_space.shape[0] - N_SENSORS * stack
    norm = VecNormalize(venv, norm_obs=True, norm_reward=False, gamma=0.995)
    holder: list = []
    if lr_floor is not None:  # linear from lr to the floor over the first steps, then the floor
        floor, n = lr_floor
        schedule = lambda _: lr + min(1.0, holder[0].num_timesteps / n) * (floor - lr) if holder else lr  # noqa: E731
    else:
        schedule = lr
    hp = dict(n_steps=n_steps, batch_size=batch_size, n_epochs=5, gamma=0.995, gae_lambda=gae_lambda,
              learning_rate=schedule, clip_range=0.2, ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5)
    hp.update(extra or {})
    model = PPO(policy, norm, seed=seed, **hp,
                policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[vf_width, vf_width]),
                                   log_std_init=-0.5 if fixed_std is None else float(np.log(fixed_std)), **kw),
                device="cpu")
    holder.append(model)
    if fixed_std is not None:
        model.policy.log_std.requires_grad_(False)  # (Adam skips a parameter without a gradient)
    t0, log = time.perf_counter(), []
    while model.num_timesteps < timesteps:
        model.learn(CHUNK, reset_num_timesteps=False)
        rh, _, _ = road_holding(Actor(model, norm, pad, stack), range(10_000, 10_020), 10.0)
        step = model.num_timesteps
        model.save(os.path.join(out, f"step_{step:010d}"))
        norm.save(os.path.join(out, f"step_{step:010d}_vecnormalize.pkl"))
        log.append((step, rh))
        std = float(th.exp(model.policy.log_std.detach()).mean())
        print(f"{critic} step {step}: selection roads RH {rh:+.2f} % std {std:.3f} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
    return log, venv, pad


def load_actor(out: str, step: int, venv, pad: int, stack: int = 1) -> Actor:
    model = PPO.load(os.path.join(out, f"step_{step:010d}"), device="cpu",
                     custom_objects={"policy_class": AsymmetricPolicy if pad else BoundedMeanMlpPolicy})
    norm = VecNormalize.load(os.path.join(out, f"step_{step:010d}_vecnormalize.pkl"), venv)
    return Actor(model, norm, pad, stack)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--critic", choices=("sensors", "state"), default="state")
    p.add_argument("--timesteps", type=float, default=3e6)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--n-envs", type=int, default=128)
    p.add_argument("--fixed-std", type=float, default=None, help="a fixed exploration std (not learnt)")
    p.add_argument("--batch-size", type=int, default=1024)
    p.add_argument("--lr-floor", type=float, nargs=2, default=None, metavar=("FLOOR", "STEPS"))
    p.add_argument("--stack", type=int, default=1, help="sensor frames the actor reads (VecFrameStack)")
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--n-steps", type=int, default=32)
    p.add_argument("--vf-width", type=int, default=64)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="another PPO argument (a number)")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    tag = "_".join(f"{k}{v}" for k, v in sorted(vars(args).items()) if k != "out").replace("/", "").replace(" ", "")
    out = args.out or os.path.join("results/ppo_asymmetric", tag)
    os.makedirs(out, exist_ok=True)
    log, venv, pad = train(args.critic, int(args.timesteps), args.seed, out, args.lr, args.n_envs, args.fixed_std,
                            args.batch_size,
                            None if args.lr_floor is None else (args.lr_floor[0], int(args.lr_floor[1])),
                            args.stack, args.gae_lambda, args.n_steps,
                            {k: float(v) if "." in v or "e" in v else int(v)
                             for k, v in (a.split("=") for a in args.set)},
                            args.vf_width)
    best_step = max(log, key=lambda r: r[1])[0]
    later = [s for s, _ in log if s >= 3 * best_step]
    seeds = range(1_000_000, 1_000_020)
    from baselines.policies import make_policy

    lqg, lci, lrows = road_holding(make_policy("lqg"), seeds, 60.0)
    print(f"lqg: {lqg:+.2f} ± {lci:.2f}")
    for step in dict.fromkeys([best_step] + later[:1] + [log[-1][0]]):
        rh, ci, rows = road_holding(load_actor(out, step, venv, pad, args.stack), seeds, 60.0)
        d = rows - lrows
        print(f"{args.critic} seed {args.seed} step {step}: leaderboard roads RH {rh:+.2f} ± {ci:.2f}; minus lqg "
              f"{d.mean():+.3f} ± {1.96 * d.std(ddof=1) / np.sqrt(len(d)):.3f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
