"""The shipped PPO config learns: it trains on the native vector env and a short run improves J_RH."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
import yaml

pytest.importorskip("stable_baselines3")

from agents.config import load_config  # noqa: E402
from agents.train import train  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ENV = "AeroQuarterCar-v0"


def test_shipped_ppo_config_is_native_with_a_bounded_mean():
    cfg = load_config(ROOT / "configs" / "ppo.yml", "ppo")
    assert cfg.run.backend == "native" and cfg.n_envs >= 64
    assert cfg.run.action_distribution == "bounded_mean_gaussian"
    from agents.policies import BoundedMeanMlpPolicy

    assert cfg.policy_class() is BoundedMeanMlpPolicy


def test_short_native_run_improves_j_rh_over_its_initial_policy(tmp_path):
    """The shipped configs/ppo.yml, unchanged but for the step count and a cheaper evaluation: eight
    rollouts on the native backend take the held-out J_RH well below the initial policy's (~1)."""
    data = yaml.safe_load((ROOT / "configs" / "ppo.yml").read_text())
    steps = 8 * data[ENV]["n_envs"] * data[ENV]["n_steps"]  # 8 rollouts (4 gained 1.98 points with the observer)
    data[ENV]["n_timesteps"] = steps
    data["aero-bench"].update(eval_freq=steps, n_eval_episodes=8, eval_duration_s=5.0, checkpoint_freq=steps)
    p = tmp_path / "ppo.yml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    res = train(algo="ppo", config=p, seed=3, run_dir=tmp_path / "run", progress_bar=False, argv=["test"],
                log=lambda msg: None)
    assert res.status == "completed" and res.num_timesteps == steps
    with open(res.run_dir / "eval.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    first, last = float(rows[0]["J_RH"]), float(rows[-1]["J_RH"])
    assert int(rows[0]["timesteps"]) == 0 and int(rows[-1]["timesteps"]) == steps
    assert abs(first - 1.0) < 0.01  # the initial policy is about passive (mean action ~0)
    assert last < first - 0.02, (first, last)  # > 2 points of road holding gained


def test_iqm_band_of_learning_curves():
    from agents.plot import iqm_band

    xs = [[0.0, 10.0, 20.0], [0.0, 5.0, 25.0], [0.0, 10.0, 20.0], [1.0, 10.0, 20.0], [0.0, 10.0, 30.0]]
    ys = [[x / 10 for x in xr] for xr in xs]  # every curve is y = x / 10, sampled differently
    g, m, lo, hi = iqm_band(xs, ys, n=11)
    assert g[0] == 1.0 and g[-1] == 20.0  # the common range
    for x, v, a, b in zip(g, m, lo, hi, strict=True):
        assert abs(v - x / 10) < 1e-12 and abs(a - v) < 1e-12 and abs(b - v) < 1e-12
    # one outlying seed moves the mean but not the IQM of 5 (one value cut at each end)
    ys2 = [list(y) for y in ys]
    ys2[0] = [100.0 * v for v in ys2[0]]
    _, m2, lo2, hi2 = iqm_band(xs, ys2, n=11)
    assert abs(m2[-1] - 2.0) < 1e-12 and lo2[-1] <= m2[-1] <= hi2[-1] and hi2[-1] > 2.0
