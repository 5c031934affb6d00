# PPO for AeroFullCar-v0 (the paper's full car, an airfoil at every corner), rl-baselines3-zoo's format.
#   aero-bench train --algo ppo --config configs/ppo_fullcar.yml --seed 0 --max-minutes 25
# One centralised policy: 35 observations (8 sensors per corner fl, fr, rl, rr, then the body's heave
# acceleration, pitch and roll rates) -> 4 airfoil commands (FL, FR, RL, RR).  The reward is the env's
# default: the mean over the corners of the quarter car's j_rh reward (episode mean ~ -mean corner J_RH).
# What carried over from configs/ppo.yml (agents/README.md): the passive-twin reward baseline, gamma 0.95,
# large rollouts (the per-step reward is dominated by the road), a linear learning-rate decay to 0 (a
# constant rate lets the clipped Gaussian's mean walk out of [-1, 1]), observation normalisation only.
# What is new: the native vector env through the SB3 adapter (backend: native, 64 cars on one core,
# ~50k car-steps/s instead of DummyVecEnv's ~1k per single env), so a rollout is 64 x 256 steps.
AeroFullCar-v0:
  n_timesteps: !!float 6e6        # the learning rate reaches 0 here; about 20-25 min on 2 shared cores
  policy: 'MlpPolicy'
  n_envs: 64                      # cars of the one native vector env (road seeds SEED .. SEED+63)
  normalize: "dict(norm_obs=True, norm_reward=False)"   # VecNormalize statistics are saved with the model
  env_kwargs:
    speed_kmh: 200.0
    iri: 3.5
    airfoil_area: 0.1
    control_hz: 200.0
    duration_s: 10.0
    record_metrics: false         # training cars skip the end-of-episode Welch metrics (evaluation records them)
  n_steps: 256                    # x 64 cars = 16384 steps (82 s of driving) per update, as configs/ppo.yml
  batch_size: 2048
  n_epochs: 10
  gamma: 0.95                     # horizon ~20 steps = 0.1 s
  gae_lambda: 0.95
  learning_rate: lin_3e-4         # linear decay to 0 at n_timesteps
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.0)"

# Read by aero-bench train only (rl_zoo3 reads the environment section above).
aero-bench:
  eval_freq: 250000               # env steps between evaluations (held-out road seeds 10000+); the best
                                  # model minimises the mean over the corners of <corner>_J_RH
                                  # (corner_mean_J_RH); the front-left J_RH is logged too
  n_eval_episodes: 10
  eval_duration_s: 10.0
  checkpoint_freq: 500000
  keep_checkpoints: 2
  torch_threads: 1
  device: cpu
  backend: native                 # aero_env.sb3 adapter (VecMonitor for the episode returns)
  reward_baseline: passive_twin   # reward - passive car's reward on the same road (agents.envs.PassiveTwinVecEnv)
  corner_weights: [3.0, 3.0, 1.0, 1.0]   # road-holding terms of FL, FR, RL, RR in training (the env's reward
                                  # weighs them equally): with equal weights the rear corners (which read the
                                  # front sensors as a preview of their road) reached +15 % at 1.25M steps
                                  # while the front ones stalled at +4.4 %, below hinf-wheelhop's +7.2 %
