"""The command governor (generic): its row quadratics, its bounds and search by brute force, and
its contract (admissible, never farther than the paper's governor, recursively feasible)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from refgov.base import constants
from refgov.base.errors import ConfigError
from refgov.core.governors import PolynomialReferenceGovernor
from refgov.core.governors.command import (
    MAX_BOXES,
    CommandGovernor,
    branch_and_bound_numpy,
    squared_distance_bound,
)
from refgov.core.governors.polynomial import numba_available
from refgov.core.lifting import (
    lifted_dynamics,
    monomial,
    monomial_basis,
    polynomial_constraint_rows,
)
from refgov.core.sets.admissible import AdmissibleSet
from refgov.core.sets.moas import maximal_admissible_set

needs_numba = pytest.mark.skipif(not numba_available(), reason="numba (refgov[fast]) not installed")
BACKENDS = ["numpy"] + (["numba"] if numba_available() else [])

#: A 2-reference test system: x+ = A x + B v, v+ = DECAY v, under x0 x1 <= 0.5, x0 <= 1 + x1^2
#: (a non-convex region) and the box |z_i| <= 3 on z = [x0, x1, v0, v1].
PLANT_A = np.array([[0.8, 0.15], [-0.1, 0.85]])
PLANT_B = np.array([[0.15, 0.05], [-0.05, 0.12]])
DECAY = 0.95
BOX = 3.0


@pytest.fixture(scope="module")
def two_reference_set() -> AdmissibleSet:
    A = np.zeros((4, 4))
    A[:2, :2], A[:2, 2:] = PLANT_A, PLANT_B
    A[2, 2] = A[3, 3] = DECAY
    basis = monomial_basis(4, 2)
    product_H, product_h = polynomial_constraint_rows(
        [1.0], [monomial(4, {0: 1, 1: 1})], -np.inf, 0.5, basis)
    curve_H, curve_h = polynomial_constraint_rows(
        [[1.0, -1.0]], [monomial(4, {0: 1}), monomial(4, {1: 2})], -np.inf, 1.0, basis)
    rows, bounds = [product_H, curve_H], [product_h, curve_h]
    for k, exponent in enumerate(basis.exponents):
        unit = np.zeros((1, basis.size))
        unit[0, k] = 1.0
        rows.append(unit)
        bounds.append(np.array([BOX ** int(exponent.sum())]))
        if np.any(exponent % 2):
            rows.append(-unit)
            bounds.append(np.array([BOX ** int(exponent.sum())]))
    Phi = lifted_dynamics(A, basis)
    result = maximal_admissible_set(Phi, np.vstack(rows), np.concatenate(bounds))
    return AdmissibleSet(result.polyhedron.H, result.polyhedron.h, basis, Phi,
                         reference_index=(2, 3), decay=(DECAY, DECAY), name="two")


def _row_values(a: np.ndarray, b: np.ndarray, C: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Rows at offsets d (..., r): a + b.d + d^T C d, shape (..., m)."""
    return a + d @ b.T + np.einsum("...j,mjl,...l->...m", d, C, d)


def _grid(radius: float, points: int) -> tuple[np.ndarray, float]:
    axis = np.linspace(-radius, radius, points)
    return np.array(list(itertools.product(axis, axis))), float(axis[1] - axis[0])


def _random_problem(rng: np.random.Generator, rows: int) -> tuple[np.ndarray, ...]:
    """Rows in 2-D with a feasible start at distance rho; some convex, some not."""
    b = rng.normal(size=(rows, 2))
    C = rng.normal(scale=0.3, size=(rows, 2, 2))
    C = 0.5 * (C + C.transpose(0, 2, 1))
    start = rng.normal(size=2)
    start *= rng.uniform(0.5, 2.0) / np.linalg.norm(start)
    # make every row hold at the start with a random slack, and many violated at d = 0
    a = -(start @ b.T + np.einsum("j,mjl,l->m", start, C, start)) - rng.uniform(0.0, 0.5, rows)
    return a, b, C, start


