"""AdmissibleSet keeps a set with what it was computed for; governors are built from it safely."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.base.errors import ConfigError, EmptySetError
from refgov.core.governors import GovernorStep, PolynomialReferenceGovernor, ScalarReferenceGovernor
from refgov.core.lifting import lifted_dynamics, monomial, monomial_basis, polynomial_constraint_rows
from refgov.core.lifting import box_constraint_rows
from refgov.core.sets import AdmissibleSet, maximal_admissible_set
from refgov.core.sets.admissible import content_digest

A_Z = np.array([[0.9, 0.2, 0.1], [-0.1, 0.8, 0.2], [0.0, 0.0, 0.95]])  # [x0, x1, v], v+ = 0.95 v
BASIS = monomial_basis(3, 2)
PHI = lifted_dynamics(A_Z, BASIS)


@pytest.fixture(scope="module")
def aset() -> AdmissibleSet:
    H_c, h_c = polynomial_constraint_rows([1.0], [monomial(3, {0: 1, 1: 1})], -np.inf, 1.0, BASIS)
    H_b, h_b, _, _ = box_constraint_rows(BASIS, [-3] * 3, [3] * 3)
    O = maximal_admissible_set(PHI, np.vstack([H_c, H_b]), np.concatenate([h_c, h_b]))
    return AdmissibleSet(O.polyhedron.H, O.polyhedron.h, BASIS, PHI, reference_index=(2,),
                         decay=0.95, name="example", t_star=O.t_star, rows_total=O.rows_total,
                         seconds=O.seconds)


def test_the_set_carries_what_it_was_computed_for(aset: AdmissibleSet) -> None:
    assert aset.dim == BASIS.size and aset.n_vars == 3 and aset.reference_index == (2,)
    assert aset.decay == (0.95,) and aset.rows == aset.H.shape[0] > 0
    np.testing.assert_allclose(np.linalg.norm(aset.H, axis=1), 1.0, rtol=0, atol=1e-15)
    assert not aset.H.flags.writeable
    z = np.array([0.1, -0.2, 0.3])
    assert aset.contains(z) == aset.contains_lifted(BASIS.lift(z))
    assert set(aset.summary()) == {"dim", "t_star", "rows", "rows_total", "seconds", "digest"}
    assert aset.summary()["digest"] == aset.digest() == content_digest(
        aset.H, aset.h, aset.exponents, aset.reference_index, aset.decay)
    # Rows that are unit already are kept bit for bit (a stored and reloaded set is unchanged).
    again = AdmissibleSet(aset.H, aset.h, BASIS, PHI, (2,), 0.95)
    np.testing.assert_array_equal(again.H, aset.H)


def test_pieces_that_do_not_fit_are_refused(aset: AdmissibleSet) -> None:
    with pytest.raises(ConfigError, match="do not hold reference"):
        AdmissibleSet(aset.H, aset.h, BASIS, PHI, reference_index=(2,), decay=0.9)
    with pytest.raises(ConfigError, match="reference_index"):
        AdmissibleSet(aset.H, aset.h, BASIS, PHI, reference_index=(3,), decay=0.95)
    with pytest.raises(ConfigError, match="dynamics"):
        AdmissibleSet(aset.H, aset.h, BASIS, PHI[:-1], reference_index=(2,), decay=0.95)
    with pytest.raises(ConfigError, match="columns"):
        AdmissibleSet(aset.H[:, :-1], aset.h, BASIS, PHI, reference_index=(2,), decay=0.95)
    with pytest.raises(ConfigError, match="needs their decay"):
        AdmissibleSet(aset.H, aset.h, BASIS, PHI, reference_index=(2,))
    with pytest.raises(ConfigError, match="empty"):
        AdmissibleSet(np.zeros((1, BASIS.size)), [-1.0], BASIS, PHI)


def test_from_set_matches_the_constructor_and_refuses_another_decay(aset: AdmissibleSet) -> None:
    built = PolynomialReferenceGovernor.from_set(aset, backend="numpy")
    manual = PolynomialReferenceGovernor(aset.H, aset.h, BASIS, [2], 0.95, backend="numpy")
    assert built.admissible_set is aset and manual.admissible_set is None
    rng = np.random.default_rng(3)
    for _ in range(50):
        x, v_prev, v_nom = rng.normal(0.0, 0.5, 2), rng.normal(0.0, 0.3, 1), rng.normal(0.0, 3.0, 1)
        a, b = built.step(x, v_prev, v_nom), manual.step(x, v_prev, v_nom)
        assert a.kappa == pytest.approx(b.kappa, rel=0, abs=1e-12)
        np.testing.assert_allclose(a.v, b.v, rtol=0, atol=1e-12)
    assert PolynomialReferenceGovernor.from_set(aset, decay=0.95).decay.tolist() == [0.95]
    with pytest.raises(ConfigError, match="computed for the decay"):
        PolynomialReferenceGovernor.from_set(aset, decay=0.9)
    no_reference = AdmissibleSet(aset.H, aset.h, BASIS, PHI)
    with pytest.raises(ConfigError, match="no reference"):
        PolynomialReferenceGovernor.from_set(no_reference)
    with pytest.raises(ConfigError, match="AdmissibleSet"):
        PolynomialReferenceGovernor.from_set((aset.H, aset.h))  # type: ignore[arg-type]


def test_governors_share_one_step_convention(aset: AdmissibleSet) -> None:
    poly = PolynomialReferenceGovernor.from_set(aset).step([0.0, 0.0], [0.0], [0.5])
    scalar = ScalarReferenceGovernor([[0.0, 1.0]], [1.0], n_state=1).step([0.0], [0.0], [0.5])
    for step in (poly, scalar):
        assert isinstance(step, GovernorStep) and step.admissible and 0.0 <= step.kappa <= 1.0
    assert scalar.kappa == 1.0 and scalar.v.tolist() == [0.5]


def test_empty_rows_raise_the_one_empty_set_error() -> None:
    with pytest.raises(EmptySetError):
        PolynomialReferenceGovernor(np.zeros((1, BASIS.size)), [-1.0], BASIS, [2], 0.95)
    with pytest.raises(EmptySetError):
        ScalarReferenceGovernor([[0.0, 0.0]], [-1.0], n_state=1)
