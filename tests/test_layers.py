"""The layers (issue 10): the library imports nothing of the application, and every policy
implements the one controller interface."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
import pytest

from aero_env.evaluation import evaluate_policy
from aero_env.policy import Policy, PredictOnlyPolicy, as_policy

ROOT = Path(__file__).resolve().parent.parent
#: package -> the top-level packages it must not import
FORBIDDEN = {
    "aero_env": {"baselines", "agents", "aero_bench"},
    "baselines": {"agents", "aero_bench"},
    "agents": {"baselines", "aero_bench"},
}


def _imported_top_levels(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_lower_layers_do_not_import_higher_ones(package):
    bad = {}
    for f in sorted((ROOT / package).rglob("*.py")):
        hit = _imported_top_levels(f) & FORBIDDEN[package]
        if hit:
            bad[str(f.relative_to(ROOT))] = sorted(hit)
    assert not bad, bad


@pytest.mark.parametrize("package", ["aero_env", "baselines", "agents", "aero_bench"])
def test_no_data_path_from_the_source_tree(package):
    """Data is package data (importlib.resources), outputs go to the working directory."""
    pattern = re.compile(r"REPO_ROOT|parents\[\d\]|parent\.parent")
    bad = [str(f.relative_to(ROOT)) for f in (ROOT / package).rglob("*.py") if pattern.search(f.read_text())]
    assert not bad, bad


def test_every_policy_implements_the_interface():
    from agents.weights_only import WeightsOnlyPolicy
    from agents.zoo import LearnedAgent
    from baselines.policies import POLICIES, make_policy

    assert issubclass(WeightsOnlyPolicy, Policy) and issubclass(LearnedAgent, Policy)
    for name in POLICIES:
        pol = make_policy(name)
        assert isinstance(pol, Policy), name
        assert pol.name == name and pol.observation_set in ("sensors", "full_state")
        assert pol.env_id in ("AeroQuarterCar-v0", "AeroQuarterCarDamper-v0", "AeroFullCar-v0")
        assert (pol.control_hz is not None) == pol.rate_specific, name


def test_a_predict_only_object_is_adapted_with_the_defaults():
    class Stub:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((len(obs), 1)), state

    pol = as_policy(Stub())
    assert isinstance(pol, PredictOnlyPolicy) and pol.name == "Stub" and pol.env_id == "AeroQuarterCar-v0"
    assert as_policy(pol) is pol
    recs = evaluate_policy(Stub(), [1_000_000], {"duration_s": 1.0})
    assert recs[0]["policy"] == "Stub" and abs(recs[0]["road_holding_improvement_pct"]) < 1e-9
    with pytest.raises(TypeError, match="predict"):
        as_policy(object())


def test_an_unknown_env_id_is_refused():
    class Elsewhere(Policy):
        name, env_id = "elsewhere", "CartPole-v1"

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros((len(observation), 1)), state

    with pytest.raises(ValueError, match="env_id.*CartPole-v1"):
        evaluate_policy(Elsewhere(), [0], {"duration_s": 1.0})
