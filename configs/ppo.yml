# PPO for AeroQuarterCar-v0, in rl-baselines3-zoo's hyperparameter format.
#   aero-bench train --algo ppo --config configs/ppo.yml --seed 0
#   python -m rl_zoo3.train --algo ppo --env AeroQuarterCar-v0 --gym-packages aero_env --conf-file configs/ppo.yml
# Conditions are env_kwargs (keyword arguments of gym.make; see aero_env/config.py:make_config).
# The reward is the env's default j_rh reward (mean reward of an episode ~ -J_RH) and the policy
# sees the default sensor observation.
AeroQuarterCar-v0:
  n_timesteps: !!float 5e6        # ~25 min at the measured ~3.5-4.5k steps/s (2 cores, dummy backend)
  policy: 'MlpPolicy'
  n_envs: 8
  normalize: true                 # VecNormalize on observations and rewards (saved with the model)
  env_kwargs:
    speed_kmh: 200.0
    iri: 3.5
    airfoil_area: 0.1
    control_hz: 200.0
    duration_s: 10.0
    record_metrics: false         # training envs skip the end-of-episode Welch metrics (evaluation records them)
  n_steps: 512                    # x 8 envs = 4096 steps (20 s of driving) per update
  batch_size: 256
  n_epochs: 10
  gamma: 0.98                     # horizon ~50 steps = 0.25 s: several wheel-hop periods at 200 Hz
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"

# Read by aero-bench train only (rl_zoo3 reads the environment section above).
aero-bench:
  eval_freq: 100000               # env steps between evaluations (J_RH on held-out road seeds 10000+)
  n_eval_episodes: 10
  eval_duration_s: 10.0
  checkpoint_freq: 200000
  keep_checkpoints: 2
  torch_threads: 1
  device: cpu
  backend: dummy
