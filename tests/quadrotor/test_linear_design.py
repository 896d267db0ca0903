"""The classic linear set O_inf,L: its interval argument by brute force, and its place inside O_inf,Z."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from refgov.base import constants
from refgov.base.errors import ConfigError
from refgov.core.lifting import evaluate_polynomial
from refgov.quadrotor.design import REFERENCE_INDEX
from refgov.quadrotor.linear_design import (
    compute_linear_design,
    interval_linearised_rows,
    linear_envelope_design,
)
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import design_thrust_bounds, rotor_thrust_polynomials
from refgov.core.sets.lp import maximise

#: Positions of theta, v_x, phi, v_y in the design state (the bilinear terms' variables).
BILINEAR_VARIABLES = (1, 0, 5, 4)


@pytest.fixture(scope="module")
def linear(default_design):  # noqa: ANN001, ANN201 - EnvelopeDesign -> LinearEnvelopeDesign
    return linear_envelope_design(default_design.params, design=default_design, cache=False)


def _box_points(lower: np.ndarray, upper: np.ndarray, rng: np.random.Generator, per_axis: int) -> np.ndarray:
    """A grid (corners included) over the bilinear variables, the rest uniform in the box."""
    axes = [np.linspace(lower[j], upper[j], per_axis) for j in BILINEAR_VARIABLES]
    grid = np.array(list(itertools.product(*axes)))
    z = rng.uniform(lower, upper, (grid.shape[0], 8))
    z[:, list(BILINEAR_VARIABLES)] = grid
    return z


def _nonlinear_part(coefficients: np.ndarray, exponents: np.ndarray, z: np.ndarray) -> np.ndarray:
    keep = np.where(exponents.sum(axis=1) >= 2, 1.0, 0.0)
    return evaluate_polynomial(coefficients * keep, exponents, z)


def test_thrust_intervals_are_the_exact_range_over_the_box(linear) -> None:  # noqa: ANN001
    coefficients, exponents = rotor_thrust_polynomials(linear.params)
    z = _box_points(linear.box_lower, linear.box_upper, np.random.default_rng(1), 9)
    part = _nonlinear_part(coefficients, exponents, z)
    # sound: every state of the box has its bilinear part inside the interval ...
    assert np.all(part >= linear.thrust_term_lower - 1e-12)
    assert np.all(part <= linear.thrust_term_upper + 1e-12)
    # ... and tight: theta v_x and phi v_y share no variable, so the corners reach both ends
    np.testing.assert_allclose(part.max(axis=0), linear.thrust_term_upper, rtol=1e-12, atol=0)
    np.testing.assert_allclose(part.min(axis=0), linear.thrust_term_lower, rtol=1e-12, atol=0)


def test_linear_thrust_rows_imply_the_thrust_band_on_the_box(linear) -> None:  # noqa: ANN001
    params = linear.params
    coefficients, exponents = rotor_thrust_polynomials(params)
    low, high = design_thrust_bounds(params)
    H, h, _, _ = interval_linearised_rows(coefficients, exponents, low, high,
                                          linear.box_lower, linear.box_upper)
    rng = np.random.default_rng(2)
    z = _box_points(linear.box_lower, linear.box_upper, rng, 7)
    # push every point onto the boundary of one of its linear rows along q or p (free of the
    # bilinear variables), where the rows bind: the worst case of the implication
    slack = h[None, :] - z @ H.T
    row = np.argmin(slack, axis=1)
    for k in range(z.shape[0]):
        j = 2 if abs(H[row[k], 2]) > abs(H[row[k], 6]) else 6
        z[k, j] += slack[k, row[k]] / H[row[k], j]
    inside = np.all(z >= linear.box_lower, axis=1) & np.all(z <= linear.box_upper, axis=1)
    inside &= np.all(z @ H.T <= h + 1e-12, axis=1)
    assert inside.sum() > 500
    thrusts = evaluate_polynomial(coefficients, exponents, z[inside])
    assert thrusts.min() >= low - 1e-9 and thrusts.max() <= high + 1e-9
    # the rows are as tight as rows of this form can be: some boundary state reaches the band
    assert thrusts.max() >= high - 0.05 or thrusts.min() <= low + 0.05


def test_interval_rows_on_random_polynomials_by_brute_force() -> None:
    """The generic argument with shared variables (z0^2, z0 z1, z1^2, z0 z1 z2): never unsound."""
    rng = np.random.default_rng(3)
    exponents = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [2, 0, 0], [1, 1, 0],
                          [0, 2, 0], [1, 1, 1]])
    for _ in range(20):
        coefficients = rng.normal(size=(3, exponents.shape[0]))
        lower_box = -rng.uniform(0.2, 2.0, 3)
        upper_box = rng.uniform(0.2, 2.0, 3)
        bound = np.abs(coefficients).sum(axis=1) * 2.0
        H, h, nlo, nhi = interval_linearised_rows(coefficients, exponents, -bound, bound,
                                                  lower_box, upper_box)
        grid = np.array(list(itertools.product(*[np.linspace(lo, hi, 15)
                                                 for lo, hi in zip(lower_box, upper_box)])))
        part = _nonlinear_part(coefficients, exponents, grid)
        assert np.all(part >= nlo - 1e-12) and np.all(part <= nhi + 1e-12)
        held = np.all(grid @ H.T <= h + 1e-12, axis=1)
        values = evaluate_polynomial(coefficients, exponents, grid[held])
        assert np.all(np.abs(values) <= bound + 1e-9)


def test_interval_rows_reject_bad_input() -> None:
    with pytest.raises(ConfigError):
        interval_linearised_rows(np.ones((1, 2)), np.eye(3, dtype=int), 0.0, 1.0, -np.ones(3), np.ones(3))
    with pytest.raises(ConfigError):
        interval_linearised_rows(np.ones((1, 3)), np.eye(3, dtype=int), 0.0, 1.0, np.ones(3), -np.ones(3))


def _vertices(H: np.ndarray, h: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """Maximisers of random linear objectives over {H z <= h}: vertices of the set."""
    return np.array([maximise(rng.normal(size=H.shape[1]), H, h).x for _ in range(count)])


def _boundary_on_rays(H: np.ndarray, h: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """The boundary point of {H z <= h} (0 interior) on each ray from 0."""
    reach = directions @ H.T
    with np.errstate(divide="ignore"):
        t = np.where(reach > 0.0, h[None, :] / reach, np.inf).min(axis=1)
    return directions * t[:, None]


def test_every_real_state_admitted_by_linear_rg_is_admitted_by_the_lifted_set(
    linear, default_design  # noqa: ANN001
) -> None:
    rng = np.random.default_rng(4)
    L, Z = linear.L, default_design.Z
    widths = linear.box_upper - linear.box_lower
    directions = rng.normal(size=(400, 8)) * widths
    boundary = _boundary_on_rays(L.H, L.h, directions)
    vertices = _vertices(L.H, L.h, 60, rng)
    interior = boundary * rng.uniform(0.0, 1.0, (boundary.shape[0], 1))
    for points, atol in ((interior, constants.MEMBERSHIP_TOL), (boundary, 1e-8), (vertices, 1e-8)):
        assert np.all(L.contains(points, tol=1e-8))
        assert np.all(Z.contains(points, tol=atol)), "a state of O_inf,L outside O_inf,Z"
    # and strictly inside: on some rays O_inf,Z reaches farther (bisection on the lifted rows)
    beyond = 0
    for z in boundary[:100]:
        if Z.contains(1.05 * z):
            beyond += 1
    assert beyond > 0


def test_the_future_of_every_vertex_keeps_the_envelope(linear) -> None:  # noqa: ANN001
    """The soundness argument itself: z_k = A_z^k z stays in the box and in the thrust band."""
    params = linear.params
    coefficients, exponents = rotor_thrust_polynomials(params)
    low, high = design_thrust_bounds(params)
    vertices = _vertices(linear.L.H, linear.L.h, 40, np.random.default_rng(5))
    A = linear.L.dynamics
    z = vertices.copy()
    for _ in range(linear.L.t_star + 60):
        thrusts = evaluate_polynomial(coefficients, exponents, z)
        assert thrusts.min() >= low - 1e-8 and thrusts.max() <= high + 1e-8
        assert np.all(np.abs(z[:, [1, 5]]) <= params.theta_max + 1e-8)
        assert np.all(z >= linear.box_lower - 1e-8) and np.all(z <= linear.box_upper + 1e-8)
        z = z @ A.T


def test_linear_rg_is_the_classic_linear_governor(linear) -> None:  # noqa: ANN001
    """Degree-1 rows are linear in kappa: the exact kappa is min slack_i / (H_i d) over rising rows."""
    governor = linear.reference_governor("exact", "numpy")
    assert governor.basis.degree == 1
    rng = np.random.default_rng(6)
    states = _boundary_on_rays(linear.L.H, linear.L.h, rng.normal(size=(50, 8))) * 0.9
    for z in states:
        x = np.delete(z, REFERENCE_INDEX)
        v_prev = z[list(REFERENCE_INDEX)] / linear.params.decay_factor
        v_nom = v_prev + rng.normal(scale=5.0, size=2)
        step = governor.step(x, v_prev, v_nom)
        base = governor.compose(x, linear.params.decay_factor * v_prev)
        rise = governor.H[:, list(REFERENCE_INDEX)] @ (v_nom - linear.params.decay_factor * v_prev)
        slack = governor.h - governor.H @ base
        expected = min(1.0, float(np.min(np.where(rise > 0, np.maximum(slack, 0.0) / np.where(rise > 0, rise, 1.0), np.inf))))
        assert step.kappa == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_linear_design_is_cached_and_recomputed_when_corrupt(tmp_path: Path, default_design) -> None:  # noqa: ANN001
    params = default_design.params
    first = linear_envelope_design(params, design=default_design, cache=tmp_path)
    second = linear_envelope_design(params, cache=tmp_path)
    assert not first.from_cache and second.from_cache
    np.testing.assert_array_equal(first.L.H, second.L.H)
    np.testing.assert_array_equal(first.L.h, second.L.h)
    np.testing.assert_array_equal(first.box_upper, second.box_upper)
    (path,) = tmp_path.glob("linear-envelope-*.npz")
    path.write_bytes(b"not an npz file")
    third = linear_envelope_design(params, cache=tmp_path)
    assert not third.from_cache
    np.testing.assert_array_equal(third.L.H, first.L.H)


def test_linear_design_refuses_the_design_of_another_vehicle(default_design) -> None:  # noqa: ANN001
    with pytest.raises(ConfigError, match="other parameters"):
        compute_linear_design(QuadrotorParameters(m=0.8), default_design)
