"""aero-env: a Gymnasium benchmark of actively controlled aerodynamic surfaces for road holding.

``import aero_env`` registers ``AeroQuarterCar-v0`` (single env with ``max_episode_steps``
2000 = 10 s at the default 200 Hz, and a native vector env through
``vector_entry_point``).
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

ENV_ID = "AeroQuarterCar-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="aero_env.env:AeroQuarterCarEnv",
        vector_entry_point="aero_env.vector_env:AeroQuarterCarVectorEnv",
        max_episode_steps=2000,
    )

DAMPER_ENV_ID = "AeroQuarterCarDamper-v0"

if DAMPER_ENV_ID not in registry:
    # the same car, core and envs with a semi-active damper as the actuator (aero_env.semi_active)
    register(
        id=DAMPER_ENV_ID,
        entry_point="aero_env.env:AeroQuarterCarEnv",
        vector_entry_point="aero_env.vector_env:AeroQuarterCarVectorEnv",
        max_episode_steps=2000,
        kwargs={"actuator": "damper"},
    )

FULL_CAR_ENV_ID = "AeroFullCar-v0"

if FULL_CAR_ENV_ID not in registry:
    # the paper's full car, an airfoil at every corner (aero_env.full_car), on the same core and envs
    register(
        id=FULL_CAR_ENV_ID,
        entry_point="aero_env.env:AeroQuarterCarEnv",
        vector_entry_point="aero_env.vector_env:AeroQuarterCarVectorEnv",
        max_episode_steps=2000,
        kwargs={"vehicle": "full_car"},
    )

__all__ = ["ENV_ID", "DAMPER_ENV_ID", "FULL_CAR_ENV_ID", "__version__"]
