"""A missing nominal reference (None, NaN, inf) is kappa = 0: the fallback, in every governor path."""

from __future__ import annotations

import numpy as np
import pytest
from core_governed_systems import DECAY, GovernedSystem, synthetic_governor

from refgov.base.errors import ConfigError
from refgov.core.governors import PolynomialReferenceGovernor, ScalarReferenceGovernor
from refgov.core.governors.polynomial import numba_available
from refgov.core.lifting import monomial_basis
from refgov.core.sets.moas import constant_reference_admissible_set

BACKENDS = ["numpy"] + (["numba"] if numba_available() else [])
MISSING = [
    pytest.param(lambda r: None, id="none"),
    pytest.param(lambda r: np.full(r, np.nan), id="nan"),
    pytest.param(lambda r: np.r_[np.inf, np.zeros(r - 1)], id="inf-first"),
    pytest.param(lambda r: np.r_[np.zeros(r - 1), np.nan], id="nan-last"),
]


def _governor(system: GovernedSystem, backend: str, method: str = "exact") -> PolynomialReferenceGovernor:
    return PolynomialReferenceGovernor(system.H, system.h, system.basis, [2], DECAY,
                                       kappa_method=method, backend=backend)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("method", ["exact", "bisection"])
@pytest.mark.parametrize("missing", MISSING)
def test_missing_reference_is_the_fallback_step(backend: str, method: str, missing) -> None:  # noqa: ANN001
    governor, z0 = synthetic_governor(method, backend)
    r = governor.reference_index.size
    x, v_prev = z0[governor.state_index], z0[governor.reference_index] / 0.98
    step = governor.step(x, v_prev, missing(r))
    assert step.kappa == 0.0 and step.admissible
    np.testing.assert_array_equal(step.v, 0.98 * v_prev)  # exactly v+ = beta v
    # admissible is the test of the fallback pair: outside the set it is False, v still the fallback
    far = x + 50.0
    assert not governor.is_admissible(governor.compose(far, 0.98 * v_prev))
    step = governor.step(far, v_prev, missing(r))
    assert step.kappa == 0.0 and not step.admissible
    np.testing.assert_array_equal(step.v, 0.98 * v_prev)


def test_the_initialisation_refuses_a_missing_reference() -> None:
    governor, z0 = synthetic_governor("exact", "numpy")
    with pytest.raises(ConfigError, match="v_nom must be finite"):
        governor.initialise(z0[governor.state_index], [np.nan, 0.0])


def test_missing_reference_on_a_degree_3_lift_uses_the_generic_path() -> None:
    rng = np.random.default_rng(1)
    basis = monomial_basis(3, 3)
    rows = rng.normal(size=(60, basis.size))
    z0 = np.array([0.1, -0.2, 0.3])
    bounds = rows @ basis.lift(z0) + rng.uniform(0.05, 1.0, size=60)
    governor = PolynomialReferenceGovernor(rows, bounds, basis, [2], 0.9)
    assert governor.backend == "numpy" and governor._rows is None  # the generic bisection path
    step = governor.step(z0[:2], [z0[2] / 0.9], [np.nan])
    assert step.kappa == 0.0 and step.admissible
    np.testing.assert_array_equal(step.v, [0.9 * (z0[2] / 0.9)])


@pytest.mark.parametrize("backend", BACKENDS)
def test_after_a_failure_the_reference_decays_and_the_state_comes_to_rest_inside(
    quadratic_system: GovernedSystem, backend: str
) -> None:
    governor = _governor(quadratic_system, backend)
    x, v = np.zeros(2), np.zeros(1)
    fail_at, steps = 40, 400
    for k in range(steps):
        v_nom = np.array([2.5]) if k < fail_at else np.array([np.nan])
        step = governor.step(x, v, v_nom)
        assert step.admissible
        if k >= fail_at:
            assert step.kappa == 0.0
            np.testing.assert_array_equal(step.v, DECAY * v)
        elif k == fail_at - 1:
            assert step.kappa < 1.0  # the governor was working when the reference failed
            v_fail = step.v.copy()
        assert governor.is_admissible(governor.compose(x, step.v))
        v = step.v
        x = quadratic_system.plant_step(x, v)
    # rest: v = DECAY^(steps - fail_at) v_fail and the stable plant follows it to the origin
    np.testing.assert_allclose(v, DECAY ** (steps - fail_at) * v_fail, rtol=1e-12, atol=0)
    assert abs(v_fail[0]) > 1.0 and np.linalg.norm(x) < 1e-6


@pytest.mark.parametrize("missing", MISSING)
def test_scalar_governor_holds_the_reference_when_it_is_missing(missing) -> None:  # noqa: ANN001
    A = np.array([[0.9, 0.2], [-0.1, 0.8]])
    B = np.array([0.1, 0.2])
    result = constant_reference_admissible_set(
        A, B, np.vstack([np.eye(2), -np.eye(2)]), np.array([1.0, 0.5, 1.0, 0.5]), np.eye(2),
        epsilon=0.05,
    )
    governor = ScalarReferenceGovernor(result.polyhedron.H, result.polyhedron.h, n_state=2)
    x, v = np.zeros(2), np.zeros(1)
    kappas = []
    for _ in range(200):  # move towards r = 3 (the constraints bind) ...
        step = governor.step(x, v, [3.0])
        kappas.append(step.kappa)
        x, v = A @ x + B * step.v[0], step.v
    assert 0.0 < v[0] < 3.0 and any(0.0 < k < 1.0 for k in kappas)
    for _ in range(50):  # ... then the reference is lost: kappa = 0, the reference held (decay 1)
        step = governor.step(x, v, missing(1))
        assert step.kappa == 0.0 and step.admissible
        np.testing.assert_array_equal(step.v, v)
        assert governor.is_admissible(x, step.v)
        x, v = A @ x + B * step.v[0], step.v
    step = governor.step(x + 10.0, v, missing(1))
    assert step.kappa == 0.0 and not step.admissible
    np.testing.assert_array_equal(step.v, v)
