"""Shared by tests/test_residual.py and tests/test_observer.py: a constant actor, and the check that the training
wrapper's features are the ones the shipped agent computes from the same sensors."""

from __future__ import annotations

import numpy as np


class ConstantActor:
    """An actor that always outputs ``r``."""

    name = "constant"

    def __init__(self, r: float) -> None:
        self.r = r

    def predict(self, features, state=None, episode_start=None, deterministic=True):
        return np.full((features.shape[0], 1), self.r, dtype=np.float32), None


def check_the_wrapper_sees_what_the_agent_sees(front: dict, n_features: int) -> None:
    """Three cars for 12 steps (episodes of 0.05 s: resets included): the wrapper of ``front`` (a run's front-end
    entries) and the agent on the plain env get the same features and drive the same cars."""
    from agents.envs import make_training_vec_env
    from agents.residual import FrontEndAgent, front_of

    kw = {"duration_s": 0.05, "record_metrics": False}
    venv = make_training_vec_env(kw, 3, 5, backend="native", reward_baseline="passive_twin", front=front)
    plain = make_training_vec_env(kw, 3, 5, backend="native", reward_baseline="passive_twin")
    assert venv.observation_space.shape == (n_features,)
    agent, state = FrontEndAgent(ConstantActor(0.3), front_of(front)), None
    f, o = venv.reset(), plain.reset()
    start = np.ones(3, bool)
    for _ in range(12):
        ref, _, _ = agent.front.features(o, state, start)
        np.testing.assert_array_equal(f, ref)
        a, state = agent.predict(o, state, start)
        f, _, d, _ = venv.step(np.full((3, 1), 0.3, np.float32))
        o, _, _, _ = plain.step(a)
        start = d


def front_config(tmp_path, algo: str, env_id: str, run: dict) -> str:
    """A minimal config of ``algo`` on ``env_id`` with the ``aero-bench`` section ``run`` (native backend)."""
    import yaml

    data = {env_id: {"n_timesteps": 1000, "policy": "MlpPolicy", "n_envs": 2},
            "aero-bench": {"backend": "native", **run}}
    p = tmp_path / f"{algo}.yml"
    p.write_text(yaml.safe_dump(data))
    return str(p)


def shrunk_config(tmp_path, source: str, name: str, **section) -> str:
    """``configs/<source>`` shrunk to a tiny PPO run (2 cars, 1 s episodes, 1024 steps) written to ``tmp_path/name``;
    ``section``: further keys of its environment section."""
    from pathlib import Path

    import yaml

    data = yaml.safe_load((Path(__file__).resolve().parent.parent / "configs" / source).read_text())
    env_id = next(k for k in data if k != "aero-bench")
    data[env_id].update(n_timesteps=1024, n_envs=2, n_steps=256, batch_size=128, n_epochs=2, **section)
    data[env_id]["env_kwargs"]["duration_s"] = 1.0
    data["aero-bench"].update(eval_freq=512, n_eval_episodes=2, eval_duration_s=1.0, checkpoint_freq=512)
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(p)
