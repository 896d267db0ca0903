"""The polynomial reference governor on real invariant sets (MOAS of the lifted system)."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.base.errors import ConfigError, InfeasibleStartError
from refgov.core.governors import GovernorStep, PolynomialReferenceGovernor
from refgov.core.governors.polynomial import numba_available
from refgov.core.lifting import monomial_basis

from core_governed_systems import BOX, DECAY, GovernedSystem, synthetic_governor

REFERENCE_INDEX = [2]


BACKENDS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(
    not numba_available(), reason="numba (refgov[fast]) not installed"))]


def _governor(
    system: GovernedSystem, method: str, backend: str = "auto"
) -> PolynomialReferenceGovernor:
    return PolynomialReferenceGovernor(
        system.H, system.h, system.basis, REFERENCE_INDEX, DECAY, kappa_method=method,
        backend=backend,
    )


def _random_admissible_pairs(
    governor: PolynomialReferenceGovernor, system: GovernedSystem, count: int, seed: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pairs (x, v_prev) one step after a random admissible z_prev: kappa = 0 is admissible."""
    rng = np.random.default_rng(seed)
    points = rng.uniform(-BOX, BOX, size=(200 * count, 3))
    inside = points[governor.is_admissible(points)]
    assert inside.shape[0] >= count, "the test set is too thin to sample"
    return [(system.plant_step(z[:2], z[2:]), z[2:].copy()) for z in inside[:count]]


def _admissible_at(governor: PolynomialReferenceGovernor, x: np.ndarray, v: np.ndarray) -> bool:
    return bool(governor.is_admissible(governor.compose(x, v)))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("system_name", ["quadratic_system", "linear_system"])
def test_exact_kappa_agrees_with_bisection_and_is_admissible(
    system_name: str, backend: str, request: pytest.FixtureRequest
) -> None:
    system = request.getfixturevalue(system_name)
    exact, bisection = _governor(system, "exact", backend), _governor(system, "bisection", backend)
    tol = bisection.bisection_tol
    rng = np.random.default_rng(1)
    active = 0
    for x, v_prev in _random_admissible_pairs(exact, system, 300, seed=2):
        v_nom = rng.uniform(-2.5 * BOX, 2.5 * BOX, size=1)
        exact_step = exact.step(x, v_prev, v_nom)
        bisection_step = bisection.step(x, v_prev, v_nom)
        assert exact_step.admissible and bisection_step.admissible
        assert 0.0 <= exact_step.kappa <= 1.0
        assert _admissible_at(exact, x, exact_step.v)
        assert _admissible_at(exact, x, bisection_step.v)
        # the bisection's upper end is inadmissible, so the first exit cannot be later
        assert exact_step.kappa <= bisection_step.kappa + tol + 1e-12
        v_base = DECAY * v_prev
        direction = v_nom - v_base
        if exact_step.kappa < 1.0:
            active += 1
            # maximal: just beyond kappa the segment leaves the set
            beyond = v_base + min(1.0, exact_step.kappa + 0.1 * tol) * direction
            assert not _admissible_at(exact, x, beyond)
        # [0, kappa] admissible, not only its end
        for fraction in np.linspace(0.0, exact_step.kappa, 25):
            assert _admissible_at(exact, x, v_base + fraction * direction)
        if bisection_step.kappa > exact_step.kappa + tol:
            # only when the admissible kappas are not an interval: a gap lies in between
            grid = np.linspace(exact_step.kappa, bisection_step.kappa, 2001)[1:-1]
            assert not all(_admissible_at(exact, x, v_base + k * direction) for k in grid)
        else:
            assert abs(exact_step.kappa - bisection_step.kappa) <= tol + 1e-12
    assert active > 30, "too few cases where the governor acts"


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("method", ["exact", "bisection"])
@pytest.mark.parametrize("system_name", ["quadratic_system", "linear_system"])
def test_recursive_feasibility_and_update_law_over_long_runs(
    system_name: str, method: str, backend: str, request: pytest.FixtureRequest
) -> None:
    system = request.getfixturevalue(system_name)
    governor = _governor(system, method, backend)
    rng = np.random.default_rng(7)
    x, v = np.zeros(2), np.zeros(1)
    v_nom = np.zeros(1)
    kappas = []
    for _ in range(3000):
        if rng.random() < 0.05:  # random piecewise-constant nominal with random jumps
            v_nom = rng.uniform(-3.0 * BOX, 3.0 * BOX, size=1)
        v_nom_now = v_nom + 0.3 * rng.normal(size=1)
        step = governor.step(x, v, v_nom_now)
        assert isinstance(step, GovernorStep) and step.admissible
        np.testing.assert_allclose(
            step.v, DECAY * v + step.kappa * (v_nom_now - DECAY * v), rtol=1e-12, atol=1e-14
        )
        assert governor.is_admissible(governor.compose(x, step.v))
        kappas.append(step.kappa)
        x, v = system.plant_step(x, step.v), step.v
    assert min(kappas) < 0.5 and max(kappas) == 1.0  # both regimes were exercised


