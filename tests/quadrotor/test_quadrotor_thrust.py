"""Mixing (32)-(33), rotor thrusts (34), thrust polynomials and the linear rows over z."""

from __future__ import annotations

import math

import numpy as np
import pytest

from refgov.core.lifting import evaluate_polynomial
from refgov.quadrotor.control import collective_thrust, torque_commands
from refgov.quadrotor.model import design_state, plant_state
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import (
    angle_constraint_rows,
    envelope_violation,
    mixing_matrix,
    rotor_positions,
    rotor_thrust_polynomials,
    rotor_thrusts,
    torque_bounds,
    torque_constraint_rows,
)


def _random_sv(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    s = rng.normal(size=(n, 8)) * [3, 3, 2, 0.4, 3, 2, 0.4, 3]
    v = rng.normal(size=(n, 2)) * 2
    return s, v


def test_plus_mixing_matrix_is_eq_33(paper: QuadrotorParameters) -> None:
    l, rho = paper.l, paper.rho
    expected = np.array([[1, 1, 1, 1], [l, 0, -l, 0], [0, -l, 0, l], [rho, -rho, rho, -rho]], dtype=float)
    np.testing.assert_array_equal(mixing_matrix(paper), expected)


@pytest.mark.parametrize("layout", ["plus", "x"])
def test_mixing_matrix_is_the_rigid_body_wrench(layout: str, paper: QuadrotorParameters) -> None:
    """Torque rows equal r_i x (0, 0, T_i) summed over the rotors; arm length is l."""
    p = paper.replace(layout=layout)
    pos = rotor_positions(p)
    np.testing.assert_allclose(np.hypot(pos[:, 0], pos[:, 1]), p.l, rtol=1e-15)
    T = np.array([0.3, 1.1, 2.0, 0.7])
    r3 = np.c_[pos, np.zeros(4)]
    F = np.c_[np.zeros((4, 2)), T]
    torque = np.cross(r3, F).sum(axis=0)
    W = mixing_matrix(p) @ T
    np.testing.assert_allclose(W[:3], [T.sum(), torque[0], torque[1]], rtol=1e-14, atol=1e-15)
    assert W[3] == pytest.approx(p.rho * (T[0] - T[1] + T[2] - T[3]), rel=1e-14)


@pytest.mark.parametrize("layout", ["plus", "x"])
def test_rotor_thrusts_invert_the_mixing(layout: str, rng: np.random.Generator, make_params) -> None:
    p = make_params(rng, layout=layout, aero_scale=0.05)
    s, v = _random_sv(rng, 40)
    T = rotor_thrusts(p, s, v)
    assert T.shape == (40, 4)
    tau1, tau2, tau3 = torque_commands(p, s, v)
    W = np.stack([p.m * collective_thrust(p, s), tau1, tau2, tau3], axis=-1)
    np.testing.assert_allclose(T @ mixing_matrix(p).T, W, rtol=1e-10, atol=1e-10)
    # One sample at a time gives the same.
    np.testing.assert_allclose(rotor_thrusts(p, s[3], v[3]), T[3], rtol=1e-13, atol=1e-13)


def test_hover_thrust_is_shared_equally(paper: QuadrotorParameters) -> None:
    for layout in ("plus", "x"):
        p = paper.replace(layout=layout)
        np.testing.assert_allclose(rotor_thrusts(p, np.zeros(8), np.zeros(2)), p.m * p.g / 4, rtol=1e-14)


@pytest.mark.parametrize("layout", ["plus", "x"])
def test_thrust_polynomials_match_rotor_thrusts(layout: str, rng: np.random.Generator, make_params) -> None:
    for p in (QuadrotorParameters(layout=layout), make_params(rng, layout=layout, aero_scale=0.1)):
        coef, expo = rotor_thrust_polynomials(p)
        assert coef.shape[0] == 4 and coef.shape[1] == expo.shape[0] and expo.shape[1] == 8
        assert not expo[0].any()  # constant term first
        assert set(expo.sum(axis=1)) <= {0, 1, 2}
        s, v = _random_sv(rng, 60)
        s[:, :2] = 0.0
        z = design_state(s, v)
        np.testing.assert_allclose(evaluate_polynomial(coef, expo, z), rotor_thrusts(p, s, v), rtol=1e-10, atol=1e-10)
        # Thrusts do not depend on position.
        s_moved, _ = plant_state(z, rng.normal(size=(60, 2)) * 10)
        np.testing.assert_allclose(rotor_thrusts(p, s_moved, v), rotor_thrusts(p, s, v), rtol=0, atol=1e-12)


def test_quadratic_terms_of_the_paper_model(paper: QuadrotorParameters) -> None:
    """With A = 0 only theta v_x and phi v_y are quadratic, from m c (Eq. 10)."""
    coef, expo = rotor_thrust_polynomials(paper)
    quad = expo.sum(axis=1) == 2
    for k in np.flatnonzero(quad):
        pair = set(np.flatnonzero(expo[k]))
        assert pair in ({0, 1}, {4, 5})
        d = paper.d_x if pair == {0, 1} else -paper.d_y
        np.testing.assert_allclose(coef[:, k], -paper.m * d / 4, rtol=1e-14)


def test_angle_rows(paper: QuadrotorParameters, rng: np.random.Generator) -> None:
    H, h = angle_constraint_rows(paper)
    z = rng.uniform(-1, 1, size=(500, 8))
    inside = np.all(z @ H.T <= h, axis=1)
    expected = (np.abs(z[:, 1]) <= paper.theta_max) & (np.abs(z[:, 5]) <= paper.phi_max)
    np.testing.assert_array_equal(inside, expected)
    assert 0 < inside.sum() < 500


@pytest.mark.parametrize("layout", ["plus", "x"])
def test_torque_rows_and_bounds(layout: str, rng: np.random.Generator, make_params) -> None:
    p = make_params(rng, layout=layout, aero_scale=0.05)
    A = p.A.copy()
    A[0, 2] = A[1, 2] = 0.0
    p = p.replace(A_aero=A)
    H, h = torque_constraint_rows(p)
    assert H.shape == (4, 8)
    s, v = _random_sv(rng, 30)
    tau1, tau2, _ = torque_commands(p, s, v)
    np.testing.assert_allclose(design_state(s, v) @ H.T, np.stack([tau1, -tau1, tau2, -tau2], -1), rtol=1e-10, atol=1e-10)
    # The bounds are implied by T in [0, T_max]^4 and attained at a vertex of the box.
    b = torque_bounds(p)
    M = mixing_matrix(p)
    vertices = np.array(np.meshgrid(*[[0.0, p.T_max]] * 4)).reshape(4, -1).T
    tau = vertices @ M[1:3].T
    np.testing.assert_allclose(np.max(np.abs(tau), axis=0), b, rtol=1e-12)
    np.testing.assert_allclose(h, [b[0], b[0], b[1], b[1]], rtol=0)
    # '+': l T_max; 'x': sqrt(2) l T_max.
    factor = 1.0 if layout == "plus" else math.sqrt(2.0)
    np.testing.assert_allclose(b, factor * p.l * p.T_max, rtol=1e-12)


def test_torque_rows_dropped_when_quadratic(paper: QuadrotorParameters) -> None:
    A = np.zeros((3, 3))
    A[0, 2] = 0.01
    H, _ = torque_constraint_rows(paper.replace(A_aero=A))
    assert H.shape == (2, 8)  # only the tau2 rows remain
    A[1, 2] = 0.01
    assert torque_constraint_rows(paper.replace(A_aero=A))[0].shape == (0, 8)


def test_envelope_violation(paper: QuadrotorParameters) -> None:
    Tm, th, ph = paper.T_max, paper.theta_max, paper.phi_max
    T = np.array([[1.0, 1.0, 1.0, 1.0], [-0.2, 1.0, 1.0, 1.0], [1.0, Tm + 0.3, 1.0, 1.0], [1.0] * 4, [1.0] * 4])
    theta = np.array([0.0, 0.0, 0.0, -(th + 0.05), 0.0])
    phi = np.array([0.0, 0.0, 0.0, 0.0, ph + 0.01])
    np.testing.assert_allclose(envelope_violation(paper, T, theta, phi), [0.0, 0.2, 0.3, 0.05, 0.01], rtol=1e-12, atol=1e-15)
    assert envelope_violation(paper, T[0], 0.0, 0.0).shape == ()
