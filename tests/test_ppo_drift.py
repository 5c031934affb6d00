"""``aero-bench.learning_rate_floor``: validation naming the field, the schedule's closed form, and that
SB3 trains with it (a fresh run and a resumed one read the same rate at the same step)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

pytest.importorskip("stable_baselines3")

from agents.config import ConfigError, load_config  # noqa: E402
from agents.schedules import FloorSchedule  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ENV = "AeroQuarterCar-v0"


def _write(tmp_path: Path, run: dict, section: dict | None = None) -> Path:
    data = {ENV: {"n_timesteps": 1000, "policy": "MlpPolicy", "learning_rate": 3e-4, **(section or {})},
            "aero-bench": run}
    p = tmp_path / "bad.yml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("run, section, algo, needles", [
    ({"learning_rate_floor": 3e-5}, None, "ppo", ["aero-bench.learning_rate_floor", "[floor, steps]", "3e-05"]),
    ({"learning_rate_floor": [0.0, 1000]}, None, "ppo", ["aero-bench.learning_rate_floor", "floor > 0"]),
    ({"learning_rate_floor": [-1e-5, 1000]}, None, "ppo", ["aero-bench.learning_rate_floor", "-1e-05"]),
    ({"learning_rate_floor": [3e-5, 0]}, None, "ppo", ["aero-bench.learning_rate_floor", "steps"]),
    ({"learning_rate_floor": [3e-5, 10.5]}, None, "ppo", ["aero-bench.learning_rate_floor", "10.5"]),
    ({"learning_rate_floor": [3e-5, "1e6"]}, None, "ppo", ["aero-bench.learning_rate_floor", "'1e6'"]),
    ({"learning_rate_floor": [1e-3, 1000]}, None, "ppo", ["aero-bench.learning_rate_floor", "above learning_rate"]),
    ({"learning_rate_floor": [3e-5, 1000]}, {"learning_rate": "lin_3e-4"}, "ppo",
     ["aero-bench.learning_rate_floor", "numeric learning_rate", "lin_3e-4"]),
    ({"learning_rate_floor": [3e-5, 1000]}, None, "sac", ["aero-bench.learning_rate_floor", "only for ppo", "sac"]),
])
def test_learning_rate_floor_errors_name_the_field(tmp_path, run, section, algo, needles):
    with pytest.raises(ConfigError) as e:
        load_config(_write(tmp_path, run, section), algo)
    for n in needles:
        assert n in str(e.value), (n, str(e.value))


def test_learning_rate_floor_is_parsed(tmp_path):
    cfg = load_config(_write(tmp_path, {"learning_rate_floor": [3e-5, 1e6]}), "ppo")
    assert cfg.run.learning_rate_floor == [3e-5, 1_000_000]
    assert load_config(_write(tmp_path, {}), "ppo").run.learning_rate_floor is None


def test_floor_schedule_closed_form():
    s = FloorSchedule(start=3e-4, floor=3e-5, steps=1000, total=4000)
    # SB3's progress_remaining = 1 - t / total
    for t, want in [(0, 3e-4), (500, 1.65e-4), (1000, 3e-5), (2500, 3e-5), (4000, 3e-5)]:
        assert s(1.0 - t / 4000) == pytest.approx(want, rel=1e-12), t
        assert s.at_step(t) == pytest.approx(want, rel=1e-12), t
    # the same step gives the same rate whatever the learn call's total (a resumed run)
    assert FloorSchedule(3e-4, 3e-5, 1000, 8000)(1.0 - 500 / 8000) == pytest.approx(s.at_step(500), rel=1e-12)
    with pytest.raises(ValueError, match="floor"):
        FloorSchedule(3e-4, 0.0, 1000, 4000)
    with pytest.raises(ValueError, match="steps"):
        FloorSchedule(3e-4, 3e-5, 0, 4000)


def _lr(run_dir: Path, step: int) -> float:
    """The optimiser's learning rate in checkpoint ``step`` (saved before that step's update: the rate of
    the update after the previous rollout)."""
    from stable_baselines3 import PPO

    from agents.checkpoints import step_name

    model = PPO.load(run_dir / "checkpoints" / step_name(step) / "model.zip", device="cpu")
    return float(model.policy.optimizer.param_groups[0]["lr"])


def test_training_uses_the_floor_and_a_resume_continues_it(tmp_path):
    """A short run of the shipped config whose rate falls over 4 rollouts r: SB3's optimiser holds
    3e-4 - (t / 4r) 2e-4 at the update after step t, in the first session and after a resume."""
    from agents.train import train

    data = yaml.safe_load((ROOT / "configs" / "ppo.yml").read_text())
    r = data[ENV]["n_envs"] * data[ENV]["n_steps"]
    data[ENV]["learning_rate"] = 3e-4
    data["aero-bench"].update(eval_freq=100 * r, n_eval_episodes=2, eval_duration_s=1.0, checkpoint_freq=r,
                              keep_checkpoints=10, learning_rate_floor=[1e-4, 4 * r])
    p = tmp_path / "ppo.yml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    run_dir = tmp_path / "run"
    quiet = {"progress_bar": False, "argv": ["test"], "log": lambda msg: None}
    assert train(algo="ppo", config=p, seed=1, timesteps=2 * r, run_dir=run_dir, **quiet).num_timesteps == 2 * r
    assert _lr(run_dir, 2 * r) == pytest.approx(2.5e-4, rel=1e-9)  # the update at t = r
    assert train(resume=run_dir, timesteps=5 * r, **quiet).num_timesteps == 5 * r
    assert _lr(run_dir, 4 * r) == pytest.approx(1.5e-4, rel=1e-9)  # t = 3r, in the resumed session
    assert _lr(run_dir, 5 * r) == pytest.approx(1e-4, rel=1e-9)  # t = 4r: the floor
