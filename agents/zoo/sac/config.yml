# resolved from configs/sac.yml by: aero-bench train --algo sac --config configs/sac.yml --seed 0 --run-dir runs/sac_s0 --max-minutes 28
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
  gamma: 0.98
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: dict(net_arch=[64, 64])
aero-bench: {eval_freq: 50000, n_eval_episodes: 10, eval_duration_s: 10.0, checkpoint_freq: 200000,
  keep_checkpoints: 1, save_replay_buffer: true, torch_threads: 1, device: cpu, backend: dummy,
  reward_baseline: passive_twin}
