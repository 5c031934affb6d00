"""agents: learned controllers (PPO, SAC, TD3) trained from rl_zoo3-format configs.

``aero-bench train`` (:mod:`agents.train`), config validation (:mod:`agents.config`), the
training vec-env factory (:mod:`agents.envs`), loading agents as policies and the shipped agents
(:mod:`agents.zoo`), the weights-only format (:mod:`agents.weights_only`), road-seed ranges
(:mod:`agents.seeds`).  Built on :mod:`aero_env` only (not on :mod:`baselines`).  See
``agents/README.md``.
"""
