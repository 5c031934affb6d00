"""Load a shipped agent and run it.

The shipped agents (`ppo`, `sac`, `ppo-fullcar`, in `agents/zoo/`, package data) are weights-only files: a
JSON manifest and a safetensors file, read as data (no pickle is opened).  `agents.weights_only.load_agent`
returns a `aero_env.policy.Policy`: it says which environment and observation it was trained on, and its
`predict` is stable-baselines3's.  Here it drives a single env for a few steps and is then evaluated on
held-out roads next to the H-infinity reference `hinf-wheelhop` (on a full car: its front-left corner,
as the paper's Tables II-IV).

    python examples/load_shipped_agent.py --agent ppo --seeds 5 --duration-s 20
"""

import argparse

import gymnasium as gym
import numpy as np

import aero_env  # noqa: F401  (registers the environments)
from aero_bench.registry import for_env, make_policy
from aero_env.evaluation import evaluate_policy
from agents.weights_only import load_agent


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agent", default="ppo")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--duration-s", type=float, default=20.0)
    args = p.parse_args(argv)
    agent = load_agent(args.agent)
    print(f"{agent.name}: acts on {agent.env_id}, reads {agent.observation_set!r}, "
          f"files sha256 {agent.files_sha256[:16]}")

    env = gym.make(agent.env_id, observation=agent.observation_set)
    obs, _ = env.reset(seed=1000)
    for _ in range(5):
        action, _ = agent.predict(obs, deterministic=True)
        obs, reward, *_ = env.step(action)
    print(f"last action {np.round(action, 3).tolist()}, reward {reward:.3f}")
    env.close()

    seeds = range(1000, 1000 + args.seeds)
    rows = {}
    # the reference on the agent's environment (at every corner of a full car: aero_env.policy.PerCorner)
    reference = for_env(make_policy("hinf-wheelhop", control_hz=200.0), agent.env_id, "hinf-wheelhop")
    for name, policy in ((agent.name, agent), ("hinf-wheelhop", reference)):
        recs = evaluate_policy(policy, seeds, {"duration_s": args.duration_s}, policy_name=name)
        rows[name] = np.mean([r["road_holding_improvement_pct"] for r in recs])
        print(f"{name}: road holding {rows[name]:+.2f} % on {len(recs)} roads of {agent.env_id}")
    return rows


if __name__ == "__main__":
    main()