def test_inadmissible_state_is_flagged_not_raised(quadratic_system: GovernedSystem) -> None:
    governor = _governor(quadratic_system, "exact")
    x_outside = np.array([2.0 * BOX, 0.0])
    step = governor.step(x_outside, np.array([1.0]), np.array([2.0]))
    assert not step.admissible and step.kappa == 0.0
    np.testing.assert_allclose(step.v, [DECAY * 1.0], rtol=1e-15, atol=0)


def test_initialise_returns_nearest_admissible_reference(quadratic_system: GovernedSystem) -> None:
    governor = _governor(quadratic_system, "exact")
    x = np.array([1.2, 0.4])
    v_nom = np.array([8.0])
    assert not _admissible_at(governor, x, v_nom)
    v = governor.initialise(x, v_nom)
    assert _admissible_at(governor, x, v)
    grid = np.linspace(-2 * BOX, 3 * BOX, 20001)
    admissible = governor.is_admissible(np.column_stack([np.tile(x, (grid.size, 1)), grid]))
    best = np.min(np.abs(grid[admissible] - v_nom[0]))
    spacing = grid[1] - grid[0]
    assert abs(v[0] - v_nom[0]) <= best + spacing
    inside = np.array([0.5])
    assert _admissible_at(governor, x, inside)
    np.testing.assert_array_equal(governor.initialise(x, inside), inside)


def test_initialise_raises_from_an_impossible_start(quadratic_system: GovernedSystem) -> None:
    governor = _governor(quadratic_system, "exact")
    with pytest.raises(InfeasibleStartError, match="no admissible reference"):
        governor.initialise(np.array([2.0 * BOX, 2.0 * BOX]), np.array([1.0]), v_guess=[0.0])


def test_degree_three_basis_falls_back_to_bisection() -> None:
    basis = monomial_basis(2, 3)
    rows = np.vstack([np.eye(basis.size), -np.eye(basis.size)])
    governor = PolynomialReferenceGovernor(rows, np.ones(2 * basis.size), basis, [1], 0.9)
    assert governor.kappa_method == "bisection"
    step = governor.step([0.5], [0.0], [3.0])
    assert step.admissible and 0.0 < step.kappa < 1.0
    assert governor.is_admissible(governor.compose([0.5], step.v))
    # v_prev = 0, so v = kappa * 3: a little further is outside (the bisection is maximal)
    further = (step.kappa + 2 * governor.bisection_tol) * np.array([3.0])
    assert not governor.is_admissible(governor.compose([0.5], further))


def test_bad_configuration_is_rejected(quadratic_system: GovernedSystem) -> None:
    system = quadratic_system
    with pytest.raises(ConfigError, match="kappa_method"):
        PolynomialReferenceGovernor(system.H, system.h, system.basis, [2], DECAY, kappa_method="x")
    with pytest.raises(ConfigError, match="reference_index"):
        PolynomialReferenceGovernor(system.H, system.h, system.basis, [3], DECAY)
    with pytest.raises(ConfigError, match="columns"):
        PolynomialReferenceGovernor(system.H[:, :-1], system.h, system.basis, [2], DECAY)


@pytest.mark.parametrize("backend", BACKENDS)
def test_exact_and_bisection_steps_agree_on_the_synthetic_set(backend: str) -> None:
    """A step that the set limits (kappa < 1): both methods give admissible references, bisection's
    kappa within its tolerance below the exact one. Their speeds are measured by
    ``benchmarks/governor_step.py`` (ratios in one run), not by timed tests."""
    steps = {}
    for method in ("exact", "bisection"):
        governor, z0 = synthetic_governor(method, backend)
        x, v_prev = z0[governor.state_index], z0[governor.reference_index] / 0.98
        step = governor.step(x, v_prev, v_prev + 5.0)
        assert step.admissible and step.kappa < 1.0
        assert governor.is_admissible(governor.compose(x, step.v))
        steps[method] = (step.kappa, governor.bisection_tol)
    exact, (bisection, tol) = steps["exact"][0], steps["bisection"]
    assert exact - tol - 1e-12 <= bisection <= exact + 1e-12