# PPO for AeroQuarterCar-v0, in rl-baselines3-zoo's hyperparameter format.
#   aero-bench train --algo ppo --config configs/ppo.yml --seed 0 [--max-minutes 0.34]
#   python -m rl_zoo3.train --algo ppo --env AeroQuarterCar-v0 --gym-packages aero_env --conf-file configs/ppo.yml
# Conditions are env_kwargs (keyword arguments of gym.make; see aero_env/config.py:make_config).
# The reward is the env's default j_rh reward (mean reward of an episode ~ -J_RH) and the policy
# sees the default sensor observation.  What made it fast and stable (agents/README.md, "Fast PPO"):
# the native vector env (128 cars on one core), short rollouts (many policy updates per sample),
# and gamma 0.995 (a 1 s horizon: with gamma 0.95 the policy converged to a myopic, saturating
# optimum and fell 1+ point after its peak; a learning-rate decay to 0 only hid that fall).
AeroQuarterCar-v0:
  n_timesteps: !!float 9e6        # ~3 min on 2 shared cores; the best model comes at ~0.9-9M steps
  policy: 'MlpPolicy'
  n_envs: 128                     # cars of the one native vector env (road seeds SEED .. SEED+127)
  normalize: "dict(norm_obs=True, norm_reward=False)"   # VecNormalize statistics are saved with the model
  env_kwargs:
    speed_kmh: 200.0
    iri: 3.5
    airfoil_area: 0.1
    control_hz: 200.0
    duration_s: 10.0
    record_metrics: false         # training envs skip the end-of-episode metrics (evaluation records them)
  n_steps: 32                     # x 128 cars = 4096 steps (20 s of driving) per update: 4x the updates per
                                  # sample of 256 x 64 and 16x those of the former 8 x 2048
  batch_size: 1024
  n_epochs: 5
  gamma: 0.995                    # horizon ~200 steps = 1 s: the body mode (~1.3 Hz) is in it
  gae_lambda: 0.99                # with the privileged critic (below): +9.74 against +9.61 at 0.95 (agents/README.md)
  learning_rate: !!float 3e-4     # constant (no decay to 0)
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"

# Read by aero-bench train only (rl_zoo3 reads the environment section above).
aero-bench:
  eval_freq: 65536                # env steps between evaluations (J_RH on held-out road seeds 10000+)
  n_eval_episodes: 20             # cheap: the evaluation runs the weights-only actor on one vector env
  eval_duration_s: 10.0
  checkpoint_freq: 131072         # every checkpoint kept: the drift, 3x past the best step, is read from them
  keep_checkpoints: 70
  torch_threads: 1
  device: cpu
  backend: native                 # aero_env.sb3 adapter (VecMonitor for the episode returns)
  observer: kalman                # the actor also reads lqg's Kalman estimate (a filter of the sensors): a policy with
                                  # memory, learnt from scratch (agents/README.md, "PPO with a Kalman filter's memory")
  critic_observation: state       # the value network also reads the simulator's states (the actor does not):
                                  # a privileged critic, agents/README.md "A privileged critic"
  reward_baseline: passive_twin   # reward - passive car's reward on the same road (agents.envs.PassiveTwinVecEnv)
  action_distribution: bounded_mean_gaussian   # the clipped Gaussian with a tanh-bounded mean (agents/policies.py):
                                  # with an unbounded mean the policy crept into saturation after its peak
  log_std_min: -1.5               # a floor under the log std (std >= 0.22): without it the std fell to 0.07 and the
                                  # policy 0.49 points after a late peak (agents/README.md, "A floor under the std")
