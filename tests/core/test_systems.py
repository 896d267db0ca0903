"""Discrete-time systems: StateSpace intake, exact ZOH, Schur stability."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.core.systems import as_discrete_matrix, is_schur_stable, spectral_radius, zoh_discretise

control = pytest.importorskip("control")


def test_discrete_statespace_gives_its_a_matrix() -> None:
    a_matrix = np.array([[0.5, 0.1], [0.0, 0.8]])
    system = control.ss(a_matrix, np.eye(2), np.eye(2), np.zeros((2, 2)), dt=0.01)
    result = as_discrete_matrix(system)
    np.testing.assert_allclose(result, a_matrix, rtol=0.0, atol=0.0)


def test_continuous_statespace_is_rejected() -> None:
    system = control.ss(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), 0.0)
    with pytest.raises(ConfigError, match="dt"):
        as_discrete_matrix(system)


def test_array_intake_and_shape_errors() -> None:
    np.testing.assert_array_equal(as_discrete_matrix([[0.3]]), np.array([[0.3]]))
    with pytest.raises(ConfigError, match="square"):
        as_discrete_matrix(np.ones((2, 3)))
    with pytest.raises(ConfigError, match="non-finite"):
        as_discrete_matrix(np.array([[np.nan]]))


@pytest.mark.parametrize("rate", [-2.0, -0.3, 0.7])
def test_zoh_scalar_closed_form(rate: float) -> None:
    sample_time = 0.1
    discrete_a, discrete_b = zoh_discretise([[rate]], [[1.0]], sample_time)
    np.testing.assert_allclose(discrete_a, [[np.exp(rate * sample_time)]], rtol=1e-13, atol=0.0)
    expected_b = (np.exp(rate * sample_time) - 1.0) / rate
    np.testing.assert_allclose(discrete_b, [[expected_b]], rtol=1e-12, atol=0.0)


def test_zoh_double_integrator_and_one_dimensional_input() -> None:
    sample_time = 0.2
    discrete_a, discrete_b = zoh_discretise([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], sample_time)
    np.testing.assert_allclose(discrete_a, [[1.0, sample_time], [0.0, 1.0]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(discrete_b, [sample_time**2 / 2, sample_time], rtol=0, atol=1e-15)
    assert discrete_b.shape == (2,)
    with pytest.raises(ConfigError, match="sample time"):
        zoh_discretise([[0.0]], [[1.0]], 0.0)


def test_schur_stability_uses_the_margin() -> None:
    assert is_schur_stable(np.diag([0.99, -0.5]))
    assert not is_schur_stable(np.diag([1.0, 0.1]))
    rotation = np.array([[0.0, -1.2], [1.2, 0.0]])
    assert spectral_radius(rotation) == pytest.approx(1.2, rel=1e-12)
