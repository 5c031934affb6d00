"""The paper's model on a full car: rigid body, four Table I corners, a two-track road.

Modules by responsibility: :mod:`~aero_env.full_car.params` (parameters and bounds),
:mod:`~aero_env.full_car.blocks` (the car block), :mod:`~aero_env.full_car.road` (the
two-track road and the rear wheels' delay), :mod:`~aero_env.full_car.plant` (the augmented
continuous plant) and :mod:`~aero_env.full_car.discrete` (its exact discretisation).
See ``docs/full_car.md``.
"""
