"""The classic scalar reference governor on the constant-reference admissible set."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.core.governors import ScalarReferenceGovernor
from refgov.core.sets.moas import constant_reference_admissible_set

PLANT_A = np.array([[0.9, 0.2], [-0.1, 0.8]])
PLANT_B = np.array([0.1, 0.2])


@pytest.fixture(scope="module")
def governor() -> ScalarReferenceGovernor:
    """Outputs y = x with |x0| <= 1, |x1| <= 0.5; O_inf over [x; v] with 5 % tightening."""
    result = constant_reference_admissible_set(
        PLANT_A,
        PLANT_B,
        np.vstack([np.eye(2), -np.eye(2)]),
        np.array([1.0, 0.5, 1.0, 0.5]),
        np.eye(2),
        epsilon=0.05,
    )
    return ScalarReferenceGovernor(result.polyhedron.H, result.polyhedron.h, n_state=2)


def test_scalar_governor_keeps_constraints_and_is_maximal(governor: ScalarReferenceGovernor) -> None:
    rng = np.random.default_rng(3)
    x, v = np.zeros(2), np.zeros(1)
    r = np.zeros(1)
    kappas = []
    for _ in range(2000):
        if rng.random() < 0.05:
            r = rng.uniform(-3.0, 3.0, size=1)
        step = governor.step(x, v, r)
        assert step.admissible and 0.0 <= step.kappa <= 1.0
        np.testing.assert_allclose(step.v, v + step.kappa * (r - v), rtol=1e-12, atol=1e-14)
        assert governor.is_admissible(x, step.v)
        assert np.all(np.abs(x) <= np.array([1.0, 0.5]) + 1e-9)
        if step.kappa < 1.0:  # maximal: a little further is outside
            assert not governor.is_admissible(x, v + (step.kappa + 1e-7) * (r - v))
        kappas.append(step.kappa)
        x, v = PLANT_A @ x + PLANT_B * step.v[0], step.v
    assert min(kappas) < 0.5 and max(kappas) == 1.0
    # the constant reference converges to the admissible value nearest a feasible r
    for _ in range(500):
        step = governor.step(x, v, np.array([0.5]))
        x, v = PLANT_A @ x + PLANT_B * step.v[0], step.v
    np.testing.assert_allclose(v, [0.5], rtol=0, atol=1e-9)


def test_scalar_governor_flags_an_outside_state(governor: ScalarReferenceGovernor) -> None:
    step = governor.step(np.array([5.0, 0.0]), np.array([0.2]), np.array([1.0]))
    assert not step.admissible and step.kappa == 0.0
    np.testing.assert_array_equal(step.v, [0.2])
