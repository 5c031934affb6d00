"""Fixtures shared by the test files."""

from __future__ import annotations

import pytest

from aero_bench.leaderboard import runner


@pytest.fixture
def counting(monkeypatch):
    calls = []
    real = runner.evaluate_policy

    def wrapped(policy, seeds, env_kwargs=None, policy_name=None):
        calls.append((policy_name, env_kwargs["speed_kmh"], tuple(seeds)))
        return real(policy, seeds, env_kwargs, policy_name)

    monkeypatch.setattr(runner, "evaluate_policy", wrapped)
    return calls
