"""A reference governor in one call: a double integrator under LQR, constraints written as math.

The plant is a double integrator (position x0, velocity x1, sampled every 0.1 s) with an LQR
state feedback; its reference v enters through a gain N that makes the position follow v. Two
constraints, both polynomial in the state and the reference:

- the control u = -K x + N v must keep u^2 <= 1 (|u| <= 1),
- position times velocity must keep x0 * x1 <= 1 (no fast run far from the origin).

A step of the reference to 4 asks for u = 3.7 at once, and the ungoverned flight breaks both
constraints. ``refgov.reference_governor`` lifts the constraints to monomials of z = [x, v],
computes the maximal output admissible set and returns a governor that keeps both.

Run: python examples/double_integrator.py
"""

from __future__ import annotations

import control
import numpy as np

import refgov

A = np.array([[1.0, 0.1], [0.0, 1.0]])
B = np.array([[0.005], [0.1]])
K, _, _ = control.dlqr(A, B, np.eye(2), np.eye(1))
# closed loop with the reference as input: x+ = (A - B K) x + B N v, N making the DC gain of x0
# one (steady state x = (I - A + B K)^-1 B N v, so N = 1 / [(I - A + B K)^-1 B]_0)
N = 1.0 / float(np.linalg.solve(np.eye(2) - (A - B @ K), B)[0, 0])
sys = control.ss(A - B @ K, B * N, np.eye(2), 0, dt=0.1)

x, v = refgov.variables(sys)  # polynomial variables of the state and the reference input
u = -(K @ x) + N * v[0]  # u = -K x + N v; K @ x is an array of one expression, so is u
constraints = [u[0] ** 2 <= 1, x[0] * x[1] <= 1]  # (u ** 2 <= 1, an array of one, works too)
print("constraints:", *constraints, sep="\n  ")
gov = refgov.reference_governor(sys, constraints, decay=0.95, bounds=10.0)
print(gov.admissible_set)
print("lifted coordinates:", gov.basis.names([repr(z) for z in (*x, *v)]))


def fly(governed: bool, steps: int = 300) -> tuple[float, float, float, int]:
    """Largest u^2 and x0*x1 over the flight from rest, the final position and the samples at
    which the governor held the reference back (kappa < 1)."""
    state, v_prev = np.zeros(2), np.zeros(1)
    worst_u2 = worst_product = -np.inf
    held = 0
    for k in range(steps):
        v_nom = np.array([4.0 if k < 150 else -2.0])  # a step to 4, then to -2
        v_now = v_nom
        if governed:
            step = gov.step(state, v_prev, v_nom)  # GovernorStep: .v, .kappa, .admissible
            v_now, held = step.v, held + (step.kappa < 1.0)
        control_input = float(u[0](state, v_now))
        worst_u2 = max(worst_u2, control_input ** 2)
        worst_product = max(worst_product, state[0] * state[1])
        state = sys.A @ state + sys.B[:, 0] * v_now[0]
        v_prev = v_now
    return worst_u2, worst_product, float(state[0]), held


for label, governed in (("ungoverned", False), ("governed", True)):
    worst_u2, worst_product, position, held = fly(governed)
    print(f"{label:>10}: max u^2 = {worst_u2:8.4f}, max x0*x1 = {worst_product:7.4f} (limits 1), "
          f"final position {position:+.3f}" + (f", reference held back at {held} of 300 samples"
                                               if governed else ""))
# the last flight of the loop is the governed one: both constraints kept, and it got there
assert worst_u2 <= 1.0 + 1e-9 and worst_product <= 1.0 + 1e-9
assert abs(position + 2.0) < 1e-2
