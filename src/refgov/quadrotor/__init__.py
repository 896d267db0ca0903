"""The quadrotor application: parameters, model (Eqs. 2-9), controllers, thrusts (Eqs. 32-34).

See :mod:`refgov.quadrotor.parameters`, :mod:`refgov.quadrotor.model` (open loop),
:mod:`refgov.quadrotor.control` (the commanded wrench, written once as polynomials),
:mod:`refgov.quadrotor.closed_loop` (the closed loop and the design model),
:mod:`refgov.quadrotor.thrust` (rotor thrusts and the envelope) and
:mod:`refgov.quadrotor.design` (the admissible sets), with the robust design
(:mod:`refgov.quadrotor.robust`, :mod:`refgov.quadrotor.mismatch`), the trajectories, the
scenarios, the start limits and the config file.

May import :mod:`refgov.base`, :mod:`refgov.io` and :mod:`refgov.core`.
"""

from __future__ import annotations

from refgov.quadrotor.closed_loop import (
    augmented_generator,
    closed_loop_matrices,
    design_system,
    plant_closed_loop,
)
from refgov.quadrotor.control import (
    collective_thrust,
    nominal_reference,
    r1,
    r2,
    torque_commands,
    wrench_polynomial,
)
from refgov.quadrotor.model import (
    aerodynamic_torque_polynomial,
    design_state,
    plant_state,
    simplified_model_rhs,
)
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import (
    angle_constraint_rows,
    envelope_excess,
    envelope_violation,
    mixing_matrix,
    rotor_thrust_polynomials,
    rotor_thrusts,
    torque_constraint_rows,
)

__all__ = [
    "QuadrotorParameters",
    "aerodynamic_torque_polynomial",
    "angle_constraint_rows",
    "augmented_generator",
    "closed_loop_matrices",
    "collective_thrust",
    "design_state",
    "design_system",
    "envelope_excess",
    "envelope_violation",
    "mixing_matrix",
    "nominal_reference",
    "plant_closed_loop",
    "plant_state",
    "r1",
    "r2",
    "rotor_thrust_polynomials",
    "rotor_thrusts",
    "simplified_model_rhs",
    "torque_commands",
    "torque_constraint_rows",
    "wrench_polynomial",
]
