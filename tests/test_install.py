"""A non-editable install runs the leaderboard from an empty directory (issue 10: no data path
depends on the source tree).

The wheel is built once (``pip wheel --no-deps``) from a copy of the source tree and installed
with ``--no-deps`` into a fresh venv that sees this interpreter's packages through a ``.pth``
line (so nothing heavy is reinstalled, and the editable install of the checkout, a ``.pth``
hook of this environment, is not active there).  The suite and the shipped agents must then be
found as package data, the results written under the working directory or ``--out``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

pytest.importorskip("setuptools")
pytest.importorskip("safetensors")

ROOT = Path(__file__).resolve().parent.parent
IGNORE = shutil.ignore_patterns(".git", ".venv", "build", "*.egg-info", "__pycache__", "results", "runs",
                                ".pytest_cache")


def _run(cmd: list, cwd: Path, env: dict[str, str], timeout: float = 900) -> subprocess.CompletedProcess:
    res = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, f"{cmd} failed ({res.returncode}):\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return res


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict:
    base = tmp_path_factory.mktemp("install")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env["AERO_ENV_BACKEND"] = "numpy"  # a fresh install would compile the numba kernel (~40 s) first
    src = base / "src"
    shutil.copytree(ROOT, src, ignore=IGNORE)  # the build writes build/ and *.egg-info into its tree
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", base / "dist", src],
         cwd=base, env=env)
    wheel = next((base / "dist").glob("aero_env-*.whl"))
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=base, env=env)
    py = venv / "bin" / "python"
    site = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], base, env).stdout.strip())
    parent = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (site / "_aero_test_parent.pth").write_text("\n".join(sorted(parent)) + "\n")
    _run([sys.executable, "-m", "pip", "--python", py, "install", "-q", "--no-deps", "--no-index", wheel],
         cwd=base, env=env)
    return {"venv": venv, "py": py, "site": site, "env": env, "base": base}


def test_installed_packages_come_from_the_venv(installed):
    empty = installed["base"] / "probe"
    empty.mkdir()
    out = _run([installed["py"], "-c", "import aero_bench, aero_env, agents.zoo, baselines; "
                "print(aero_env.__file__); print(aero_bench.__file__); print(agents.zoo.ZOO_DIR)"],
               empty, installed["env"]).stdout.split()
    site = installed["site"].resolve()
    for p in out:
        assert Path(p).resolve().is_relative_to(site), (p, site)
        assert not Path(p).resolve().is_relative_to(ROOT), p


def test_installed_leaderboard_runs_from_an_empty_directory(installed):
    aero_bench = installed["venv"] / "bin" / "aero-bench"
    cwd = installed["base"] / "empty"
    cwd.mkdir()
    res = _run([aero_bench, "leaderboard", "--quick", "--only", "--policy", "ppo"], cwd, installed["env"])
    out = cwd / "results" / "leaderboard-quick"
    for f in ("leaderboard.md", "episodes.csv", "episodes.json", "summary.json"):
        assert (out / f).is_file(), (f, res.stdout[-2000:])
    summary = json.loads((out / "summary.json").read_text())
    prov = summary["provenance"]
    assert set(summary["summary"]["policies"]) == {"passive", "hinf-wheelhop", "ppo"}
    assert prov["suite"]["registered"] and prov["suite"]["version"] == 1
    assert Path(prov["suite"]["path"]).resolve().is_relative_to(installed["site"].resolve())
    assert prov["versions"]["aero-env"] and prov["commit"] is None  # not a git checkout
    assert {p["kind"] for n, p in prov["policies"].items() if n == "ppo"} == {"shipped"}
    assert sorted(p.name for p in cwd.iterdir()) == ["results"]  # nothing else written



def test_installed_leaderboard_writes_to_out(installed, tmp_path):
    """``--out DIR`` (a small user suite keeps it cheap); nothing goes to the working directory."""
    import yaml

    suite = {"version": 900, "name": "tiny-install", "env": {"control_hz": 200.0, "duration_s": 2.0},
             "seeds": {"first": 1_000_000, "count": 2}, "reference_policy": "passive",
             "conditions": [{"id": "nominal", "speed_kmh": 200.0, "iri": 3.5, "airfoil_area": 0.1}]}
    (tmp_path / "suite.yml").write_text(yaml.safe_dump(suite))
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    out = tmp_path / "elsewhere"
    _run([installed["venv"] / "bin" / "aero-bench", "leaderboard", "--suite", tmp_path / "suite.yml", "--only",
          "--policy", "sac", "--out", out], cwd, installed["env"])
    assert (out / "leaderboard.md").is_file() and "| sac |" in (out / "leaderboard.md").read_text()
    assert not list(cwd.iterdir())
