# resolved by: aero-bench train --resume runs/ppo_fullcar_w9 --timesteps 9000000 --max-minutes 10
AeroFullCar-v0:
  n_timesteps: 9000000
  policy: MlpPolicy
  n_envs: 64
  normalize: dict(norm_obs=True, norm_reward=False)
  env_kwargs: {speed_kmh: 200.0, iri: 3.5, airfoil_area: 0.1, control_hz: 200.0, duration_s: 10.0,
    record_metrics: false}
  n_steps: 256
  batch_size: 2048
  n_epochs: 10
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.0)
aero-bench:
  eval_freq: 250000
  n_eval_episodes: 10
  eval_duration_s: 10.0
  checkpoint_freq: 500000
  keep_checkpoints: 2
  save_replay_buffer: true
  torch_threads: 1
  device: cpu
  backend: native
  reward_baseline: passive_twin
  corner_weights: [3.0, 3.0, 1.0, 1.0]
