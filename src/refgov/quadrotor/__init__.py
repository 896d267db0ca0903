"""The quadrotor application: parameters, model (Eqs. 2-9), controllers, thrusts (Eqs. 32-34).

See :mod:`refgov.quadrotor.parameters`, :mod:`refgov.quadrotor.model`,
:mod:`refgov.quadrotor.control` and :mod:`refgov.quadrotor.thrust`.
"""

from __future__ import annotations

from refgov.quadrotor.control import (
    collective_thrust,
    nominal_reference,
    r1,
    r2,
    torque_commands,
)
from refgov.quadrotor.model import (
    augmented_generator,
    closed_loop_matrices,
    design_state,
    design_system,
    plant_closed_loop,
    simplified_model_rhs,
)
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import (
    angle_constraint_rows,
    envelope_violation,
    mixing_matrix,
    rotor_thrust_polynomials,
    rotor_thrusts,
    torque_constraint_rows,
)

__all__ = [
    "QuadrotorParameters",
    "angle_constraint_rows",
    "augmented_generator",
    "closed_loop_matrices",
    "collective_thrust",
    "design_state",
    "design_system",
    "envelope_violation",
    "mixing_matrix",
    "nominal_reference",
    "plant_closed_loop",
    "r1",
    "r2",
    "rotor_thrust_polynomials",
    "rotor_thrusts",
    "simplified_model_rhs",
    "torque_commands",
    "torque_constraint_rows",
]
