# resolved from configs/ppo_generalist.yml by: aero-bench train --algo ppo --config configs/ppo_generalist.yml --seed 1 --run-dir runs/floor/ft_s1 --init-from agents/zoo/ppo --trust-pickle --timesteps 2000000
AeroQuarterCar-v0:
  n_timesteps: 2000000
  policy: MlpPolicy
  n_envs: 128
  normalize: dict(norm_obs=True, norm_reward=False)
  env_kwargs:
    speed_kmh: 200.0
    iri: 3.5
    airfoil_area: 0.1
    randomize:
      speed_kmh: [150.0, 250.0]
      iri: [2.0, 5.0]
      airfoil_area: [0.05, 0.15]
    control_hz: 200.0
    duration_s: 10.0
    record_metrics: false
  n_steps: 32
  batch_size: 1024
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.99
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)
aero-bench:
  eval_freq: 65536
  n_eval_episodes: 20
  eval_duration_s: 10.0
  checkpoint_freq: 262144
  keep_checkpoints: 2
  save_replay_buffer: true
  torch_threads: 1
  device: cpu
  backend: native
  reward_baseline: passive_twin
  corner_weights: null
  action_distribution: bounded_mean_gaussian
  learning_rate_floor: null
  eval_conditions:
  - {speed_kmh: 200.0}
  - {speed_kmh: 150.0}
  - {speed_kmh: 250.0}
  - {iri: 2.0}
  - {iri: 5.0}
  - {airfoil_area: 0.05}
  - {airfoil_area: 0.15}
  action_range: null
  critic_observation: state
  residual_on: null
  residual_scale: 1.0
  observer: kalman
  log_std_min: null
