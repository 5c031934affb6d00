"""Shared by the leaderboard tests: a tiny suite and its writer (the counting fixture: conftest.py)."""

from __future__ import annotations

from pathlib import Path

import yaml


TINY = {
    "version": 900,
    "name": "tiny-test",
    "description": "two conditions, two roads, two seconds",
    "env": {"control_hz": 200.0, "duration_s": 2.0, "metric_convention": "H2"},
    "seeds": {"first": 1_000_000, "count": 2},
    "quick": {"seed_count": 1, "duration_s": 3.0},
    "reference_policy": "passive",
    "conditions": [
        {"id": "slow", "speed_kmh": 150.0, "iri": 3.5, "airfoil_area": 0.1},
        {"id": "nominal", "speed_kmh": 200.0, "iri": 3.5, "airfoil_area": 0.1},
    ],
    "tables": [{"id": "speed", "paper_table": "V", "vary": "speed_kmh", "conditions": ["slow", "nominal"]}],
}


def write_suite(tmp_path: Path, data: dict, name: str = "suite.yml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p
