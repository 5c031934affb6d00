"""``aero-bench.eval_conditions`` and configs/ppo_generalist.yml: validation naming the field, the
evaluation environments it makes, and that the generalist trains and selects over suite v3's grid."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

pytest.importorskip("stable_baselines3")

from agents.config import ConfigError, load_config  # noqa: E402
from agents.train import eval_conditions_kwargs, eval_env_kwargs  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ENV = "AeroQuarterCar-v0"
GRID_KEYS = ("speed_kmh", "iri", "airfoil_area")


def _write(tmp_path: Path, run: dict, env_kwargs: dict | None = None, algo_keys: dict | None = None) -> Path:
    sec = {"n_timesteps": 1000, "policy": "MlpPolicy", **(algo_keys or {})}
    if env_kwargs is not None:
        sec["env_kwargs"] = env_kwargs
    p = tmp_path / "bad.yml"
    p.write_text(yaml.safe_dump({ENV: sec, "aero-bench": run}))
    return p


@pytest.mark.parametrize("conditions, needles", [
    ([], ["aero-bench.eval_conditions", "non-empty list"]),
    ({"speed_kmh": 150}, ["aero-bench.eval_conditions", "list"]),
    ([{"sped_kmh": 150}], ["aero-bench.eval_conditions", "speed_kmh", "sped_kmh"]),
    ([{"speed_kmh": "fast"}], ["aero-bench.eval_conditions", "'fast'"]),
    ([{}], ["aero-bench.eval_conditions", "[{}]"]),
    ([{"speed_kmh": 150}, {"iri": -1.0}], ["aero-bench.eval_conditions[1]", "iri", "-1.0"]),
])
def test_eval_conditions_errors_name_the_field(tmp_path, conditions, needles):
    with pytest.raises(ConfigError) as e:
        load_config(_write(tmp_path, {"eval_conditions": conditions}), "ppo")
    for n in needles:
        assert n in str(e.value), (n, str(e.value))


def test_eval_conditions_lay_each_condition_over_the_training_kwargs_without_randomize(tmp_path):
    kw = {"speed_kmh": 200.0, "iri": 3.5, "duration_s": 10.0, "randomize": {"speed_kmh": [150.0, 250.0]}}
    run = {"eval_duration_s": 5.0, "eval_conditions": [{"speed_kmh": 150}, {"iri": 2, "airfoil_area": 0.05}]}
    cfg = load_config(_write(tmp_path, run, kw), "ppo")
    got = eval_conditions_kwargs(cfg)
    base = {"speed_kmh": 200.0, "iri": 3.5, "duration_s": 5.0, "record_metrics": True}
    assert got == [{**base, "speed_kmh": 150.0}, {**base, "iri": 2.0, "airfoil_area": 0.05}]
    # without eval_conditions: the one training condition, randomize included (a draw per road)
    plain = load_config(_write(tmp_path, {"eval_duration_s": 5.0}, kw), "ppo")
    assert eval_conditions_kwargs(plain) == [eval_env_kwargs(plain)]
    assert eval_env_kwargs(plain)["randomize"] == {"speed_kmh": [150.0, 250.0]}


def test_generalist_config_is_ppo_yml_over_suite_v3_grid():
    """configs/ppo_generalist.yml: configs/ppo.yml's algorithm, randomised over the ranges of suite v3's
    quarter-car grid and selected on exactly its 7 conditions."""
    gen = load_config(ROOT / "configs" / "ppo_generalist.yml", "ppo")
    ppo = load_config(ROOT / "configs" / "ppo.yml", "ppo")
    assert gen.hyperparams == ppo.hyperparams and gen.policy_kwargs_text == ppo.policy_kwargs_text
    assert gen.run.action_distribution == ppo.run.action_distribution and gen.n_envs == ppo.n_envs
    suite = yaml.safe_load((ROOT / "aero_bench" / "suites" / "suite_v3.yml").read_text())
    quarter = next(v for v in suite["vehicles"] if v["id"] == "quarter_car")
    grid = [{k: float(c[k]) for k in GRID_KEYS} for c in quarter["conditions"]]
    rnd = gen.env_kwargs["randomize"]
    for k in GRID_KEYS:
        values = [g[k] for g in grid]
        assert rnd[k] == [min(values), max(values)], k
    selected = [{k: float(kw[k]) for k in GRID_KEYS} for kw in eval_conditions_kwargs(gen)]
    assert sorted(map(str, selected)) == sorted(map(str, grid))
    assert all("randomize" not in kw for kw in eval_conditions_kwargs(gen))


def test_a_short_generalist_run_selects_on_the_grid(tmp_path):
    """configs/ppo_generalist.yml shrunk to one rollout: the run records the 7 conditions, and its
    evaluator runs every one of them on the same held-out roads (7 x the episodes of one condition)."""
    import json

    from stable_baselines3 import PPO

    from agents.train import make_evaluator, train

    data = yaml.safe_load((ROOT / "configs" / "ppo_generalist.yml").read_text())
    r = data[ENV]["n_envs"] * data[ENV]["n_steps"]
    data[ENV]["n_timesteps"] = r
    data["aero-bench"].update(eval_freq=r, n_eval_episodes=2, eval_duration_s=1.0, checkpoint_freq=r)
    p = tmp_path / "gen.yml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    res = train(algo="ppo", config=p, seed=2, run_dir=tmp_path / "run", progress_bar=False, argv=["test"],
                log=lambda msg: None)
    assert res.status == "completed"
    record = json.loads((res.run_dir / "run.json").read_text())
    assert len(record["eval_conditions"]) == 7
    assert {c["speed_kmh"] for c in record["eval_conditions"]} == {150.0, 200.0, 250.0}
    from agents.checkpoints import step_name

    model = PPO.load(res.run_dir / "checkpoints" / step_name(r) / "model.zip", device="cpu")
    summary = make_evaluator(load_config(p, "ppo"))(model)
    assert summary["episodes"] == 7 * 2
