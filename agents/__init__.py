"""agents: learned controllers (PPO, SAC, TD3) trained from rl_zoo3-format configs.

``aero-bench train`` (:mod:`agents.train`), config validation (:mod:`agents.config`), the
training vec-env factory (:mod:`agents.envs`), loading agents as policies (:mod:`agents.zoo`),
road-seed ranges (:mod:`agents.seeds`).  See ``agents/README.md``.
"""
