"""``aero-bench sweep`` (issue 15) on a real local Ray instance: a tiny sweep (2 configurations x 2 seeds,
2048 steps each) is killed (SIGKILL) after its first trial completed and resumed with ``--resume``: it
finishes, its finished trials are not run again, and it writes its table and best configuration.
Without Ray, ``sweep`` and ``leaderboard --ray`` say how to install it."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent

TINY_SWEEP = """\
AeroQuarterCar-v0:
  n_timesteps: 2048
  policy: 'MlpPolicy'
  n_envs: 2
  normalize: "dict(norm_obs=True, norm_reward=False)"
  env_kwargs: {speed_kmh: 200.0, iri: 3.5, airfoil_area: 0.1, control_hz: 200.0, duration_s: 2.0,
               record_metrics: false}
  n_steps: 256
  batch_size: 128
  n_epochs: 2
  gamma: 0.95
  learning_rate: 3.0e-4
  policy_kwargs: "dict(net_arch=dict(pi=[16], vf=[16]), log_std_init=-1.0)"
aero-bench:
  eval_freq: 1024
  n_eval_episodes: 2
  eval_duration_s: 2.0
  checkpoint_freq: 512
  keep_checkpoints: 1
  torch_threads: 1
  device: cpu
  backend: dummy
  reward_baseline: passive_twin
sweep:
  algo: ppo
  seeds: [0, 1]
  space:
    learning_rate: {grid: [1.0e-4, 1.0e-3], schedule: linear}
