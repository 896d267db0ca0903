"""The governor's fast paths: slack cache and compiled kernel give the full evaluation's answers."""

from __future__ import annotations

import numpy as np
import pytest
from core_governed_systems import DECAY, GovernedSystem, synthetic_governor

from refgov.base.errors import ConfigError
from refgov.core.governors import PolynomialReferenceGovernor
from refgov.core.governors.polynomial import numba_available
from refgov.core.lifting import monomial_basis

needs_numba = pytest.mark.skipif(
    not numba_available(), reason="numba (refgov[fast]) not installed"
)


def _walk(governor: PolynomialReferenceGovernor, z0: np.ndarray, steps: int, seed: int):
    """Random nearby states and nominal references: (x, v_prev, v_nom) triples."""
    rng = np.random.default_rng(seed)
    x = z0[governor.state_index].copy()
    v_prev = z0[governor.reference_index] / 0.98
    cases = []
    for _ in range(steps):
        x = x + 0.01 * rng.normal(size=x.size)
        v_nom = v_prev + rng.normal(scale=2.0, size=v_prev.size)
        cases.append((x.copy(), v_prev.copy(), v_nom))
        if rng.random() < 0.5:
            v_prev = 0.98 * v_prev + 0.3 * (v_nom - 0.98 * v_prev)
    return cases


def _cold(
    governor: PolynomialReferenceGovernor, case: tuple
) -> tuple[np.ndarray, float, bool]:
    governor.reset_cache()  # the reference point is the state itself: no history
    return governor.step_trusted(*case)


@pytest.mark.parametrize("method", ["exact", "bisection"])
def test_slack_cache_does_not_change_answers(method: str) -> None:
    warm, z0 = synthetic_governor(method, "numpy")
    cold, _ = synthetic_governor(method, "numpy")
    acting = 0
    for case in _walk(warm, z0, 300, seed=3):
        v, kappa, admissible = warm.step_trusted(*case)
        v_cold, kappa_cold, admissible_cold = _cold(cold, case)
        assert admissible == admissible_cold
        assert kappa == pytest.approx(kappa_cold, abs=1e-12)
        np.testing.assert_allclose(v, v_cold, rtol=1e-12, atol=1e-12)
        if admissible:
            assert warm.is_admissible(warm.compose(case[0], v))
        acting += kappa < 1.0
    assert acting > 30


@needs_numba
@pytest.mark.parametrize("method", ["exact", "bisection"])
def test_numba_backend_matches_numpy_on_random_cases(method: str) -> None:
    compiled, z0 = synthetic_governor(method, "numba")
    plain, _ = synthetic_governor(method, "numpy")
    assert compiled.backend == "numba" and plain.backend == "numpy"
    for case in _walk(plain, z0, 300, seed=5):
        v, kappa, admissible = compiled.step_trusted(*case)
        v_plain, kappa_plain, admissible_plain = plain.step_trusted(*case)
        assert admissible == admissible_plain
        assert kappa == pytest.approx(kappa_plain, abs=1e-12)
        np.testing.assert_allclose(v, v_plain, rtol=1e-12, atol=1e-12)


@needs_numba
@pytest.mark.parametrize("method", ["exact", "bisection"])
def test_numba_backend_matches_numpy_on_a_small_set(
    method: str, quadratic_system: GovernedSystem
) -> None:
    system = quadratic_system
    make = lambda backend: PolynomialReferenceGovernor(
        system.H,
        system.h,
        system.basis,
        [2],
        DECAY,
        kappa_method=method,
        backend=backend,
    )
    compiled, plain = make("numba"), make("numpy")
    rng = np.random.default_rng(11)
    x, v = np.zeros(2), np.zeros(1)
    for _ in range(500):
        v_nom = rng.uniform(-8.0, 8.0, size=1)
        step_c, step_p = compiled.step(x, v, v_nom), plain.step(x, v, v_nom)
        assert step_c.admissible == step_p.admissible
        assert step_c.kappa == pytest.approx(step_p.kappa, abs=1e-12)
        x, v = system.plant_step(x, step_p.v), step_p.v
    # an inadmissible state is flagged the same way
    outside = compiled.step(np.array([6.0, 0.0]), np.array([1.0]), np.array([2.0]))
    assert not outside.admissible and outside.kappa == 0.0
    np.testing.assert_array_equal(outside.v, plain.step([6.0, 0.0], [1.0], [2.0]).v)


@needs_numba
def test_numba_backend_matches_numpy_on_the_quadrotor_set() -> None:
    from refgov.quadrotor.design import design_envelope
    from refgov.quadrotor.parameters import QuadrotorParameters
    from refgov.jobs.runs import run_scenario

    params = QuadrotorParameters()
    design = design_envelope(params)
    result = run_scenario(
        "paper-c", params, design=design, with_ungoverned=False
    ).result
    for method in ("exact", "bisection"):
        governors = [
            design.reference_governor(method, backend)
            for backend in ("numba", "numpy")
        ]
        for k in range(1, result.s.shape[0], 3):
            case = (
                result.s[k, 2:8].copy(),
                result.v[k - 1].copy(),
                result.v_nom[k].copy(),
            )
            (v_c, k_c, a_c), (v_p, k_p, a_p) = (
                g.step_trusted(*case) for g in governors
            )
            assert a_c == a_p
            np.testing.assert_allclose(v_c, v_p, rtol=1e-9, atol=1e-9)
            assert k_c == pytest.approx(k_p, abs=1e-10)
            assert governors[1].is_admissible(governors[1].compose(case[0], v_c))
        if method == "exact":  # replaying the governed flight reproduces its kappas
            assert k_p == pytest.approx(result.kappa[k], abs=1e-9)


def test_backend_choice_is_validated() -> None:
    basis = monomial_basis(2, 2)
    rows = np.vstack([np.eye(basis.size), -np.eye(basis.size)])
    with pytest.raises(ConfigError, match="backend"):
        PolynomialReferenceGovernor(
            rows, np.ones(2 * basis.size), basis, [1], 0.9, backend="x"
        )
    numpy_governor = PolynomialReferenceGovernor(
        rows, np.ones(2 * basis.size), basis, [1], 0.9, backend="numpy"
    )
    assert numpy_governor.backend == "numpy"
    auto = PolynomialReferenceGovernor(rows, np.ones(2 * basis.size), basis, [1], 0.9)
    assert auto.backend == ("numba" if numba_available() else "numpy")
    cubic = monomial_basis(2, 3)
    rows3 = np.vstack([np.eye(cubic.size), -np.eye(cubic.size)])
    assert (
        PolynomialReferenceGovernor(
            rows3, np.ones(2 * cubic.size), cubic, [1], 0.9
        ).backend
        == "numpy"
    )
