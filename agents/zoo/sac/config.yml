# resolved from runs/sac_r2_n10.yml by: aero-bench train --algo sac --config runs/sac_r2_n10.yml --seed 0 --run-dir runs/sac_r2_n10 --max-minutes 15
AeroQuarterCar-v0:
  n_timesteps: 2000000
  policy: MlpPolicy
  n_envs: 8
  normalize: dict(norm_obs=True, norm_reward=False)
  env_kwargs: {speed_kmh: 200.0, iri: 3.5, airfoil_area: 0.1, control_hz: 200.0, duration_s: 10.0,
    record_metrics: false}
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  learning_rate: 0.0003
  gamma: 0.99
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  n_steps: 10
  ent_coef: auto
  policy_kwargs: dict(net_arch=[64, 64])
aero-bench: {eval_freq: 50000, n_eval_episodes: 10, eval_duration_s: 10.0, checkpoint_freq: 200000,
  keep_checkpoints: 1, save_replay_buffer: true, torch_threads: 1, device: cpu, backend: native,
  reward_baseline: passive_twin, corner_weights: null, action_distribution: gaussian,
  learning_rate_floor: null, eval_conditions: null, action_range: 2.0}
