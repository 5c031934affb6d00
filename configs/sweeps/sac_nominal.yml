# Sweep: SAC on AeroQuarterCar-v0 at the nominal condition (200 km/h, IRI 3.5 m/km, 0.1 m^2).
#   aero-bench sweep --config configs/sweeps/sac_nominal.yml [--address auto]
# The training config is configs/sac.yml's (the shipped agent's), trained 1M steps per trial and
# evaluated every 50k steps on the held-out roads; the 'sweep' section at the end searches the learning
# rate, the target update and the discount.  6 configurations (2 gamma grid points x 3 samples) x 3 seeds
# = 18 trials, 18M steps.
AeroQuarterCar-v0:
  n_timesteps: !!float 1e6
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
  gamma: 0.98
  tau: 0.01
  train_freq: 1                   # every vectorised step (= n_envs env steps) ...
  gradient_steps: 1               # ... one gradient step: update ratio 1/8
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
  backend: dummy
  reward_baseline: passive_twin    # train on reward - passive car's reward on the same road (agents/envs.py)

sweep:
  algo: sac
  seeds: [0, 1, 2]
  num_samples: 3
  sample_seed: 0
  scheduler: none                 # asha or median (--scheduler)
  grace_period: 200000
  reduction_factor: 3
  space:
    gamma: {grid: [0.95, 0.98]}
    learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
    tau: {choice: [0.005, 0.01, 0.02]}
    batch_size: {choice: [256, 512]}