def test_row_quadratics_match_the_lifted_rows(two_reference_set: AdmissibleSet) -> None:
    governor = CommandGovernor.from_set(two_reference_set, backend="numpy")
    rng = np.random.default_rng(0)
    for _ in range(20):
        x, centre, d = rng.normal(size=2), rng.normal(size=2), rng.normal(size=(5, 2))
        a, b, C = governor.coefficients(x, centre)
        lifted = two_reference_set.lift(np.column_stack([np.tile(x, (5, 1)), centre + d]))
        expected = lifted @ governor.H.T - governor.h
        np.testing.assert_allclose(_row_values(a, b, C, d), expected, rtol=1e-12, atol=1e-12)


def test_one_row_dual_bound_is_a_lower_bound_and_tight_when_convex() -> None:
    rng = np.random.default_rng(1)
    grid, spacing = _grid(4.0, 401)
    for trial in range(60):
        b = rng.normal(size=2)
        C = rng.normal(scale=0.4, size=(2, 2))
        C = 0.5 * (C + C.T)
        if trial % 2 == 0:  # convex rows: the S-lemma makes the dual exact
            C = C @ C.T
        a = rng.uniform(0.1, 2.0)  # d = 0 violates the row
        bound = squared_distance_bound(a, b, C)
        values = a + grid @ b + np.einsum("kj,jl,kl->k", grid, C, grid)
        feasible = grid[values <= 0.0]
        if feasible.size == 0:
            continue
        closest = float(np.sqrt((feasible**2).sum(axis=1)).min())
        assert np.sqrt(bound) <= closest + 1e-12, "the dual bound exceeds a feasible distance"
        if trial % 2 == 0 and closest < 3.0:
            assert np.sqrt(bound) >= closest - 1.5 * spacing
    assert squared_distance_bound(-1.0, np.ones(2), np.eye(2)) == 0.0


@needs_numba
def test_dual_bound_of_many_rows_is_a_lower_bound() -> None:
    from refgov.core.governors import _command_kernels

    rng = np.random.default_rng(2)
    grid, _ = _grid(4.0, 201)
    for _ in range(40):
        a, b, C, start = _random_problem(rng, 12)
        theta, d, feasible = _command_kernels.dual_bound(a, b, C, start, 1e-11)
        values = _row_values(a, b, C, grid).max(axis=1)
        feasible_grid = grid[values <= 0.0]
        closest = float(np.sqrt((feasible_grid**2).sum(axis=1)).min())
        assert np.sqrt(theta) <= closest + 1e-12
        if feasible:
            assert _row_values(a, b, C, d).max() <= 0.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_search_answer_is_feasible_and_within_tol_of_brute_force(backend: str) -> None:
    if backend == "numba":
        from refgov.core.governors._command_kernels import branch_and_bound as search
    else:
        search = branch_and_bound_numpy
    rng = np.random.default_rng(3)
    tol = 1e-6
    for _ in range(20):
        a, b, C, start = _random_problem(rng, 10)
        rho = float(np.linalg.norm(start))
        best, gap, certified = search(a, b, C, start, rho, tol, MAX_BOXES, 400)
        assert _row_values(a, b, C, best).max() <= 0.0  # admissible, no tolerance
        distance = float(np.linalg.norm(best))
        assert distance <= rho
        grid, _ = _grid(rho, 301)
        values = _row_values(a, b, C, grid).max(axis=1)
        feasible = grid[(values <= 0.0) & (np.sqrt((grid**2).sum(axis=1)) <= rho)]
        brute = float(np.sqrt((feasible**2).sum(axis=1)).min()) if feasible.size else rho
        assert distance <= brute + gap + 1e-12  # never beaten by a feasible grid point
        if certified:  # to the round-off of best - (best - tol)
            assert gap <= tol + 1e-12
            assert distance <= brute + tol + 1e-12


@needs_numba
def test_both_searches_agree_within_the_tolerance() -> None:
    from refgov.core.governors._command_kernels import branch_and_bound

    rng = np.random.default_rng(4)
    tol = 1e-6
    for _ in range(40):
        a, b, C, start = _random_problem(rng, 8)
        rho = float(np.linalg.norm(start))
        plain = branch_and_bound_numpy(a, b, C, start, rho, tol, MAX_BOXES, 400)
        compiled = branch_and_bound(a, b, C, start, rho, tol, MAX_BOXES, 400)
        if plain[2] and compiled[2]:
            assert abs(np.linalg.norm(plain[0]) - np.linalg.norm(compiled[0])) <= tol


