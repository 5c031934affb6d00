"""PPO's squashed Gaussian (agents/policies.py): bounds, log-density, SB3 and weights-only parity."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
import torch as th  # noqa: E402

from agents.policies import (  # noqa: E402
    BoundedMeanMlpPolicy,
    SquashedMlpPolicy,
    TanhGaussianDistribution,
    log1m_tanh_sq,
)


def _dist(mean, log_std):
    d = TanhGaussianDistribution(1)
    return d.proba_distribution(th.tensor(mean, dtype=th.float64).reshape(-1, 1),
                                th.tensor([log_std], dtype=th.float64))


def test_samples_stay_in_bounds_even_for_a_mean_far_outside():
    th.manual_seed(0)
    for mean in (-6.0, 0.0, 0.4, 6.0):
        d = TanhGaussianDistribution(1).proba_distribution(th.full((20_000, 1), mean), th.tensor([0.5]))
        a = d.sample()
        assert a.abs().max() <= 1.0 and th.isfinite(d.log_prob(a)).all()
        assert abs(float(d.mode()[0, 0]) - math.tanh(mean)) < 1e-6
    # the far-out mean saturates the squash, but never crosses the bound
    assert float(TanhGaussianDistribution(1).proba_distribution(th.full((1, 1), 6.0), th.tensor([0.0]))
                 .sample().max()) <= 1.0


def test_log1m_tanh_sq_is_exact_and_finite():
    u = th.linspace(-30, 30, 601, dtype=th.float64)
    ref = -2.0 * th.log(th.cosh(u))  # 1 - tanh^2 = 1 / cosh^2
    assert th.allclose(log1m_tanh_sq(u), ref, rtol=1e-12, atol=1e-12)
    assert th.isfinite(log1m_tanh_sq(u)).all()
    assert abs(float(log1m_tanh_sq(th.tensor(30.0, dtype=th.float64))) - (2 * math.log(2) - 60)) < 1e-9


@pytest.mark.parametrize("mean, log_std", [(0.0, 0.0), (0.7, -1.0), (-1.5, -0.5), (2.5, -1.0)])
def test_log_prob_is_the_change_of_variables_density(mean, log_std):
    """log p(a) = log N(atanh a; mu, sigma) - log(1 - a^2), and p integrates to 1 over (-1, 1)."""
    d = _dist([mean], log_std)
    sigma = math.exp(log_std)
    a = th.tensor([[-0.95], [-0.3], [0.0], [0.5], [0.99]], dtype=th.float64)
    u = np.arctanh(a.numpy()[:, 0])
    ref = (-0.5 * ((u - mean) / sigma) ** 2 - math.log(sigma) - 0.5 * math.log(2 * math.pi)
           - np.log(1 - a.numpy()[:, 0] ** 2))
    np.testing.assert_allclose(d.log_prob(a).numpy(), ref, rtol=0, atol=1e-9)
    # normalised: integrate over u (a = tanh u), where p(a) da = N(u) du, on a fine grid
    ug = th.linspace(mean - 12 * sigma, mean + 12 * sigma, 200_001, dtype=th.float64)
    ag = th.tanh(ug).reshape(-1, 1)
    inside = ag.abs()[:, 0] < 1 - 1e-12
    dens = th.exp(_dist([mean] * int(inside.sum()), log_std).log_prob(ag[inside]))
    da = (1 - th.tanh(ug[inside]) ** 2)  # da/du
    total = float(th.trapezoid(dens * da, ug[inside]))
    assert abs(total - 1.0) < 1e-4
    # and agrees with torch's own transformed distribution
    tdist = th.distributions.TransformedDistribution(th.distributions.Normal(mean, sigma),
                                                     [th.distributions.TanhTransform()])
    # (torch's is float32)
    np.testing.assert_allclose(d.log_prob(a).numpy(), tdist.log_prob(a[:, 0]).numpy(), rtol=1e-6, atol=1e-6)


def test_ppo_with_the_squashed_policy_acts_in_bounds_and_exports_as_tanh(tmp_path):
    from stable_baselines3 import PPO

    from aero_env.sb3 import AeroSB3VecEnv
    from agents.weights_only import export_sb3, load_agent

    env = AeroSB3VecEnv(8, duration_s=1.0)
    model = PPO(SquashedMlpPolicy, env, n_steps=64, batch_size=128, n_epochs=2, seed=0, device="cpu",
                policy_kwargs=dict(net_arch=[16, 16], log_std_init=1.0))
    model.learn(1024)
    obs = np.random.default_rng(0).normal(size=(256, 8)).astype(np.float32) * 5
    stoch, _ = model.predict(obs, deterministic=False)
    det, _ = model.predict(obs, deterministic=True)
    assert np.abs(stoch).max() <= 1.0 and np.abs(det).max() <= 1.0
    with th.no_grad():
        mean = model.policy.get_distribution(th.as_tensor(obs)).distribution.mean.numpy()
    np.testing.assert_allclose(det, np.tanh(mean), atol=1e-6)
    # the rollout buffer holds squashed actions (what the log-density is evaluated at)
    assert np.abs(model.rollout_buffer.actions).max() <= 1.0
    policy = load_agent(export_sb3(model, tmp_path / "sq.json", name="sq"))
    assert policy.manifest["output"] == "tanh"
    np.testing.assert_allclose(policy.predict(obs)[0], det, atol=1e-5)
    env.close()


def test_bounded_mean_policy_keeps_its_mean_inside_and_exports_as_tanh(tmp_path):
    """The mean is tanh of the head (inside the bounds for any observation); the log-density is the
    plain Gaussian's at the stored (clipped-to-bounds by SB3 only for the env) sample; the weights-only
    export's "tanh" output gives SB3's deterministic actions."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.distributions import DiagGaussianDistribution

    from aero_env.sb3 import AeroSB3VecEnv
    from agents.weights_only import export_sb3, load_agent

    env = AeroSB3VecEnv(8, duration_s=1.0)
    model = PPO(BoundedMeanMlpPolicy, env, n_steps=64, batch_size=128, n_epochs=2, seed=0, device="cpu",
                policy_kwargs=dict(net_arch=[16, 16]))
    with th.no_grad():  # a head that would put an unbounded mean far outside
        model.policy.action_net[0].weight.mul_(1e4)
    model.learn(1024)
    obs = np.random.default_rng(1).normal(size=(512, 8)).astype(np.float32) * 5
    with th.no_grad():
        dist = model.policy.get_distribution(th.as_tensor(obs))
        mean = dist.distribution.mean
        assert isinstance(dist, DiagGaussianDistribution) and mean.abs().max() <= 1.0
        latent = model.policy.mlp_extractor.forward_actor(model.policy.extract_features(th.as_tensor(obs)))
        assert model.policy.action_net[0](latent).abs().max() > 10.0  # the head alone would be far outside
        a = dist.sample()
        ref = th.distributions.Normal(mean, dist.distribution.stddev).log_prob(a).sum(dim=1)
        assert th.allclose(dist.log_prob(a), ref, atol=1e-5)
    det, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(det, mean.numpy(), atol=1e-6)
    policy = load_agent(export_sb3(model, tmp_path / "bm.json", name="bm"))
    assert policy.manifest["output"] == "tanh"
    np.testing.assert_allclose(policy.predict(obs)[0], det, atol=1e-5)
    env.close()


def test_squashed_policy_refuses_other_bounds_and_sde():
    import gymnasium as gym

    obs = gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
    with pytest.raises(ValueError, match=r"\[-1, 1\]"):
        SquashedMlpPolicy(obs, gym.spaces.Box(-2.0, 2.0, (1,), np.float32), lambda _: 1e-3)
    with pytest.raises(ValueError, match="use_sde"):
        SquashedMlpPolicy(obs, gym.spaces.Box(-1.0, 1.0, (1,), np.float32), lambda _: 1e-3, use_sde=True)
    with pytest.raises(ValueError, match=r"\[-1, 1\]"):
        BoundedMeanMlpPolicy(obs, gym.spaces.Box(0.0, 2.0, (1,), np.float32), lambda _: 1e-3)
