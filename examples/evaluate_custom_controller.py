"""Evaluate a custom controller in 20 lines.

A controller is any object with stable-baselines3's ``predict``; subclassing `aero_env.policy.Policy` declares
what it reads (the sensors) and where it acts (`AeroQuarterCar-v0`).  This one is a proportional law on the
tyre deflection, the paper's feedback variable (observation entry 0, in units of its passive RMS), with gain
2: of the gains -5, -2, -0.5, 0.5 and 2 tried on 3 roads of 10 s, 2 was the best (about +8 % road holding;
the negative ones made it worse).  `aero_env.evaluation.evaluate_policy` runs one episode per road seed, all
seeds batched on the vector env, and returns the paper's metrics per seed.

    python examples/evaluate_custom_controller.py --seeds 5 --duration-s 60
"""

import argparse

import numpy as np

from aero_env.evaluation import evaluate_policy
from aero_env.policy import Policy


class TyreDeflectionP(Policy):
    name = "p-on-tyre-deflection"

    def __init__(self, gain: float = 2.0):
        self.gain = gain

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(observation)
        return np.clip(self.gain * obs[:, :1], -1.0, 1.0), state


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--duration-s", type=float, default=60.0)
    args = p.parse_args(argv)
    records = evaluate_policy(TyreDeflectionP(), range(1000, 1000 + args.seeds),
                              {"speed_kmh": 200, "iri": 3.5, "airfoil_area": 0.1, "duration_s": args.duration_s})
    rh = [r["road_holding_improvement_pct"] for r in records]
    comfort = [r["comfort_improvement_pct"] for r in records]
    print(f"road holding {np.mean(rh):+.2f} %, comfort {np.mean(comfort):+.2f} % (mean of {len(records)} roads)")
    return records


if __name__ == "__main__":
    main()
