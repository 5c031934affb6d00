# A generalist PPO for AeroQuarterCar-v0: configs/ppo.yml trained over the paper's grid of conditions
# (each episode of each car draws speed, IRI and airfoil area uniformly from the ranges below) and
# selected on the 7 grid conditions (aero-bench.eval_conditions; agents/README.md, "A generalist").
#   aero-bench train --algo ppo --config configs/ppo_generalist.yml --seed 0
# Everything else is configs/ppo.yml's (see its comments).  Shipped as ppo-generalist (agents/zoo/ppo_generalist,
# seed 0's best model): ahead of hinf-wheelhop at all 7 conditions and of the nominal-only ppo off-nominal
# (agents/README.md; its run record's config_sha256 is this file's before this comment was updated).
# Conditions are env_kwargs (keyword arguments of gym.make; see aero_env/config.py:make_config).
# The reward is the env's default j_rh reward (mean reward of an episode ~ -J_RH) and the policy
# sees the default sensor observation.  What made it fast and stable (agents/README.md, "Fast PPO"):
# the native vector env (128 cars on one core), short rollouts (many policy updates per sample),
# and gamma 0.995 (a 1 s horizon: with gamma 0.95 the policy converged to a myopic, saturating
# optimum and fell 1+ point after its peak; a learning-rate decay to 0 only hid that fall).
AeroQuarterCar-v0:
  n_timesteps: !!float 4.5e6      # ~2.5 min on 2 shared cores (the evaluations run the 7 conditions)
  policy: 'MlpPolicy'
  n_envs: 128                     # cars of the one native vector env (road seeds SEED .. SEED+127)
  normalize: "dict(norm_obs=True, norm_reward=False)"   # VecNormalize statistics are saved with the model
  env_kwargs:
    speed_kmh: 200.0
    iri: 3.5
    airfoil_area: 0.1
    randomize: {speed_kmh: [150.0, 250.0], iri: [2.0, 5.0], airfoil_area: [0.05, 0.15]}
    control_hz: 200.0
    duration_s: 10.0
    record_metrics: false         # training envs skip the end-of-episode metrics (evaluation records them)
  n_steps: 32                     # x 128 cars = 4096 steps (20 s of driving) per update: 4x the updates per
                                  # sample of 256 x 64 and 16x those of the former 8 x 2048
  batch_size: 1024
  n_epochs: 5
  gamma: 0.995                    # horizon ~200 steps = 1 s: the body mode (~1.3 Hz) is in it
  gae_lambda: 0.99                # with the privileged critic (below), as configs/ppo.yml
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
  checkpoint_freq: 262144
  keep_checkpoints: 2
  torch_threads: 1
  device: cpu
  backend: native                 # aero_env.sb3 adapter (VecMonitor for the episode returns)
  observer: kalman                # lqg's Kalman estimate as the actor's memory, as configs/ppo.yml (the filter is
                                  # designed at nominal; agents/README.md, "PPO with a Kalman filter's memory")
  critic_observation: state       # the privileged critic, as configs/ppo.yml (agents/README.md, "A privileged critic")
  reward_baseline: passive_twin   # reward - passive car's reward on the same road (agents.envs.PassiveTwinVecEnv)
  eval_conditions:                # suite v3's quarter-car grid (nominal, then the six off-nominal ones)
    - {speed_kmh: 200.0}
    - {speed_kmh: 150.0}
    - {speed_kmh: 250.0}
    - {iri: 2.0}
    - {iri: 5.0}
    - {airfoil_area: 0.05}
    - {airfoil_area: 0.15}
  action_distribution: bounded_mean_gaussian   # the clipped Gaussian with a tanh-bounded mean (agents/policies.py):
                                  # with an unbounded mean the policy crept into saturation after its peak
