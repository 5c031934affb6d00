# PPO for AeroQuarterCar-v0, in rl-baselines3-zoo's hyperparameter format.
#   aero-bench train --algo ppo --config configs/ppo.yml --seed 0
#   python -m rl_zoo3.train --algo ppo --env AeroQuarterCar-v0 --gym-packages aero_env --conf-file configs/ppo.yml
# Conditions are env_kwargs (keyword arguments of gym.make; see aero_env/config.py:make_config).
# The reward is the env's default j_rh reward (mean reward of an episode ~ -J_RH) and the policy
# sees the default sensor observation.
AeroQuarterCar-v0:
  n_timesteps: !!float 4e6        # the 30-min budget on 2 shared cores (the twin baseline doubles env cost)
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
  checkpoint_freq: 200000
  keep_checkpoints: 2
  torch_threads: 1
  device: cpu
  backend: dummy
  reward_baseline: passive_twin    # train on reward - passive car's reward on the same road (agents/envs.py)
