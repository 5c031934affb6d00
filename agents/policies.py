"""A bounded action distribution for PPO: the tanh-squashed Gaussian.

SB3's PPO samples an unbounded Gaussian and clips the sample to the action bounds.  Beyond the
bounds a clipped action carries no gradient, so the Gaussian's mean is free to walk out of
[-1, 1] (agents/README.md: the airfoil then saturates and the policy stops acting on the wheel
hop).  :class:`SquashedMlpPolicy` is SB3's ``MlpPolicy`` with the action ``a = tanh(u)``,
``u ~ N(mu(obs), sigma)``: every sample is inside the bounds, the deterministic action is
``tanh(mu)`` (the weights-only format's ``"tanh"`` output, :mod:`agents.weights_only`), and the
log-density is that of the squashed variable (change of variables)::

    log p(a) = log N(u; mu, sigma) - sum_i log(1 - tanh(u_i)^2),   u = atanh(a)
    log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2 u))            (exact, stable for large |u|)

PPO stores the (squashed) action in its rollout buffer and recomputes its log-density at every
epoch, so ``u`` is recovered with ``atanh`` of an action clamped to ``|a| <= 1 - eps`` (float32:
|u| <= 8.3).  The Jacobian term is the same function of ``u`` for the old and the new policy, so
the probability ratio of PPO's clipped objective is the Gaussian's ratio of ``u``; the entropy has
no closed form (SB3 then uses ``-mean(log p)``, which with ``ent_coef: 0`` is not used).

Chosen by ``action_distribution: squashed_gaussian`` in a config's ``aero-bench`` section
(:class:`agents.config.RunSettings`; rl_zoo3 ignores that section and trains the clipped Gaussian).

A floor under the std (``aero-bench.log_std_min``): every policy class here takes ``log_std_min``
(:class:`LogStdFloorMixin`).

A privileged critic (``critic_observation: state``): every policy class here takes ``actor_inputs=k``.
The observation is then the sensors (its first k entries) followed by what only the simulator knows
(:class:`agents.envs.PrivilegedCriticVecEnv`); :class:`ActorCriticExtractor` feeds the actor the first k
entries and the value network all of them (an asymmetric actor-critic), so the actor, which is what is
deployed and exported, reads the sensors alone.
"""

from __future__ import annotations

import math

import numpy as np
import torch as th
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import MlpExtractor

LOG2 = math.log(2.0)


def log1m_tanh_sq(u: th.Tensor) -> th.Tensor:
    """``log(1 - tanh(u)^2)`` without cancellation: ``2 (log 2 - u - log(1 + exp(-2 u)))``."""
    return 2.0 * (LOG2 - u - th.logaddexp(th.zeros_like(u), -2.0 * u))


def atanh_clamped(a: th.Tensor) -> th.Tensor:
    """``atanh(a)`` with ``a`` clamped to ``[-1 + eps, 1 - eps]`` (eps: the dtype's machine epsilon)."""
    eps = th.finfo(a.dtype).eps
    return th.atanh(a.clamp(-1.0 + eps, 1.0 - eps))


class ActorCriticExtractor(th.nn.Module):
    """SB3's ``MlpExtractor`` with the actor on the first ``actor_inputs`` features, the critic on all.

    ``policy_net`` and ``value_net`` are SB3's own MLPs (so :func:`agents.weights_only.sb3_actor` reads the
    actor as it reads ``MlpExtractor``'s); ``net_arch`` is ``dict(pi=[...], vf=[...])`` or a list (both).
    """

    def __init__(self, feature_dim: int, actor_inputs: int, net_arch, activation_fn, device="auto") -> None:
        super().__init__()
        if not 0 < actor_inputs <= feature_dim:
            raise ValueError(f"actor_inputs must be in [1, {feature_dim}] (the observation's size), got {actor_inputs}")
        if isinstance(net_arch, dict):
            pi, vf = net_arch.get("pi", []), net_arch.get("vf", [])
        else:
            pi = vf = net_arch
        actor = MlpExtractor(actor_inputs, dict(pi=list(pi), vf=[]), activation_fn, device)
        critic = MlpExtractor(feature_dim, dict(pi=[], vf=list(vf)), activation_fn, device)
        self.actor_inputs = int(actor_inputs)
        self.policy_net, self.value_net = actor.policy_net, critic.value_net
        self.latent_dim_pi, self.latent_dim_vf = actor.latent_dim_pi, critic.latent_dim_vf

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.policy_net(features[:, :self.actor_inputs])

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        return self.value_net(features)


class ActorInputsMixin:
    """``actor_inputs=k`` (default None: SB3's shared-input MLPs): :class:`ActorCriticExtractor`."""

    def __init__(self, *args, actor_inputs: int | None = None, **kwargs) -> None:
        self.actor_inputs = None if actor_inputs is None else int(actor_inputs)
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        if self.actor_inputs is None:
            super()._build_mlp_extractor()
            return
        if not self.share_features_extractor:
            raise ValueError("actor_inputs needs share_features_extractor=True (one flat observation)")
        self.mlp_extractor = ActorCriticExtractor(self.features_dim, self.actor_inputs, self.net_arch,
                                                  self.activation_fn, self.device)

    def _get_constructor_parameters(self) -> dict:
        return {**super()._get_constructor_parameters(), "actor_inputs": self.actor_inputs}


