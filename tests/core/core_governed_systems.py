"""Governed test systems (shared by the core tests): plant, lift and invariant sets."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from refgov.core.governors import PolynomialReferenceGovernor
from refgov.core.lifting import (
    MonomialBasis,
    lifted_dynamics,
    monomial,
    monomial_basis,
    polynomial_constraint_rows,
)
from refgov.core.sets.moas import maximal_admissible_set

#: Stable 2-state plant x+ = A x + B v; DC gain (1.5, 0.25), so x0*x1 <= 1 binds near v = 1.63.
PLANT_A = np.array([[0.9, 0.2], [-0.1, 0.8]])
PLANT_B = np.array([0.1, 0.2])
DECAY = 0.95
BOX = 3.0


@dataclass(frozen=True)
class GovernedSystem:
    """Augmented z = [x0, x1, v] with v+ = DECAY v, a lift and an invariant set over it."""

    augmented_a: np.ndarray
    basis: MonomialBasis
    H: np.ndarray
    h: np.ndarray

    def plant_step(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        return PLANT_A @ x + PLANT_B * float(v[0])


def _augmented() -> np.ndarray:
    augmented = np.zeros((3, 3))
    augmented[:2, :2] = PLANT_A
    augmented[:2, 2] = PLANT_B
    augmented[2, 2] = DECAY
    return augmented


def _box_rows(basis: MonomialBasis) -> tuple[np.ndarray, np.ndarray]:
    """|z^e| <= BOX^deg(e) for every monomial (implied by |z_i| <= BOX); no z_i^2 >= 0 row."""
    rows, bounds = [], []
    for k, exponent in enumerate(basis.exponents):
        unit = np.zeros(basis.size)
        unit[k] = 1.0
        limit = BOX ** int(exponent.sum())
        rows.append(unit)
        bounds.append(limit)
        if np.any(exponent % 2):  # an even power is nonnegative: its lower bound is not needed
            rows.append(-unit)
            bounds.append(limit)
    return np.array(rows), np.array(bounds)


def quadratic_system_data() -> GovernedSystem:
    """Degree-2 lift with the polynomial constraint x0 * x1 <= 1 plus the box rows."""
    augmented = _augmented()
    basis = monomial_basis(3, 2)
    product_rows, product_bounds = polynomial_constraint_rows(
        [1.0], [monomial(3, {0: 1, 1: 1})], -np.inf, 1.0, basis
    )
    box_rows, box_bounds = _box_rows(basis)
    result = maximal_admissible_set(
        lifted_dynamics(augmented, basis),
        np.vstack([product_rows, box_rows]),
        np.concatenate([product_bounds, box_bounds]),
    )
    return GovernedSystem(augmented, basis, result.polyhedron.H, result.polyhedron.h)


def linear_system_data() -> GovernedSystem:
    """Degree-1 lift (the plain linear case) with |x0| <= 1, |x1| <= 0.5, |v| <= BOX."""
    augmented = _augmented()
    basis = monomial_basis(3, 1)
    rows = np.vstack([np.eye(3), -np.eye(3)])
    bounds = np.array([1.0, 0.5, BOX, 1.0, 0.5, BOX])
    result = maximal_admissible_set(augmented, rows, bounds)
    return GovernedSystem(augmented, basis, result.polyhedron.H, result.polyhedron.h)


def synthetic_governor(
    method: str, backend: str = "numpy"
) -> tuple[PolynomialReferenceGovernor, np.ndarray]:
    """About 400 random rows over the full 44-monomial lift of n = 8 (the quadrotor's size),
    with the point ``z0`` strictly inside; references at 3 and 7, decay 0.98."""
    rng = np.random.default_rng(0)
    basis = monomial_basis(8, 2)
    rows = rng.normal(size=(400, basis.size))
    z0 = 0.1 * rng.normal(size=8)
    bounds = rows @ basis.lift(z0) + rng.uniform(0.05, 1.0, size=400)
    governor = PolynomialReferenceGovernor(
        rows, bounds, basis, [3, 7], 0.98, kappa_method=method, backend=backend
    )
    return governor, z0
