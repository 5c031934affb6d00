"""Road holding of PPO checkpoints acting with their mean action (as shipped) and with sampled actions (as trained).

For each model (a run's ``best/step_N`` or ``checkpoints/step_N`` directory; SB3 files, so they are
unpickled: only your own runs), one evaluation with the deterministic action and one with SB3's
``predict(deterministic=False)`` (the Gaussian sample, clipped by SB3; ``set_random_seed(0)`` first,
so the numbers repeat), at nominal on the selection roads (agents/seeds.py) by default.  Prints the
learnt std and, for both, the road-holding improvement [%] and the power RMS [W]: whether a drifting
run's sampled policy improves while its mean falls (agents/README.md, "No drift").

    python benchmarks/ppo_sampled_vs_mean.py RUN/best/step_N RUN/checkpoints/step_M
"""

from __future__ import annotations

import argparse

import numpy as np

from aero_env.evaluation import evaluate_policy, summarize
from agents.seeds import eval_seeds
from agents.zoo import load_agent


class Sampled:
    """An agent's sampled action (``deterministic=False`` whatever the caller asks)."""

    def __init__(self, agent) -> None:
        self.agent = agent

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.agent.predict(observation, state, episode_start, deterministic=False)


def row(path: str, seeds: list[int], kwargs: dict) -> str:
    """One model's line: std, then mean-action and sampled RH [%] and power [W]."""
    agent = load_agent(path, trust_pickle=True)
    agent.model.set_random_seed(0)
    det = summarize(evaluate_policy(agent, seeds, kwargs))
    sam = summarize(evaluate_policy(Sampled(agent), seeds, kwargs))
    std = float(np.exp(agent.model.policy.log_std.detach().numpy()).mean())
    return (f"{path}: std {std:.3f}  mean action RH {det['road_holding_improvement_pct']:+.2f} % "
            f"power {det['power_rms_w']:.1f} W | sampled RH {sam['road_holding_improvement_pct']:+.2f} % "
            f"power {sam['power_rms_w']:.1f} W")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+")
    ap.add_argument("--seeds", type=int, default=20, help="selection roads (default 20)")
    ap.add_argument("--duration-s", type=float, default=10.0, help="episode length, s (default 10)")
    args = ap.parse_args(argv)
    kwargs = {"speed_kmh": 200.0, "iri": 3.5, "airfoil_area": 0.1, "control_hz": 200.0, "duration_s": args.duration_s}
    for path in args.models:
        print(row(path, eval_seeds(args.seeds), kwargs), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
