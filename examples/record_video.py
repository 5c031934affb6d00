"""Record a video of a policy.

`render_mode="rgb_array"` draws a 600 x 400 frame per control step (the car, its wheel, the airfoil at its
angle, the road met so far and the lift) and the env's `render_fps` is its control rate, so Gymnasium's
`RecordVideo` (moviepy, the `render` extra) writes a real-time MP4.  The policy is any name
`aero-bench evaluate --policy` accepts (a baseline such as `hinf-wheelhop` or a shipped agent such as `ppo`),
called with stable-baselines3's `predict` and its recurrent state.

    python examples/record_video.py --policy hinf-wheelhop --steps 400 --out videos
"""

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import aero_env  # noqa: F401  (registers the environments)
from aero_bench.registry import make_policy


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy", default="hinf-wheelhop")
    p.add_argument("--steps", type=int, default=400, help="control steps (200 per second of video)")
    p.add_argument("--out", default="videos")
    args = p.parse_args(argv)
    policy = make_policy(args.policy, control_hz=200.0)
    env = gym.make("AeroQuarterCar-v0", render_mode="rgb_array", observation=policy.observation_set)
    env = gym.wrappers.RecordVideo(env, args.out, name_prefix=args.policy, episode_trigger=lambda i: i == 0)
    obs, _ = env.reset(seed=1000)
    policy.reset()
    state, start = None, np.array([True])
    for _ in range(args.steps):
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
        obs, _, _, truncated, _ = env.step(np.asarray(action, dtype=np.float32).reshape(1))
        start = np.array([False])
        if truncated:
            break
    env.close()
    videos = sorted(Path(args.out).glob(f"{args.policy}*.mp4"))
    print(f"wrote {', '.join(str(v) for v in videos)}")
    return videos


if __name__ == "__main__":
    main()
