"""The examples of ``examples/`` (the site's examples section) run, with tiny sizes, and do what they say."""

from __future__ import annotations

import math
import os
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

from aero_bench.site.examples import ORDER

from leaderboard_helpers import TINY, write_suite

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def _main(name: str):
    """The ``main`` of example ``name`` (the script run as a module, not as ``__main__``)."""
    return runpy.run_path(str(EXAMPLES / name))["main"]


def test_every_example_is_listed_and_has_a_docstring():
    from aero_bench.site.examples import docstring, scripts

    found = [p.name for p in scripts(EXAMPLES)]
    assert found == list(ORDER), "examples/ and the section's ORDER differ"
    for p in scripts(EXAMPLES):
        assert docstring(p).splitlines()[0], f"{p.name} has no docstring title"


def test_custom_controller_runs_as_a_script_and_improves_road_holding(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    out = subprocess.run([sys.executable, str(EXAMPLES / "evaluate_custom_controller.py"), "--seeds", "2",
                          "--duration-s", "5"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "road holding +" in out.stdout, out.stdout  # the P law on the tyre deflection helps (about +8 %)


def test_train_ppo_on_the_vector_env():
    model, records = _main("train_ppo_vector_env.py")(["--timesteps", "512", "--num-envs", "8", "--eval-seeds", "2",
                                                       "--eval-duration-s", "2"])
    assert model.num_timesteps >= 512
    assert len(records) == 2 and all(math.isfinite(r["road_holding_improvement_pct"]) for r in records)


def test_record_a_video(tmp_path):
    videos = _main("record_video.py")(["--steps", "30", "--out", str(tmp_path / "videos")])
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_load_a_shipped_agent():
    rows = _main("load_shipped_agent.py")(["--seeds", "2", "--duration-s", "3"])
    assert rows["ppo"] > 0 and rows["hinf-wheelhop"] > 0  # both improve road holding on these roads


def test_submit_an_agent_to_the_leaderboard(tmp_path):
    suite = write_suite(tmp_path, TINY)
    code = _main("submit_to_leaderboard.py")(["--timesteps", "1024", "--suite", str(suite), "--out",
                                              str(tmp_path / "sub"), "--publish", str(tmp_path / "pub")])
    assert code == 0
    assert "my-agent" in (tmp_path / "sub" / "leaderboard" / "leaderboard.md").read_text(encoding="utf-8")
    assert (tmp_path / "pub" / "leaderboard_v900.json").is_file()


def test_run_a_sweep(tmp_path):
    pytest.importorskip("ray", reason="the sweep needs the 'scale' extra (Ray)")
    from test_sweep import TINY_SWEEP

    cfg = tmp_path / "tiny_sweep.yml"
    cfg.write_text(TINY_SWEEP.replace("seeds: [0, 1]", "seeds: [0]"))
    ns = runpy.run_path(str(EXAMPLES / "run_sweep.py"))
    assert ns["main"](["--config", str(cfg), "--out", str(tmp_path / "sweep")]) == 0
    assert (tmp_path / "sweep" / "best_config.yml").is_file()
