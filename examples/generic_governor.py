"""The generic core on a system that is not a drone: a polynomial constraint made linear by lifting.

A stable two-state plant follows a reference v; the constraint x0 * x1 <= 1 is quadratic. Lift
z = [x0, x1, v] to its monomials of degree <= 2, compute the maximal output admissible set of the
lifted system (with v decaying by beta as the governor's fallback), and let the reference
governor keep the constraint while the nominal reference asks for too much.

Run: python examples/generic_governor.py
"""

from __future__ import annotations

import numpy as np

import refgov

A = np.array([[0.9, 0.2], [-0.1, 0.8]])
B = np.array([0.1, 0.2])
BETA = 0.95

# Augmented state z = [x0, x1, v] with the fallback v+ = beta v.
A_z = np.zeros((3, 3))
A_z[:2, :2], A_z[:2, 2], A_z[2, 2] = A, B, BETA

basis = refgov.monomial_basis(3, 2)  # 9 coordinates: z and its 6 degree-2 monomials
Phi = refgov.lifted_dynamics(A_z, basis)  # lift(A_z z) == Phi @ lift(z)
H_c, h_c = refgov.polynomial_constraint_rows([1.0], [refgov.monomial(3, {0: 1, 1: 1})], -np.inf, 1.0, basis)
H_b, h_b, _, _ = refgov.box_constraint_rows(basis, [-3.0] * 3, [3.0] * 3)  # keeps the set bounded
result = refgov.maximal_admissible_set(Phi, np.vstack([H_c, H_b]), np.concatenate([h_c, h_b]))
# The set together with what it was computed for: the lift, the dynamics, the reference and its
# fallback decay. The governor takes all of it from the set, so the pieces cannot mismatch.
O = refgov.AdmissibleSet(result.polyhedron.H, result.polyhedron.h, basis, Phi,
                         reference_index=(2,), decay=BETA, t_star=result.t_star)
print(O)

governor = refgov.PolynomialReferenceGovernor.from_set(O)
x, v = np.zeros(2), np.zeros(1)
worst = -np.inf
for k in range(300):
    v_nom = np.array([2.5 if k < 200 else 0.5])  # asks for x0*x1 well above 1 at steady state
    step = governor.step(x, v, v_nom)
    v = step.v
    worst = max(worst, x[0] * x[1])
    x = A @ x + B * v[0]
print(f"largest x0*x1 over the run: {worst:.4f} (limit 1); final reference {v[0]:.3f}")
assert worst <= 1.0 + 1e-9
