# PPO as a residual on lqg for AeroQuarterCar-v0, over the paper's grid: the command is clip(a_lqg + r, -1, 1),
# a_lqg lqg's command on its own Kalman estimate; the policy reads the sensors, a_lqg and the estimate (agents/residual.py), and starts
# as lqg (the bounded mean is 0 at initialisation).  Everything else is configs/ppo.yml's, with the privileged
# critic (agents/README.md, "PPO as a residual on lqg, with the privileged critic").
#   aero-bench train --algo ppo --config configs/ppo_residual_generalist.yml --seed 0
# ppo-residual-generalist: the same over the paper's grid (every car draws speed, IRI and area at every reset; the
# best model selected on the 7 grid conditions), as configs/ppo_generalist.yml does for the plain PPO.  Not shipped:
# seed 0 is 0.025 points below the nominal-only ppo-residual off-nominal (agents/README.md).
AeroQuarterCar-v0:
  n_timesteps: !!float 1.5e6      # ~30 s; the best model comes at 0.26-0.9M steps, then it falls (agents/README.md)
  policy: 'MlpPolicy'
  n_envs: 128
  normalize: "dict(norm_obs=True, norm_reward=False)"
  env_kwargs:
    speed_kmh: 200.0
    iri: 3.5
    airfoil_area: 0.1
    randomize: {speed_kmh: [150.0, 250.0], iri: [2.0, 5.0], airfoil_area: [0.05, 0.15]}
    control_hz: 200.0
    duration_s: 10.0
    record_metrics: false
  n_steps: 32
  batch_size: 1024
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.99
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"   # residual std e^-1 = 0.37

aero-bench:
  eval_freq: 65536
  n_eval_episodes: 20
  eval_duration_s: 10.0
  checkpoint_freq: 262144
  keep_checkpoints: 2
  torch_threads: 1
  device: cpu
  backend: native
  reward_baseline: passive_twin
  action_distribution: bounded_mean_gaussian   # r = tanh(head): 0 at initialisation (the agent starts as lqg)
  critic_observation: state
  residual_on: lqg
  residual_scale: 1.0
  eval_conditions:                # suite v3's quarter-car grid (nominal, then the six off-nominal ones)
    - {speed_kmh: 200.0}
    - {speed_kmh: 150.0}
    - {speed_kmh: 250.0}
    - {iri: 2.0}
    - {iri: 5.0}
    - {airfoil_area: 0.05}
    - {airfoil_area: 0.15}
