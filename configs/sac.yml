# SAC for AeroQuarterCar-v0, in rl-baselines3-zoo's hyperparameter format.
#   aero-bench train --algo sac --config configs/sac.yml --seed 0
#   python -m rl_zoo3.train --algo sac --env AeroQuarterCar-v0 --gym-packages aero_env --conf-file configs/sac.yml
# SB3's default SAC (1 env, one gradient step per env step, 256x256 networks) runs at ~100
# steps/s on this 2-core CPU: 2 s of training per second of 200 Hz driving.  Here 8 envs collect
# together and each vectorised step (8 env steps) is followed by one gradient step on a 64x64
# network: 1/8 update per env step, ~10x faster (see agents/README.md for the measurements).
# Issue 14 (agents/README.md, "SAC: n-step returns and the action range"): n_steps 10 (n-step returns;
# was 1) is what lifted SAC from +3.8 % to +9 % road holding; with it gamma 0.99 (was 0.98), the native
# backend (was dummy) and action_range 2 (was none: [-1, 1]).  The candidate was trained with
#   aero-bench train --algo sac --config configs/sac.yml --seed 0 --max-minutes 15
AeroQuarterCar-v0:
  n_timesteps: !!float 2e6        # ~25 min at the measured ~1.3k steps/s
  policy: 'MlpPolicy'
  n_envs: 8
  normalize: "dict(norm_obs=True, norm_reward=False)"
  env_kwargs:
    speed_kmh: 200.0
    iri: 3.5
    airfoil_area: 0.1
    control_hz: 200.0
    duration_s: 10.0
    record_metrics: false
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  learning_rate: !!float 3e-4
  gamma: 0.99                     # was 0.98
  tau: 0.01
  train_freq: 1                   # every vectorised step (= n_envs env steps) ...
  gradient_steps: 1               # ... one gradient step: update ratio 1/8
  n_steps: 10                     # n-step returns (was 1): the change that mattered
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64])"

aero-bench:
  eval_freq: 50000
  n_eval_episodes: 10
  eval_duration_s: 10.0
  checkpoint_freq: 200000
  keep_checkpoints: 1
  save_replay_buffer: true
  torch_threads: 1
  device: cpu
  backend: native                  # was dummy (the same learner, faster env steps)
  reward_baseline: passive_twin    # train on reward - passive car's reward on the same road (agents/envs.py)
  action_range: 2.0                # the policy acts in [-2, 2], clipped to the stop [-1, 1] (was none)