def _random_run(set_: AdmissibleSet, backend: str, steps: int, seed: int) -> dict[str, int]:
    """Random nominal references on the exact model: every answer admissible, never farther than
    the paper's governor's, and beta v(k-1) admissible at x(k) (recursive feasibility)."""
    cg = CommandGovernor.from_set(set_, backend=backend)
    rg = PolynomialReferenceGovernor.from_set(set_, backend=backend)
    rng = np.random.default_rng(seed)
    A = set_.dynamics[:4, :4]  # the degree-1 block of the lifted dynamics: z+ = A z
    x, v = np.zeros(2), np.zeros(2)
    v_nom = np.zeros(2)
    closer = 0
    for _ in range(steps):
        if rng.uniform() < 0.05:
            v_nom = rng.uniform(-6.0, 6.0, 2)
        assert rg.is_admissible(rg.compose(x, DECAY * v)), "beta v(k-1) left the set"
        step = cg.step(x, v, v_nom)
        paper = rg.step(x, v, v_nom)
        assert step.admissible and cg.is_admissible(cg.compose(x, step.v))
        assert np.linalg.norm(step.v - v_nom) <= np.linalg.norm(paper.v - v_nom) + 1e-12
        closer += int(np.linalg.norm(step.v - v_nom) < np.linalg.norm(paper.v - v_nom) - 1e-6)
        z = A @ np.concatenate([x, step.v])
        x, v = z[:2], step.v
    return {"closer": closer, "uncertified": cg.uncertified_steps, "searched": cg.searched_steps,
            "worst_gap": cg.worst_gap, "failures": cg.certification_failures}


def test_random_runs_never_leave_the_set(two_reference_set: AdmissibleSet) -> None:
    stats = _random_run(two_reference_set, "auto", 3000, seed=5)
    assert stats["searched"] > 300 and stats["closer"] > 100  # the search had work, and won
    # Non-convex rows with a duality gap can exhaust the box budget on a few steps: their
    # measured gap is still certified, and small.
    assert stats["uncertified"] <= 0.02 * stats["searched"] and stats["failures"] == 0
    assert stats["worst_gap"] <= 100 * constants.COMMAND_GOVERNOR_TOL


def test_numpy_path_keeps_the_contract(two_reference_set: AdmissibleSet) -> None:
    stats = _random_run(two_reference_set, "numpy", 300, seed=6)
    assert stats["searched"] > 30 and stats["closer"] > 10


def test_initialise_is_never_farther_than_the_papers(two_reference_set: AdmissibleSet) -> None:
    cg = CommandGovernor.from_set(two_reference_set)
    rg = PolynomialReferenceGovernor.from_set(two_reference_set)
    rng = np.random.default_rng(7)
    for _ in range(10):
        x, v_nom = rng.uniform(-0.5, 0.5, 2), rng.uniform(-8.0, 8.0, 2)
        v_cg, v_rg = cg.initialise(x, v_nom), rg.initialise(x, v_nom)
        assert cg.is_admissible(cg.compose(x, v_cg))
        assert np.linalg.norm(v_cg - v_nom) <= np.linalg.norm(v_rg - v_nom) + 1e-12


def test_command_governor_refuses_what_it_cannot_use(two_reference_set: AdmissibleSet) -> None:
    cubic = monomial_basis(4, 3)
    A = np.diag([0.5, 0.5, DECAY, DECAY])
    cubic_set = AdmissibleSet(np.vstack([np.eye(cubic.size), -np.eye(cubic.size)]),
                              np.ones(2 * cubic.size), cubic, lifted_dynamics(A, cubic),
                              reference_index=(2, 3), decay=DECAY, name="cubic")
    with pytest.raises(ConfigError, match="degree 3"):
        CommandGovernor.from_set(cubic_set)
    with pytest.raises(ConfigError, match="tol"):
        CommandGovernor.from_set(two_reference_set, tol=0.0)
    with pytest.raises(ConfigError, match="decay"):
        CommandGovernor.from_set(two_reference_set, decay=0.5)
    assert constants.COMMAND_GOVERNOR_TOL > 0.0
