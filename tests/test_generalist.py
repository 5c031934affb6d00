"""The shipped generalist (``ppo-generalist``, issue 14): the shipped ``ppo`` fine-tuned over the paper's grid with
``configs/ppo_generalist.yml`` (``--init-from agents/zoo/ppo``). On the quick suite's roads (1000000-1000004 x 20 s),
paired: it beats ``hinf-wheelhop`` at all 7 grid conditions on every road, and its mean over the six off-nominal
conditions is at least the nominal-only ``ppo``'s (measured +0.038 points there, ahead on 2 of the 5 roads by
+0.02 and +0.20, behind on 3 by at most 0.02; +0.058 ± 0.019 on the leaderboard's 20 x 60 s roads,
agents/README.md, "PPO with a Kalman filter's memory")."""

import numpy as np
import pytest

from agents.zoo import shipped_dir

CONDITIONS = {"nominal": {}, "v150": {"speed_kmh": 150.0}, "v250": {"speed_kmh": 250.0}, "iri2": {"iri": 2.0},
              "iri5": {"iri": 5.0}, "s005": {"airfoil_area": 0.05}, "s015": {"airfoil_area": 0.15}}
SEEDS = list(range(1_000_000, 1_000_005))


def _rh(name: str) -> dict[str, np.ndarray]:
    from aero_bench.registry import make_policy
    from aero_env.evaluation import evaluate_policy

    pol = make_policy(name)
    out = {}
    for c, kw in CONDITIONS.items():
        recs = evaluate_policy(pol, SEEDS, {**kw, "duration_s": 20.0})
        out[c] = np.array([r["road_holding_improvement_pct"] for r in recs])
    return out


@pytest.mark.skipif(not (shipped_dir("ppo-generalist") / "policy.json").is_file(), reason="ppo-generalist not shipped")
def test_shipped_generalist_meets_the_bar():
    gen, ppo, hinf = _rh("ppo-generalist"), _rh("ppo"), _rh("hinf-wheelhop")
    for c in CONDITIONS:
        assert np.all(gen[c] > hinf[c] + 0.5), (c, gen[c] - hinf[c])  # every road and condition, by > 0.5 point
    off = [c for c in CONDITIONS if c != "nominal"]
    d = np.mean([gen[c] - ppo[c] for c in off], axis=0)
    assert d.mean() > 0.01, d  # the off-nominal mean at least the nominal-only agent's (measured +0.038)
