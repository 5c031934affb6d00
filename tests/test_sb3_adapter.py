"""The stable-baselines3 adapter (issue 4): SB3's VecEnv semantics, and PPO through the adapter
sees exactly the transitions it sees through ``DummyVecEnv`` over single envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize  # noqa: E402

import aero_env  # noqa: E402, F401
from aero_env.sb3 import AeroSB3VecEnv  # noqa: E402

ENV_ID = "AeroQuarterCar-v0"


def dummy(n: int, **kw) -> DummyVecEnv:
    return DummyVecEnv([lambda: gym.make(ENV_ID, **kw) for _ in range(n)])


class Recorder(BaseCallback):
    """Every transition PPO collects: (action, reward, done, next observation, infos)."""

    def __init__(self):
        super().__init__()
        self.steps = []

    def _on_step(self) -> bool:
        loc = self.locals
        self.steps.append((loc["actions"].copy(), loc["rewards"].copy(), loc["dones"].copy(),
                           loc["new_obs"].copy(), [dict(i) for i in loc["infos"]]))
        return True


def _train(env, steps: int, seed: int = 7):
    rec = Recorder()
    model = PPO("MlpPolicy", env, seed=seed, n_steps=128, batch_size=128, n_epochs=2, device="cpu", verbose=0)
    model.learn(steps, callback=rec)
    return model, rec.steps


def test_ppo_sees_the_same_transitions_as_through_dummy_vec_env():
    """4 envs, 0.5 s episodes (100 steps), 3 PPO updates: episode ends and auto-resets
    inside every rollout.  Observations, actions, rewards, dones, terminal observations,
    truncation flags and metrics agree; so do the trained weights (bit for bit)."""
    kw = {"duration_s": 0.5}
    ma, ta = _train(AeroSB3VecEnv(4, **kw), 3 * 4 * 128)
    md, td = _train(dummy(4, **kw, metrics="streaming"), 3 * 4 * 128)  # the adapter's default metrics
    assert len(ta) == len(td) == 3 * 128
    ends = 0
    for (aa, ra, da, oa, ia), (ad, rd, dd, od, id_) in zip(ta, td, strict=True):
        assert aa.tobytes() == ad.tobytes()
        assert ra.dtype == rd.dtype == np.float32 and ra.tobytes() == rd.tobytes()
        assert (da == dd).all()
        assert oa.dtype == od.dtype and oa.tobytes() == od.tobytes()
        for i in np.flatnonzero(dd):
            ends += 1
            assert ia[i]["TimeLimit.truncated"] is True and id_[i]["TimeLimit.truncated"] is True
            assert ia[i]["terminal_observation"].tobytes() == id_[i]["terminal_observation"].tobytes()
            ma_i, md_i = ia[i]["metrics"], id_[i]["metrics"]
            assert set(md_i) <= set(ma_i)
            for k, v in md_i.items():
                if isinstance(v, float):
                    assert ma_i[k] == pytest.approx(v, rel=1e-12, abs=1e-12), k
                else:
                    assert ma_i[k] == v, k
        for i in np.flatnonzero(~dd):
            assert "terminal_observation" not in ia[i]
    assert ends == 4 * (3 * 128 // 100)
    for pa, pd in zip(ma.policy.parameters(), md.policy.parameters(), strict=True):
        assert pa.detach().numpy().tobytes() == pd.detach().numpy().tobytes()


def test_seed_and_reset_follow_dummy_vec_env():
    a, d = AeroSB3VecEnv(3, duration_s=0.5), dummy(3, duration_s=0.5)
    assert a.seed(11) == d.seed(11) == [11, 12, 13]
    oa, od = a.reset(), d.reset()
    assert oa.tobytes() == od.tobytes()
    # a reset without a pending seed continues each car's generator: a new road, as in DummyVecEnv
    oa2, od2 = a.reset(), d.reset()
    assert oa2.tobytes() == od2.tobytes() and oa2.tobytes() != oa.tobytes()
    # each car i is the single env seeded 11 + i
    single = gym.make(ENV_ID, duration_s=0.5)
    a.seed(11)
    assert a.reset()[1].tobytes() == single.reset(seed=12)[0].tobytes()


def test_vec_env_api():
    env = AeroSB3VecEnv(5, duration_s=0.5)
    assert env.num_envs == 5 and env.observation_space.shape == (8,) and env.action_space.shape == (1,)
    assert env.get_attr("num_envs") == [5] * 5 and env.get_attr("num_envs", indices=[1, 3]) == [5, 5]
    assert env.get_attr("render_mode") == [None] * 5
    env.set_attr("custom_flag", 3)
    assert env.get_attr("custom_flag", indices=2) == [3]
    env.seed(0)
    env.reset()
    assert env.env_method("close_extras", indices=[0, 1]) == [None, None]
    assert env.env_is_wrapped(gym.Wrapper) == [False] * 5
    obs, rew, done, infos = env.step(np.zeros((5, 1), np.float32))
    assert obs.shape == (5, 8) and obs.dtype == np.float32 and rew.dtype == np.float32
    assert not done.any() and infos == [{}] * 5
    with pytest.raises(NotImplementedError, match="does not render"):
        env.render()
    with pytest.raises(NotImplementedError, match="does not render"):
        env.get_images()
    with pytest.raises(TypeError, match="same step"):
        AeroSB3VecEnv(2, autoreset_mode="NextStep")


def test_episode_end_infos_and_wrappers():
    inner = AeroSB3VecEnv(3, duration_s=0.5, randomize={"speed_kmh": (150, 250)})
    env = VecNormalize(inner, norm_reward=False)
    env.seed(5)
    env.reset()
    for _ in range(100):
        speeds = inner.venv.core.speed_kmh.copy()
        _, _, done, infos = env.step(np.full((3, 1), 0.5, np.float32))
    assert done.all()
    for i, info in enumerate(infos):
        m = info["metrics"]
        assert info["TimeLimit.truncated"] is True and info["terminal_observation"].shape == (8,)
        assert m["road_model"] == "shaped" and np.isfinite(m["J_RH"]) and m["alpha_saturation_fraction"] == 0.0
        # the condition reported is the finished episode's, not the one just drawn
        assert m["speed_kmh"] == speeds[i]
    assert inner.venv.core.t.tolist() == [0, 0, 0]
    assert (inner.venv.core.speed_kmh != speeds).any()
