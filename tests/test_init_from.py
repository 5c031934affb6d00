"""``aero-bench train --init-from MODEL --trust-pickle`` (agents.init_from): a new run starts from a model's weights
and observation statistics; the source is checked against the config before anything is written, and opened
only when trusted."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

import aero_bench  # noqa: E402, F401  (registers the observer "kalman")
from agents.config import ConfigError  # noqa: E402
from agents.train import plan_run, train  # noqa: E402
from front_end_helpers import shrunk_config  # noqa: E402



@pytest.fixture(scope="module")
def source_run(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("src")
    res = train(algo="ppo", config=shrunk_config(tmp, "ppo.yml", "ppo.yml"), seed=0, run_dir=tmp / "run",
                progress_bar=False, argv=["t"], log=lambda msg: None)
    assert res.status == "completed"
    return res.run_dir


def test_a_run_from_a_model_starts_with_its_weights_and_statistics(source_run, tmp_path):
    import numpy as np
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.train import _new_model, training_env
    from agents.weights_only import load_sb3_trusted

    cfg = shrunk_config(tmp_path, "ppo_generalist.yml", "gen.yml")
    plan = plan_run("ppo", cfg, 3, run_dir=tmp_path / "ft", init_from=source_run, trust_pickle=True)
    model, venv = _new_model(plan, training_env(plan.cfg, 3))
    after_init = torch.get_rng_state()
    src, vn, _ = load_sb3_trusted(source_run)
    for (k, a), (k2, b) in zip(model.policy.state_dict().items(), src.policy.state_dict().items(), strict=True):
        assert k == k2 and torch.equal(a, b), k
    assert isinstance(venv, VecNormalize) and venv.training
    np.testing.assert_array_equal(venv.obs_rms.mean, vn.obs_rms.mean)
    np.testing.assert_array_equal(venv.obs_rms.var, vn.obs_rms.var)
    assert venv.obs_rms.count == vn.obs_rms.count
    # the run's own draws are those of a run without --init-from (the load forks the torch generator)
    plain = plan_run("ppo", cfg, 3, run_dir=tmp_path / "plain")
    m2, _ = _new_model(plain, training_env(plain.cfg, 3))
    assert torch.equal(torch.get_rng_state(), after_init)
    assert any(not torch.equal(a, b) for a, b in zip(model.policy.parameters(), m2.policy.parameters(),
                                                     strict=True))


def test_the_run_records_its_source_and_its_step_0_is_the_source(source_run, tmp_path):
    from agents.weights_only import sha256_file

    cfg = shrunk_config(tmp_path, "ppo_generalist.yml", "gen.yml")
    res = train(algo="ppo", config=cfg, seed=3, run_dir=tmp_path / "ft", progress_bar=False, argv=["t"],
                log=lambda msg: None, init_from=source_run, trust_pickle=True)
    assert res.status == "completed"
    record = json.loads((res.run_dir / "run.json").read_text())
    latest = json.loads((source_run / "latest.json").read_text())
    zp = source_run / latest["path"] / "model.zip"
    best = json.loads((source_run / "best.json").read_text())
    assert record["init_from"]["path"] == str(source_run)
    assert record["init_from"]["model_sha256"] in (sha256_file(zp), sha256_file(source_run / best["path"] /
                                                                                    "model.zip"))
    assert "--init-from" in record["command"] and "--trust-pickle" in record["command"]


@pytest.mark.parametrize("config, kw, needle", [
    ("ppo_generalist.yml", {}, "--trust-pickle"),
    ("ppo_residual.yml", {"trust_pickle": True}, "front end"),
    ("ppo_generalist.yml", {"trust_pickle": True, "resume": "x"}, "--resume"),
])
def test_a_bad_source_is_refused_before_anything_is_written(source_run, tmp_path, config, kw, needle):
    cfg = shrunk_config(tmp_path, config, "c.yml")
    resume = kw.pop("resume", None)
    with pytest.raises(ConfigError, match="init-from") as e:
        plan_run(None if resume else "ppo", None if resume else cfg, 0, run_dir=None if resume else tmp_path / "r",
                 resume=resume, init_from=source_run, **kw)
    assert needle in str(e.value)
    assert not (tmp_path / "r").exists()


def test_networks_of_another_shape_are_refused_naming_the_source(source_run, tmp_path):
    cfg = shrunk_config(tmp_path, "ppo_generalist.yml", "wide.yml",
                policy_kwargs="dict(net_arch=dict(pi=[32, 32], vf=[64, 64]), log_std_init=-0.5)")
    with pytest.raises(ConfigError, match="do not fit"):
        train(algo="ppo", config=cfg, seed=0, run_dir=tmp_path / "r", progress_bar=False, argv=["t"],
              log=lambda msg: None, init_from=source_run, trust_pickle=True)
    assert json.loads((tmp_path / "r" / "run.json").read_text())["status"] == "failed"
