"""aero-env: a Gymnasium benchmark of actively controlled aerodynamic surfaces for road holding.

``import aero_env`` registers ``AeroQuarterCar-v0``, ``AeroQuarterCarDamper-v0`` and ``AeroFullCar-v0``
(single env with ``max_episode_steps`` 2000 = 10 s at the default 200 Hz, and a native vector env
through ``vector_entry_point``).
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

ENV_ID = "AeroQuarterCar-v0"

DAMPER_ENV_ID = "AeroQuarterCarDamper-v0"
FULL_CAR_ENV_ID = "AeroFullCar-v0"

# One env class pair for every variant; a variant is its model's keyword (the damper as the actuator,
# aero_env.semi_active; the paper's full car with an airfoil at every corner, aero_env.full_car).
for _id, _kwargs in ((ENV_ID, {}), (DAMPER_ENV_ID, {"actuator": "damper"}), (FULL_CAR_ENV_ID, {"vehicle": "full_car"})):
    if _id not in registry:
        register(
            id=_id,
            entry_point="aero_env.env:AeroQuarterCarEnv",
            vector_entry_point="aero_env.vector_env:AeroQuarterCarVectorEnv",
            max_episode_steps=2000,
            kwargs=_kwargs,
        )
del _id, _kwargs

__all__ = ["ENV_ID", "DAMPER_ENV_ID", "FULL_CAR_ENV_ID", "__version__"]
