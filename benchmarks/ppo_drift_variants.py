"""Why does PPO fall after its best step?  Variants of the privileged-critic PPO, and a diagnosis of saved models.

Usage: python benchmarks/ppo_drift_variants.py [variant options] [benchmarks/ppo_asymmetric_critic.py's options]
       python benchmarks/ppo_drift_variants.py --diagnose OUT STEP [STEP ...]

The runs are :mod:`ppo_asymmetric_critic`'s (``--critic state`` always: the privileged critic), with one change:

* ``--set KEY=VALUE`` another PPO argument (``gamma=0.998``, ``ent_coef=0.003``, ``n_epochs=10``);
* ``--late-floor START END FLOOR`` the learning rate linear from ``--lr`` at step START to FLOOR at END, then held;
* ``--pi W,W`` the actor's hidden layers;
* ``--stack K`` the actor reads the last K sensor frames (SB3's ``VecFrameStack``; the critic its states too);
* ``--head-penalty C`` the gradient of ``C mean(head^2)`` added to the bounded mean's pre-tanh head;
* ``--excess-penalty C`` an unbounded Gaussian mean with the gradient of ``C mean(relu(|mu| - 1)^2)`` added;
* ``--action-range R`` the mean ``R tanh(head)`` and samples clipped to ``[-R, R]``, the env clipping to the stop;
* ``--beta`` a Beta action distribution on ``[-1, 1]`` (the deterministic action its mean).

Each is scored as ``ppo_asymmetric_critic`` scores (selection roads every 262,144 steps; the best, 3x past it and
the last on the leaderboard roads, paired against ``lqg``); the actor acts through SB3 (these variants have no
weights-only form).  ``--diagnose OUT STEP ...``: for models this script saved in OUT, the deterministic actor's
share of steps with |action| > 0.95 and the percentiles of |pre-tanh head| (20 roads x 10 s of the selection
seeds), and its road holding deterministic and sampled (the selection roads).  An experiment (issue 14,
agents/README.md "What the drift is"); nothing here is shipped.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.distributions import Distribution
from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import ppo_asymmetric_critic as base  # noqa: E402  (benchmarks/ppo_asymmetric_critic.py)

from agents.envs import ActionRangeVecEnv, PrivilegedCriticVecEnv, make_training_vec_env  # noqa: E402
from agents.policies import BoundedMeanMlpPolicy, PrivilegedCriticMlpPolicy, with_critic_entries  # noqa: E402

N_SENSORS = 8
BETA_EPS = 1e-6


def _add_grad(module: th.nn.Module, grad) -> None:
    """Add ``grad(output)`` to the gradient of ``module``'s output (a penalty's gradient, without a loss term)."""
    def hook(_mod, _inp, out):
        if out.requires_grad:
            value = out.detach()
            out.register_hook(lambda g: g + grad(value))
    module.register_forward_hook(hook)


class HeadPenaltyPolicy(BoundedMeanMlpPolicy):
    """The bounded mean with ``C mean(head^2)`` on its pre-tanh head."""

    penalty = 0.0

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        _add_grad(self.action_net[0], lambda h: 2.0 * self.penalty * h / h.numel())


class ExcessPenaltyPolicy(PrivilegedCriticMlpPolicy):
    """SB3's unbounded Gaussian mean with ``C mean(relu(|mu| - 1)^2)``."""

    penalty = 0.0

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        _add_grad(self.action_net,
                  lambda m: 2.0 * self.penalty * th.sign(m) * th.relu(m.abs() - 1.0) / m.numel())


class _Scale(th.nn.Module):
    def __init__(self, r: float) -> None:
        super().__init__()
        self.r = r

    def forward(self, x):
        return self.r * x


class RangePolicy(BoundedMeanMlpPolicy):
    """The bounded mean scaled to ``[-R, R]`` (an action space of that range; the env clips to the stop)."""

    action_range = 1.0

    def __init__(self, observation_space, action_space, lr_schedule, **kwargs) -> None:
        super(BoundedMeanMlpPolicy, self).__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        self.action_net = th.nn.Sequential(self.action_net, _Scale(self.action_range))


class BetaDistribution(Distribution):
    """Beta(a, b) on [-1, 1] (the log-density of (a + 1) / 2; the constant Jacobian cancels in PPO's ratio)."""

    def __init__(self, d: int) -> None:
        super().__init__()
        self.d = d

    def proba_distribution_net(self, *args, **kwargs):
        raise NotImplementedError

    def proba_distribution(self, a, b):
        self.distribution = th.distributions.Beta(a, b)
        return self

    def log_prob(self, actions):
        return self.distribution.log_prob(((actions + 1) / 2).clamp(BETA_EPS, 1 - BETA_EPS)).sum(-1)

    def entropy(self):
        return self.distribution.entropy().sum(-1)

    def sample(self):
        return 2 * self.distribution.rsample() - 1

    def mode(self):
        return 2 * self.distribution.mean - 1

    def actions_from_params(self, a, b, deterministic=False):
        self.proba_distribution(a, b)
        return self.get_actions(deterministic)

    def log_prob_from_params(self, a, b):
        actions = self.actions_from_params(a, b)
        return actions, self.log_prob(actions)


class BetaPolicy(PrivilegedCriticMlpPolicy):
    """Concentrations 1 + softplus of a linear head (both >= 1: unimodal)."""

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        d = self.action_space.shape[0]
        self.action_net = th.nn.Linear(self.mlp_extractor.latent_dim_pi, 2 * d)
        th.nn.init.orthogonal_(self.action_net.weight, gain=0.01)
        th.nn.init.zeros_(self.action_net.bias)
        self.action_dist = BetaDistribution(d)
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    def _get_action_dist_from_latent(self, latent_pi):
        p = th.nn.functional.softplus(self.action_net(latent_pi)) + 1.0
        d = p.shape[1] // 2
        return self.action_dist.proba_distribution(p[:, :d], p[:, d:])


