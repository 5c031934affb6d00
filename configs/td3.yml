# TD3 for AeroQuarterCar-v0, in rl-baselines3-zoo's hyperparameter format (same collection / update
# ratio as configs/sac.yml).  Issue 14 (agents/README.md, "SAC: n-step returns and the action range"):
# configs/sac.yml's changes (n_steps 10, was 1; gamma 0.99, was 0.98; backend native, was dummy;
# reward_baseline passive_twin, was none; action_range 2, was none), trained with
#   aero-bench train --algo td3 --config configs/td3.yml --seed 0 --max-minutes 10
#   aero-bench train --algo td3 --config configs/td3.yml --seed 0
#   python -m rl_zoo3.train --algo td3 --env AeroQuarterCar-v0 --gym-packages aero_env --conf-file configs/td3.yml
AeroQuarterCar-v0:
  n_timesteps: !!float 2e6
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
  learning_rate: !!float 1e-3
  gamma: 0.99                     # was 0.98
  train_freq: 1
  gradient_steps: 1
  n_steps: 10                     # n-step returns (was 1)
  noise_type: 'normal'
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[64, 64])"

aero-bench:
  eval_freq: 50000
  n_eval_episodes: 10
  eval_duration_s: 10.0
  checkpoint_freq: 200000
  keep_checkpoints: 1
  torch_threads: 1
  device: cpu
  backend: native                  # was dummy
  reward_baseline: passive_twin    # was none
  action_range: 2.0                # was none ([-1, 1])
