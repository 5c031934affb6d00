"""The passive-twin reward baseline used for training (agents.envs.PassiveBaselineReward)."""

from __future__ import annotations

import numpy as np
import pytest

from agents.envs import make_training_vec_env


def test_passive_policy_earns_exactly_zero_across_resets():
    venv = make_training_vec_env({"duration_s": 0.5, "record_metrics": False}, 2, seed=3,
                                 reward_baseline="passive_twin")
    venv.reset()
    total = 0.0
    for _ in range(250):  # 2.5 episodes of 100 steps: the twin follows the resets
        _, r, _, infos = venv.step(np.zeros((2, 1)))
        total += float(np.abs(r).sum())
        assert infos[0]["passive_reward"] < 0.0  # the subtracted term is the real passive reward
    assert total == 0.0


def test_shaped_return_is_the_improvement_over_passive():
    """Episode mean of the shaped reward = mean reward - the passive car's mean reward."""
    kw = {"duration_s": 2.0, "record_metrics": False}
    plain = make_training_vec_env(kw, 1, seed=11)
    shaped = make_training_vec_env(kw, 1, seed=11, reward_baseline="passive_twin")
    passive = make_training_vec_env(kw, 1, seed=11)
    for v in (plain, shaped, passive):
        v.reset()
    rng = np.random.default_rng(0)
    acc = np.zeros(3)
    for _ in range(400):
        a = rng.uniform(-1, 1, (1, 1))
        acc[0] += plain.step(a)[1][0]
        acc[1] += shaped.step(a)[1][0]
        acc[2] += passive.step(np.zeros((1, 1)))[1][0]
    # SB3 buffers rewards as float32: each step rounds at ~6e-8 relative
    assert acc[1] == pytest.approx(acc[0] - acc[2], rel=1e-5)
    assert acc[1] != 0.0


def test_unknown_reward_baseline_is_named():
    with pytest.raises(ValueError, match="reward_baseline"):
        make_training_vec_env({}, 1, seed=0, reward_baseline="twin")
