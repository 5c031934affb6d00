"""``aero-bench leaderboard --quick --ray`` (issue 15) on a real local Ray instance: the records equal the
serial run's bit for bit, the cache files are the serial run's, and a sharded run resumes from a
partial cache (the tiny suite of tests/leaderboard_helpers.py; classical policies and a shipped agent)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from leaderboard_helpers import TINY, write_suite

pytest.importorskip("ray")

#: The one key of a record that is not a result: when it was computed.
WALL_CLOCK_KEYS = ("computed_at",)
POLICIES = ["random", "lqg", "hinf-wheelhop", "ppo"]


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray instance for the module (the commands use an instance that is already up)."""
    import ray

    from aero_bench.scale.cluster import local_init_kwargs

    ray.init(**local_init_kwargs())
    yield ray
    ray.shutdown()


def _cli(suite: Path, out: Path, *extra: str) -> list[dict]:
    from aero_bench.cli import main

    argv = ["leaderboard", "--suite", str(suite), "--quick", "--only", "--no-shipped", "--out", str(out)]
    for p in POLICIES:
        argv += ["--policy", p]
    assert main([*argv, *extra]) == 0
    return json.loads((out / "episodes.json").read_text())["episodes"]


def _results(records: list[dict]) -> list[str]:
    """Each record as canonical JSON without its wall-clock time: equal strings = equal bit for bit."""
    return [json.dumps({k: v for k, v in r.items() if k not in WALL_CLOCK_KEYS}, sort_keys=True) for r in records]


def _cache(out: Path) -> dict[str, dict]:
    """The cache files' records (without the wall-clock time and the hash that covers it) by relative path."""
    got = {}
    for f in sorted((out / "cache").rglob("*.json")):
        data = json.loads(f.read_text())
        for rec in data["records"].values():
            for k in (*WALL_CLOCK_KEYS, "record_sha256"):
                rec.pop(k)
        got[str(f.relative_to(out))] = data
    return got


def test_ray_leaderboard_equals_the_serial_run_and_resumes_from_the_cache(tmp_path, local_ray, capsys):
    suite = write_suite(tmp_path, TINY)
    serial = _cli(suite, tmp_path / "serial")
    sharded = _cli(suite, tmp_path / "ray", "--ray")
    out = capsys.readouterr().out
    assert "ray: 10 (policy, condition) tasks, 0 served from the cache" in out
    assert len(serial) == 5 * 2 * 1 and _results(sharded) == _results(serial)
    assert _cache(tmp_path / "ray") == _cache(tmp_path / "serial")

    # interrupted: a sharded run finds part of the cache; it computes only what is missing
    files = sorted((tmp_path / "ray" / "cache").rglob("*.json"))
    victims = [f for f in files if f.parent.name.startswith(("lqg@", "ppo@"))]
    kept = {f: f.read_bytes() for f in files if f not in victims}
    for f in victims:
        f.unlink()
    again = _cli(suite, tmp_path / "ray", "--ray")
    said = capsys.readouterr().out
    assert f"ray: {len(victims)} (policy, condition) tasks, {len(kept)} served from the cache" in said
    assert all(f.read_bytes() == b for f, b in kept.items())  # served, not rewritten
    assert _results(again) == _results(serial)
    # and the serial run continues the sharded run's cache without computing anything
    from aero_bench.leaderboard import run_leaderboard

    res = run_leaderboard(suite=suite, policies=POLICIES, out=tmp_path / "ray", quick=True, only=True,
                          include_shipped=False, log=lambda *_: None)
    assert len(res["stats"].cached) == 10 and not res["stats"].computed


def test_address_needs_ray(tmp_path, capsys):
    from aero_bench.cli import main

    assert main(["leaderboard", "--quick", "--address", "auto", "--out", str(tmp_path / "o")]) == 2
    assert "--address 'auto' joins a Ray cluster: it needs --ray" in capsys.readouterr().err