def policy_class(args):
    if args.beta:
        return BetaPolicy
    if args.excess_penalty is not None:
        ExcessPenaltyPolicy.penalty = args.excess_penalty
        return ExcessPenaltyPolicy
    if args.action_range is not None:
        RangePolicy.action_range = args.action_range
        return RangePolicy
    HeadPenaltyPolicy.penalty = args.head_penalty
    return HeadPenaltyPolicy


def build(args):
    th.set_num_threads(1)
    venv = make_training_vec_env(dict(base.ENV, record_metrics=False), args.n_envs, seed=args.seed, backend="native",
                                 reward_baseline="passive_twin")
    if args.stack > 1:
        venv = VecFrameStack(venv, args.stack)
    venv = PrivilegedCriticVecEnv(venv)
    if args.action_range is not None:
        venv = ActionRangeVecEnv(venv, args.action_range)
    holder = []
    lr = args.lr
    if args.late_floor is not None:
        start, end, floor = args.late_floor

        def lr(_):
            t = holder[0].num_timesteps if holder else 0
            return args.lr + min(1.0, max(0.0, (t - start) / (end - start))) * (floor - args.lr)
    hp = dict(n_steps=args.n_steps, batch_size=args.batch_size, n_epochs=5, gamma=0.995, gae_lambda=args.gae_lambda,
              learning_rate=lr, clip_range=args.clip_range, ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5)
    hp.update(args.set)
    norm = VecNormalize(venv, norm_obs=True, norm_reward=False, gamma=0.995)
    pk = {"net_arch": {"pi": args.pi, "vf": [64, 64]}, "actor_inputs": N_SENSORS * args.stack}
    if not args.beta:
        pk["log_std_init"] = -0.5
    model = PPO(policy_class(args), norm, seed=args.seed, device="cpu", policy_kwargs=pk, **hp)
    holder.append(model)
    return model, norm


class SB3Actor:
    """A model's deterministic (or sampled) actions through SB3, stacking the last K frames when it reads them."""

    observation_set = "sensors"
    name = "ppo-variant"

    def __init__(self, model, norm, stack: int = 1, deterministic: bool = True) -> None:
        self.model, self.norm, self.k, self.deterministic = model, norm, stack, deterministic

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        o = np.asarray(observation, np.float32)
        n, d = o.shape
        if self.k > 1:
            if state is None or (episode_start is not None and np.any(episode_start)):
                state = np.zeros((n, self.k * d), np.float32)  # (VecFrameStack's zero fill at a reset)
            state = np.concatenate([state[:, d:], o], axis=1)
            o = state
        x = self.norm.normalize_obs(with_critic_entries(o, self.model))
        with th.no_grad():
            a = self.model.policy._predict(th.as_tensor(x, dtype=th.float32), deterministic=self.deterministic)
        return np.clip(a.numpy(), -1, 1), (state if self.k > 1 else None)


def diagnose(out: str, steps: list[int]) -> None:
    from aero_env.sb3 import make_sb3_vec_env

    th.set_num_threads(1)
    th.manual_seed(0)
    for step in steps:
        model, norm = base.saved_model(out, step)
        env = make_sb3_vec_env(dict(speed_kmh=200.0, duration_s=10.0, record_metrics=False), 20, 10_000)
        o, heads = env.reset(), []
        for _ in range(2000):
            x = th.as_tensor(norm.normalize_obs(with_critic_entries(o, model)), dtype=th.float32)
            with th.no_grad():
                h = model.policy.action_net[0](model.policy.mlp_extractor.forward_actor(x)).numpy()
            heads.append(h.ravel())
            o, _, _, _ = env.step(np.tanh(h).astype(np.float32))
        h = np.abs(np.concatenate(heads))
        det, _, _ = base.road_holding(SB3Actor(model, norm), range(10_000, 10_020), 10.0)
        smp, _, _ = base.road_holding(SB3Actor(model, norm, deterministic=False), range(10_000, 10_020), 10.0)
        print(f"step {step}: |action| > 0.95 on {np.mean(np.tanh(h) > 0.95):.3f} of the steps; |head| p50 / p90 / p99 "
              f"{np.percentile(h, 50):.2f} / {np.percentile(h, 90):.2f} / {np.percentile(h, 99):.2f}; selection RH "
              f"{det:+.2f} % deterministic, {smp:+.2f} % sampled", flush=True)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--diagnose":
        diagnose(argv[1], [int(s) for s in argv[2:]])
        return 0
    p = base.parser(__doc__)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="another PPO argument")
    p.add_argument("--late-floor", type=float, nargs=3, default=None, metavar=("START", "END", "FLOOR"))
    p.add_argument("--pi", default="64,64", help="the actor's hidden layers")
    p.add_argument("--stack", type=int, default=1)
    p.add_argument("--head-penalty", type=float, default=0.0)
    p.add_argument("--excess-penalty", type=float, default=None)
    p.add_argument("--action-range", type=float, default=None)
    p.add_argument("--beta", action="store_true")
    args = p.parse_args(argv)
    args.critic = "state"
    args.set = {k: float(v) if ("." in v or "e" in v) else int(v) for k, v in (a.split("=") for a in args.set)}
    args.pi = [int(w) for w in args.pi.split(",")]
    custom = {"policy_class": policy_class(args)}
    return base.run(args, build, lambda m, n: SB3Actor(m, n, args.stack), custom_objects=custom)


if __name__ == "__main__":
    raise SystemExit(main())