class LogStdFloorMixin:
    """``log_std_min=m`` (default None: SB3's free log std): the Gaussian's log std is ``max(log_std, m)``.

    PPO's state-independent log std falls through training (configs/ppo.yml's from -0.5 to -2.6 over 13M steps:
    a std of 0.07), and the policy's mean then moves further per update at the same clip range; a floor keeps the
    exploration noise, and so the size of an update, bounded (agents/README.md, "A floor under the std").  Below
    the floor the parameter gets no gradient; the deterministic action (the mean, what is exported) is unchanged.
    """

    def __init__(self, *args, log_std_min: float | None = None, **kwargs) -> None:
        self.log_std_min = None if log_std_min is None else float(log_std_min)
        super().__init__(*args, **kwargs)

    def _get_action_dist_from_latent(self, latent_pi: th.Tensor):
        if self.log_std_min is None:
            return super()._get_action_dist_from_latent(latent_pi)
        return self.action_dist.proba_distribution(self.action_net(latent_pi), self.log_std.clamp(min=self.log_std_min))

    def _get_constructor_parameters(self) -> dict:
        return {**super()._get_constructor_parameters(), "log_std_min": self.log_std_min}


def with_critic_entries(obs, model):
    """``obs`` (N, d) with zeros appended up to ``model``'s observation size: the entries a privileged
    critic reads after the sensors (:class:`ActorCriticExtractor`'s actor ignores them); ``obs`` itself
    when the sizes agree."""
    obs = np.asarray(obs)
    extra = int(model.observation_space.shape[0]) - obs.shape[-1]
    if extra <= 0:
        return obs
    return np.concatenate([obs, np.zeros(obs.shape[:-1] + (extra,), dtype=obs.dtype)], axis=-1)


class TanhGaussianDistribution(DiagGaussianDistribution):
    """Diagonal Gaussian ``u`` squashed by ``tanh``; actions in (-1, 1).

    ``log_prob(a)`` is the density of the squashed action (see the module docstring); ``sample``
    and ``mode`` return ``tanh`` of the Gaussian's sample and mean.  ``entropy`` is None (no closed
    form).
    """

    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        u = atanh_clamped(actions)
        return super().log_prob(u) - log1m_tanh_sq(u).sum(dim=1)

    def entropy(self) -> th.Tensor | None:
        return None

    def sample(self) -> th.Tensor:
        return th.tanh(super().sample())

    def mode(self) -> th.Tensor:
        return th.tanh(super().mode())


class PrivilegedCriticMlpPolicy(LogStdFloorMixin, ActorInputsMixin, ActorCriticPolicy):
    """SB3's ``MlpPolicy`` (clipped Gaussian) that takes ``actor_inputs`` (:class:`ActorInputsMixin`) and
    ``log_std_min`` (:class:`LogStdFloorMixin`)."""


class SquashedMlpPolicy(LogStdFloorMixin, ActorInputsMixin, ActorCriticPolicy):
    """SB3's ``MlpPolicy`` (actor-critic, separate MLPs) with :class:`TanhGaussianDistribution`.

    The action space must be [-1, 1] in every dimension (the env's): ``squash_output`` is set, so
    SB3 maps the policy's output to the bounds with ``unscale_action`` (the identity there) instead
    of clipping it.  Takes ``MlpPolicy``'s keyword arguments (``net_arch``, ``activation_fn``,
    ``log_std_init``, ..., ``actor_inputs``; not ``use_sde`` or ``squash_output``).
    """

    def __init__(self, observation_space, action_space, lr_schedule, **kwargs) -> None:
        for k in ("use_sde", "squash_output"):
            if kwargs.get(k):
                raise ValueError(f"SquashedMlpPolicy does not take {k}=True (it squashes a plain Gaussian)")
        _check_unit_bounds(action_space, type(self).__name__)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build(self, lr_schedule) -> None:
        self.action_dist = TanhGaussianDistribution(get_action_dim(self.action_space))
        self._squash_output = True
        super()._build(lr_schedule)


class BoundedMeanMlpPolicy(LogStdFloorMixin, ActorInputsMixin, ActorCriticPolicy):
    """SB3's ``MlpPolicy`` (clipped Gaussian) whose mean is ``tanh`` of the action head: ``mu in (-1, 1)``.

    The samples ``mu + sigma eps`` are still clipped to the bounds by SB3, so the log-density is
    the plain Gaussian's (exact, no inversion), but the mean cannot walk out of the bounds, where a
    clipped action carries no gradient, and the deterministic action ``tanh(head)`` is the
    weights-only format's ``"tanh"`` output.  At most half of the samples of a state saturate at
    one bound (the mean's side); an unbounded mean lets the policy push ever more of them there,
    the stochastic policy's optimum, not the deterministic one's (agents/README.md).  The action
    space must be [-1, 1].
    """

    def __init__(self, observation_space, action_space, lr_schedule, **kwargs) -> None:
        if kwargs.get("use_sde") or kwargs.get("squash_output"):
            raise ValueError("BoundedMeanMlpPolicy does not take use_sde=True or squash_output=True")
        _check_unit_bounds(action_space, type(self).__name__)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)  # the head's Linear is initialised and in the optimiser already
        self.action_net = th.nn.Sequential(self.action_net, th.nn.Tanh())


def _check_unit_bounds(action_space, name: str) -> None:
    low, high = action_space.low, action_space.high
    if not (th.as_tensor(low == -1.0).all() and th.as_tensor(high == 1.0).all()):
        raise ValueError(f"{name} needs the action bounds [-1, 1], got [{low}, {high}]")
