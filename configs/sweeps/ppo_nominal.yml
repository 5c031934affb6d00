# Sweep: PPO on AeroQuarterCar-v0 at the nominal condition (200 km/h, IRI 3.5 m/km, 0.1 m^2).
#   aero-bench sweep --config configs/sweeps/ppo_nominal.yml                 # local Ray, this machine's CPUs
#   aero-bench sweep --config configs/sweeps/ppo_nominal.yml --address auto  # a cluster (docs/scale.md)
# The training config is configs/ppo.yml's (the shipped agent's), trained 2M steps per trial (its
# learning rate decays linearly to 0 at n_timesteps), evaluated every 100k steps on the held-out roads;
# the 'sweep' section at the end searches the update's hyperparameters.  8 configurations (2 gamma grid
# points x 4 samples) x 3 seeds = 24 trials, 48M steps; cost: docs/scale.md.
AeroQuarterCar-v0:
  n_timesteps: !!float 2e6        # per trial (configs/ppo.yml trains the shipped agent 4M steps)
                                  # Longer runs drift: the clipped-Gaussian mean walks out of [-1, 1], the
                                  # airfoil saturates (90 % of the time by 3M steps) and J_RH returns to 1;
                                  # the linear decay to 0 at 2M steps held the best level (agents/README.md)
  policy: 'MlpPolicy'
  n_envs: 8
  normalize: "dict(norm_obs=True, norm_reward=False)"   # VecNormalize statistics are saved with the model
                                  # (short runs with reward normalisation and 4096-step rollouts traded
                                  # comfort for J_RH: -7 % J_C; this setting did not: see agents/README.md)
  env_kwargs:
    speed_kmh: 200.0
    iri: 3.5
    airfoil_area: 0.1
    control_hz: 200.0
    duration_s: 10.0
    record_metrics: false         # training envs skip the end-of-episode Welch metrics (evaluation records them)
  n_steps: 2048                   # x 8 envs = 16384 steps (82 s of driving) per update: the per-step
                                  # reward is dominated by the road, so large batches average it out
  batch_size: 1024
  n_epochs: 10
  gamma: 0.95                     # horizon ~20 steps = 0.1 s: an action's effect on the tyre is over by then
  gae_lambda: 0.95
  learning_rate: lin_3e-4         # linear decay to 0 at n_timesteps (a constant rate drifted after ~1.2M steps)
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
  checkpoint_freq: 100000          # a killed trial loses at most 100k steps
  keep_checkpoints: 1
  torch_threads: 1
  device: cpu
  backend: dummy
  reward_baseline: passive_twin    # train on reward - passive car's reward on the same road (agents/envs.py)

sweep:
  algo: ppo
  seeds: [0, 1, 2]
  num_samples: 4                  # draws of the random dimensions per grid point
  sample_seed: 0
  scheduler: none                 # asha or median: early stopping by the best J_RH so far (--scheduler)
  grace_period: 400000            # steps before a scheduler may stop a trial
  reduction_factor: 3
  space:
    gamma: {grid: [0.95, 0.98]}
    learning_rate: {loguniform: [1.0e-4, 1.0e-3], schedule: linear}
    n_epochs: {choice: [5, 10]}
    clip_range: {uniform: [0.1, 0.3]}
