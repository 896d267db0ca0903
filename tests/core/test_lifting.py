"""Monomial lifting: exact lifted dynamics, Kronecker identities, polynomials, minimal bases."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.linalg

from refgov.base.errors import ConfigError
from refgov.core.lifting import (
    MonomialBasis,
    Polynomial,
    duplication_matrix,
    elimination_matrix,
    evaluate_polynomial,
    lifted_dynamics,
    lifted_generator,
    minimal_basis,
    monomial,
    monomial_basis,
    polynomial_constraint_rows,
    polynomial_from_terms,
    polynomial_to_lifted,
)


def _kron_power(x: np.ndarray, degree: int) -> np.ndarray:
    result = x
    for _ in range(degree - 1):
        result = np.kron(result, x)
    return result


def test_basis_order_and_names() -> None:
    basis = monomial_basis(2, 2)
    assert basis.names(["a", "b"]) == ["a", "b", "a^2", "a*b", "b^2"]
    assert basis.size == 5 and basis.degree == 2 and basis.n_vars == 2
    assert basis.index((1, 1)) == 3
    assert basis == MonomialBasis.from_exponents(basis.exponents[::-1])
    assert hash(basis) == hash(monomial_basis(2, 2))
    with pytest.raises(ConfigError, match="basis order"):
        MonomialBasis(basis.exponents[::-1].copy())
    with pytest.raises(ConfigError, match="not in the basis"):
        basis.index((2, 1))


@pytest.mark.parametrize(("n_vars", "degree"), [(1, 3), (2, 2), (3, 3), (4, 2), (5, 3)])
def test_basis_size_and_lift_match_direct_evaluation(n_vars: int, degree: int) -> None:
    basis = monomial_basis(n_vars, degree)
    expected_size = sum(
        len(list(itertools.combinations_with_replacement(range(n_vars), d)))
        for d in range(1, degree + 1)
    )
    assert basis.size == expected_size
    points = np.random.default_rng(n_vars * 10 + degree).normal(size=(6, 3, n_vars))
    direct = np.prod(points[..., None, :] ** basis.exponents, axis=-1)
    np.testing.assert_allclose(basis.lift(points), direct, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(basis.lift(points[0, 0]), direct[0, 0], rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("degree", [2, 3])
@pytest.mark.parametrize("n_vars", [1, 2, 3, 4, 5])
def test_lift_commutes_with_dynamics(n_vars: int, degree: int) -> None:
    rng = np.random.default_rng(100 * n_vars + degree)
    basis = monomial_basis(n_vars, degree)
    for _ in range(3):
        a_matrix = rng.normal(size=(n_vars, n_vars))
        x = rng.normal(size=n_vars)
        lifted = lifted_dynamics(a_matrix, basis)
        np.testing.assert_allclose(
            lifted @ basis.lift(x), basis.lift(a_matrix @ x), rtol=1e-11, atol=1e-11
        )


@pytest.mark.parametrize(("n_vars", "degree"), [(1, 2), (3, 2), (4, 3), (3, 4)])
def test_elimination_duplication_identities(n_vars: int, degree: int) -> None:
    elimination = elimination_matrix(n_vars, degree)
    duplication = duplication_matrix(n_vars, degree)
    np.testing.assert_array_equal(elimination @ duplication, np.eye(elimination.shape[0]))
    x = np.random.default_rng(degree).normal(size=n_vars)
    kron = _kron_power(x, degree)
    homogeneous = monomial_basis(n_vars, degree, min_degree=degree).lift(x)
    np.testing.assert_allclose(elimination @ kron, homogeneous, rtol=1e-14, atol=0)
    np.testing.assert_allclose(duplication @ homogeneous, kron, rtol=1e-14, atol=0)
    np.testing.assert_allclose(duplication @ elimination @ kron, kron, rtol=1e-14, atol=0)


@pytest.mark.parametrize("n_vars", [2, 3, 8])
def test_degree_two_block_is_kronecker_formula(n_vars: int) -> None:
    a_matrix = np.random.default_rng(n_vars).normal(size=(n_vars, n_vars))
    basis = monomial_basis(n_vars, 2)
    lifted = lifted_dynamics(a_matrix, basis)
    expected = elimination_matrix(n_vars, 2) @ np.kron(a_matrix, a_matrix) @ duplication_matrix(
        n_vars, 2
    )
    np.testing.assert_allclose(lifted[n_vars:, n_vars:], expected, rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(lifted[:n_vars, :n_vars], a_matrix)
    np.testing.assert_array_equal(lifted[:n_vars, n_vars:], 0.0)
    np.testing.assert_array_equal(lifted[n_vars:, :n_vars], 0.0)


@pytest.mark.parametrize(("n_vars", "degree"), [(2, 2), (3, 3), (4, 2)])
def test_lifted_generator_discretises_to_lifted_discretisation(n_vars: int, degree: int) -> None:
    rng = np.random.default_rng(7 + n_vars)
    continuous_a = rng.normal(size=(n_vars, n_vars)) - 2.0 * np.eye(n_vars)
    sample_time = 0.3
    basis = monomial_basis(n_vars, degree)
    generator = lifted_generator(continuous_a, basis)
    np.testing.assert_allclose(
        scipy.linalg.expm(generator * sample_time),
        lifted_dynamics(scipy.linalg.expm(continuous_a * sample_time), basis),
        rtol=1e-10,
        atol=1e-12,
    )


def _block_diagonal_example() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    a_matrix = scipy.linalg.block_diag(rng.normal(size=(4, 4)), rng.normal(size=(4, 4)))
    seeds = np.vstack(
        [np.eye(8, dtype=np.int64), [monomial(8, {0: 1, 1: 1}), monomial(8, {4: 1, 5: 1})]]
    )
    return a_matrix, seeds


def test_minimal_basis_of_block_system_has_28_monomials_and_is_closed() -> None:
    a_matrix, seeds = _block_diagonal_example()
    basis = minimal_basis(a_matrix, seeds)
    assert basis.size == 8 + 10 + 10
    assert all(tuple(row) in basis for row in seeds)
    for indices in basis.index_tuples:  # no monomial mixes the two blocks
        assert len(indices) == 1 or (max(indices) < 4 or min(indices) >= 4)
    lifted = lifted_dynamics(a_matrix, basis)  # raises if not closed
    x = np.random.default_rng(0).normal(size=8)
    np.testing.assert_allclose(
        lifted @ basis.lift(x), basis.lift(a_matrix @ x), rtol=1e-12, atol=1e-12
    )
    full = monomial_basis(8, 2)
    full_lifted = lifted_dynamics(a_matrix, full)
    positions = [full.index(row) for row in basis.exponents]
    np.testing.assert_array_equal(lifted, full_lifted[np.ix_(positions, positions)])


def test_minimal_basis_of_dense_matrix_is_full() -> None:
    a_matrix = np.random.default_rng(1).normal(size=(3, 3))
    basis = minimal_basis(a_matrix, [monomial(3, {0: 2})])
    assert basis == monomial_basis(3, 2, min_degree=2)


def test_non_closed_basis_raises_and_names_the_missing_monomial() -> None:
    a_matrix, _ = _block_diagonal_example()
    basis = MonomialBasis.from_exponents(np.vstack([np.eye(8, dtype=np.int64), [monomial(8, {0: 1, 1: 1})]]))
    with pytest.raises(ConfigError, match=r"z0\^2|z0\*z2|z0\*z3|z1\^2|z1\*z2|z1\*z3|z2\^2|z2\*z3|z3\^2"):
        lifted_dynamics(a_matrix, basis)
    with pytest.raises(ConfigError, match="not closed"):
        lifted_generator(a_matrix, basis)


def test_polynomial_to_lifted_reproduces_evaluation() -> None:
    rng = np.random.default_rng(11)
    n_vars = 4
    basis = monomial_basis(n_vars, 3)
    exponents = np.vstack([np.zeros((1, n_vars), dtype=np.int64), basis.exponents[rng.choice(basis.size, 12, replace=False)]])
    coefficients = rng.normal(size=(3, exponents.shape[0]))
    lifted, offset = polynomial_to_lifted(coefficients, exponents, basis)
    points = rng.normal(size=(20, n_vars))
    np.testing.assert_allclose(
        basis.lift(points) @ lifted.T + offset,
        evaluate_polynomial(coefficients, exponents, points),
        rtol=1e-12,
        atol=1e-12,
    )
    with pytest.raises(ConfigError, match=r"z0\^4"):
        polynomial_to_lifted([1.0], [[4, 0, 0, 0]], basis)


def test_polynomial_from_terms_and_constraint_rows() -> None:
    n_vars = 3
    poly = polynomial_from_terms(
        n_vars, [{monomial(3, {0: 1, 1: 1}): 2.0, (0, 0, 0): -1.0}, {(0, 0, 1): 1.0}]
    )
    assert isinstance(poly, Polynomial) and poly.n_outputs == 2
    point = np.array([0.5, -2.0, 3.0])
    np.testing.assert_allclose(poly(point), [2.0 * 0.5 * -2.0 - 1.0, 3.0], rtol=1e-15, atol=0)
    basis = monomial_basis(n_vars, 2)
    rows, bounds = polynomial_constraint_rows(
        poly.coefficients, poly.exponents, [-np.inf, -1.0], [1.0, 2.0], basis
    )
    assert rows.shape == (3, basis.size)
    rng = np.random.default_rng(5)
    for z in rng.uniform(-2, 2, size=(200, n_vars)):
        values = poly(z)
        inside = bool(values[0] <= 1.0 and -1.0 <= values[1] <= 2.0)
        slack = bounds - rows @ basis.lift(z)
        assert inside == bool(np.all(slack >= 0.0)) or np.min(np.abs(slack)) < 1e-12
    with pytest.raises(ConfigError, match="lower bound above"):
        polynomial_constraint_rows([1.0], [[1, 0, 0]], 1.0, 0.0, basis)


def test_subset_and_jacobian() -> None:
    basis = monomial_basis(3, 2)
    sub = basis.subset([[0, 1, 1], [1, 0, 0]])
    assert sub.names() == ["z0", "z1*z2"]
    assert basis.subset(basis.degrees == 1) == monomial_basis(3, 1)
    z = np.array([0.3, -1.1, 2.0])
    step = 1e-6
    numeric = np.column_stack(
        [(basis.lift(z + step * e) - basis.lift(z - step * e)) / (2 * step) for e in np.eye(3)]
    )
    np.testing.assert_allclose(basis.jacobian(z), numeric, rtol=1e-7, atol=1e-8)


def test_lifted_dynamics_at_the_quadrotor_size_commutes_with_the_dynamics() -> None:
    """8 variables, degree 2 (the quadrotor's 44 monomials): ``Phi lift(z) = lift(A z)``.

    Its speed is measured by ``benchmarks/run.py`` (the set computation that calls it), not here.
    """
    rng = np.random.default_rng(2)
    a_matrix = rng.normal(size=(8, 8))
    basis = monomial_basis(8, 2)
    lifted = lifted_dynamics(a_matrix, basis)
    assert lifted.shape == (44, 44)
    for z in rng.normal(size=(3, 8)):
        np.testing.assert_allclose(lifted @ basis.lift(z), basis.lift(a_matrix @ z), rtol=1e-11,
                                   atol=1e-11)