"""
TRIALS = ["c000_seed0", "c000_seed1", "c001_seed0", "c001_seed1"]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    return env


def _status(out: Path, tid: str) -> str | None:
    try:
        return json.loads((out / "trials" / tid / "run.json").read_text())["status"]
    except (OSError, ValueError, KeyError):
        return None


def _wait_gone(pids: list[int], timeout: float = 60.0) -> None:
    end = time.time() + timeout
    for pid in pids:
        while time.time() < end:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.2)


def _sweep_cmd(cfg: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "aero_bench", "sweep", "--config", str(cfg), "--out", str(out), *extra]


def test_tiny_sweep_killed_and_resumed_finishes_without_redoing_trials(tmp_path):
    pytest.importorskip("ray.tune")
    cfg = tmp_path / "tiny.yml"
    cfg.write_text(TINY_SWEEP)
    out = tmp_path / "out"
    proc = subprocess.Popen(_sweep_cmd(cfg, out), cwd=tmp_path, env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        end = time.time() + 300
        while time.time() < end and proc.poll() is None and not any(_status(out, t) == "completed" for t in TRIALS):
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep ended before it could be killed:\n" + proc.stdout.read().decode()[-3000:]
        os.kill(proc.pid, signal.SIGKILL)  # a real kill of the sweep's process, mid-way
        proc.wait(30)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the local Ray instance's processes it started
        except ProcessLookupError:
            pass
    # wait for the killed trials' processes (Ray workers) to be gone
    pids = [json.loads((out / "trials" / t / "run.json").read_text())["sessions"][-1]["pid"]
            for t in TRIALS if _status(out, t) is not None]
    _wait_gone(pids)
    done_before = {t: (out / "trials" / t / "run.json").read_bytes() for t in TRIALS if _status(out, t) == "completed"}
    assert 1 <= len(done_before) < len(TRIALS)
    state = json.loads((out / "sweep.json").read_text())
    assert state["trials"] == TRIALS and state["configurations"] == {
        "c000": {"learning_rate": "lin_0.0001"}, "c001": {"learning_rate": "lin_0.001"}}

    res = subprocess.run(_sweep_cmd(cfg, out, "--resume"), cwd=tmp_path, env=_env(), capture_output=True,
                         text=True, timeout=400)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert f"{len(done_before)} finished, {len(TRIALS) - len(done_before)} to run" in res.stdout
    for t, before in done_before.items():  # finished trials untouched: not trained again
        assert (out / "trials" / t / "run.json").read_bytes() == before
    records = {t: json.loads((out / "trials" / t / "run.json").read_text()) for t in TRIALS}
    assert all(r["status"] == "completed" and r["num_timesteps"] == 2048 for r in records.values())
    for t, r in records.items():  # a trial killed mid-way was resumed (its session marked stale) or restarted
        if t not in done_before and len(r["sessions"]) > 1:
            assert r["sessions"][0]["status"] == "stale (process gone)"
    assert len(list((out / "tune").glob("session-*"))) == 2

    # the table: per configuration, the mean and t interval of the seeds' best J_RH (from each run's best.json)
    results = json.loads((out / "results.json").read_text())
    rows = {r["config"]: r for r in results["configurations"]}
    assert set(rows) == {"c000", "c001"}
    for c, row in rows.items():
        best = [json.loads((out / "trials" / f"{c}_seed{s}" / "best.json").read_text())["J_RH"] for s in (0, 1)]
        assert row["n"] == 2 and row["completed"] == 2 and math.isclose(row["mean"], sum(best) / 2)
        assert row["ci95"] == pytest.approx(12.706 * abs(best[0] - best[1]) / 2, rel=1e-3)  # t(0.975, 1 dof)
    md = (out / "results.md").read_text()
    assert "| c000 | lin_0.0001 |" in md and "| c001 | lin_0.001 |" in md
    # the best configuration: the lowest mean, written as a ready training config
    best = min(rows.values(), key=lambda r: r["mean"])
    assert results["best"]["config"] == best["config"]
    from agents.config import load_config

    written = load_config(out / "best_config.yml", "ppo")
    assert written.hyperparams["learning_rate"] == best["values"]["learning_rate"]
    assert written.n_timesteps == 2048 and written.n_envs == 2
    loaded = yaml.safe_load((out / "best_config.yml").read_text())
    assert "sweep" not in loaded and loaded["aero-bench"]["eval_freq"] == 1024


def test_sweep_errors_name_the_field_before_any_work(tmp_path):
    from aero_bench.scale.space import configurations, load_sweep

    from agents.config import ConfigError

    bad = {
        "sweep:\n  algo: dqn": "sweep.algo",
        "    gamma: {uniform: [0.99, 0.9]}": "sweep.space.gamma.uniform",
        "    n_epochs: {grid: [5, 'ten']}": "n_epochs",
        "  scheduler: hyperband": "sweep.scheduler",
        "  seeds: [0, 0]": "sweep.seeds",
    }
    for change, field in bad.items():
        text = TINY_SWEEP
        if change.startswith("sweep:"):
            text = text.replace("sweep:\n  algo: ppo", change)
        elif change.startswith("    "):
            text = text.replace("  space:\n", "  space:\n" + change + "\n")
        else:
            text = text.replace("  seeds: [0, 1]\n", ("" if "seeds" in change else "  seeds: [0, 1]\n") + change + "\n")
        p = tmp_path / "bad.yml"
        p.write_text(text)
        with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
            configurations(load_sweep(p))


def test_random_dimensions_are_drawn_reproducibly(tmp_path):
    from aero_bench.scale.space import configurations, load_sweep

    p = tmp_path / "s.yml"
    p.write_text(TINY_SWEEP.replace("  space:\n", "  sample_seed: 3\n  space:\n    gamma: {uniform: [0.9, 0.99]}\n"
                                    "    n_epochs: {choice: [1, 3]}\n    ent_coef: {loguniform: [1.0e-5, 1.0e-2]}\n"))
    a = configurations(load_sweep(p), num_samples=3)
    b = configurations(load_sweep(p), num_samples=3)
    assert len(a) == 6 and [c.values for c in a] == [c.values for c in b]
    for c in a:
        assert 0.9 <= c.values["gamma"] <= 0.99 and c.values["n_epochs"] in (1, 3)
        assert 1e-5 <= c.values["ent_coef"] <= 1e-2 and c.cfg.hyperparams["gamma"] == c.values["gamma"]
    assert len({c.values["gamma"] for c in a}) == 6  # a draw per configuration (Tune: per grid point and sample)
    assert [c.values["learning_rate"] for c in a] == ["lin_0.0001", "lin_0.001"] * 3


@pytest.mark.parametrize("argv", [["sweep", "--config", "SWEEP"], ["leaderboard", "--quick", "--ray", "--out", "OUT"]])
def test_without_ray_the_commands_say_how_to_install_it(tmp_path, monkeypatch, capsys, argv):
    cfg = tmp_path / "tiny.yml"
    cfg.write_text(TINY_SWEEP)
    argv = [str(cfg) if a == "SWEEP" else str(tmp_path / "lb") if a == "OUT" else a for a in argv]
    for name in [m for m in sys.modules if m == "ray" or m.startswith("ray.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError, as when it is not installed
    monkeypatch.chdir(tmp_path)
    from aero_bench.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert 'pip install -c constraints.txt -e ".[scale]"' in err and "needs Ray" in err
    assert not (tmp_path / "runs").exists() and not (tmp_path / "lb").exists()  # nothing written


@pytest.mark.parametrize("name, algo, n_configs, steps", [("ppo_nominal", "ppo", 8, 2_000_000),
                                                          ("sac_nominal", "sac", 6, 1_000_000)])
def test_shipped_sweeps_validate(name, algo, n_configs, steps):
    from aero_bench.scale.space import configurations, load_sweep, trials

    spec = load_sweep(ROOT / "configs" / "sweeps" / f"{name}.yml")
    configs = configurations(spec)
    assert spec.algo == algo and len(configs) == n_configs and len(trials(configs, spec.seeds)) == 3 * n_configs
    for c in configs:  # the nominal condition, the shipped config's environment
        assert c.cfg.n_timesteps == steps and c.cfg.env_kwargs["speed_kmh"] == 200.0
        assert c.cfg.env_kwargs["iri"] == 3.5 and c.cfg.env_kwargs["airfoil_area"] == 0.1
