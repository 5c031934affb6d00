"""Train plain stable-baselines3 PPO on the native vector env.

`aero_env.sb3.AeroSB3VecEnv` is an SB3 `VecEnv` over the batched core (no `DummyVecEnv` of single envs),
so the rollouts of all cars are one compiled step.  Torch runs on one thread: PPO's small networks were 6.5x
slower with torch's default threads on a 2-core machine.  The trained actor is then evaluated on held-out
roads (seeds 1000.., never seen in training) with the same evaluator as every baseline.
`aero-bench train` adds zoo-format configs, evaluation during training, checkpoints and resume.

    python examples/train_ppo_vector_env.py --timesteps 200000 --num-envs 64
"""

import argparse

import numpy as np
import torch
from stable_baselines3 import PPO

from aero_env.evaluation import evaluate_policy
from aero_env.sb3 import AeroSB3VecEnv


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--timesteps", type=int, default=200_000)
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--eval-seeds", type=int, default=5)
    p.add_argument("--eval-duration-s", type=float, default=20.0)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    venv = AeroSB3VecEnv(num_envs=args.num_envs)
    venv.seed(0)
    n_steps = 64
    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=min(4096, n_steps * args.num_envs), seed=0, verbose=0)
    model.learn(args.timesteps)
    venv.close()
    records = evaluate_policy(model, range(1000, 1000 + args.eval_seeds), {"duration_s": args.eval_duration_s},
                              policy_name="ppo-example")
    rh = np.mean([r["road_holding_improvement_pct"] for r in records])
    print(f"PPO after {model.num_timesteps} steps: road holding {rh:+.2f} % on {len(records)} held-out roads")
    return model, records


if __name__ == "__main__":
    main()
