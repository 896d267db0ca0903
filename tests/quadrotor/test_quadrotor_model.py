"""Closed loops (20), (31), the simplified model (2)-(9) with the decoupling (11), design model."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from refgov.quadrotor.control import torque_commands
from refgov.quadrotor.closed_loop import (
    augmented_generator,
    closed_loop_matrices,
    design_system,
    plant_closed_loop,
)
from refgov.quadrotor.model import design_state, plant_state, simplified_model_rhs
from refgov.quadrotor.parameters import QuadrotorParameters


def _check_loop(p: QuadrotorParameters) -> None:
    target = np.array([1.0, p.k3, p.k2, p.k1])
    A_lon, B_lon, A_lat, B_lat = closed_loop_matrices(p)
    for A, B in ((A_lon, B_lon), (A_lat, B_lat)):
        # Characteristic polynomial s^3 + k3 s^2 + k2 s + k1 (Eq. 18).
        np.testing.assert_allclose(np.poly(A), target, rtol=1e-9, atol=1e-9 * p.k1)
        # Unit DC gain from the reference to the velocity: -[1 0 0] A^-1 B = 1.
        dc = -np.linalg.solve(A, B)[0, 0]
        assert dc == pytest.approx(1.0, rel=1e-10)


def test_closed_loop_paper_parameters(paper: QuadrotorParameters) -> None:
    _check_loop(paper)


def test_closed_loop_random_parameters(rng: np.random.Generator, make_params) -> None:
    for _ in range(25):
        _check_loop(make_params(rng, aero_scale=0.05))


def test_longitudinal_rate_row_matches_the_derivation(rng: np.random.Generator, make_params) -> None:
    # Row of q' derived by hand from (15)-(17): lateral is the same with g -> -g.
    for _ in range(5):
        p = make_params(rng)
        A_lon, B_lon, A_lat, B_lat = closed_loop_matrices(p)
        for A, B, d, g in ((A_lon, B_lon, p.d_x, p.g), (A_lat, B_lat, p.d_y, -p.g)):
            k1, k2, k3 = p.k1, p.k2, p.k3
            row = [(d**3 - k3 * d**2 + k2 * d - k1) / g, -(d**2) + k3 * d - k2, d - k3]
            np.testing.assert_allclose(A[2], row, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(A[:2], [[-d, g, 0.0], [0.0, 0.0, 1.0]], rtol=0, atol=0)
            assert B[2, 0] == pytest.approx(k1 / g, rel=1e-14) and B[0, 0] == B[1, 0] == 0.0


def test_decoupling_reproduces_the_closed_loop(rng: np.random.Generator, make_params) -> None:
    """The open-loop model (2)-(9) driven by the controller torques equals F s + G v."""
    for _ in range(10):
        p = make_params(rng, aero_scale=0.1)
        F, G = plant_closed_loop(p)
        s = rng.normal(size=(50, 8)) * [1, 1, 2, 0.3, 2, 2, 0.3, 2]
        v = rng.normal(size=(50, 2)) * 2
        tau = np.stack(torque_commands(p, s, v), axis=-1)
        lhs = simplified_model_rhs(p, s, tau)
        np.testing.assert_allclose(lhs, s @ F.T + v @ G.T, rtol=1e-9, atol=1e-9)
        # tau3 does not enter the planar model.
        np.testing.assert_array_equal(simplified_model_rhs(p, s, tau[:, :2]), lhs)


def test_open_loop_model_contains_the_quadratic_aero_terms(rng: np.random.Generator, make_params) -> None:
    """With torques that ignore the decoupling, a13 and a23 show up as theta v_x - phi v_y."""
    p = make_params(rng, aero_scale=0.1)
    s = rng.normal(size=8)
    s2 = s.copy()
    s2[3] *= 2.0  # doubles theta v_x
    tau = np.zeros(2)
    d = simplified_model_rhs(p, s2, tau) - simplified_model_rhs(p, s, tau)
    A = p.A
    assert d[7] == pytest.approx(-A[0, 2] * s[3] * s[2] / p.J_xx, rel=1e-10)
    assert d[4] == pytest.approx(-A[1, 2] * s[3] * s[2] / p.J_yy, rel=1e-10)


@pytest.mark.parametrize("decay", ["discrete", "continuous"])
def test_design_system_is_the_exact_zoh_of_each_loop(decay: str) -> None:
    p = QuadrotorParameters(reference_decay=decay, beta=0.98 if decay == "discrete" else 3.0)
    Az = design_system(p)
    A_lon, B_lon, A_lat, B_lat = closed_loop_matrices(p)
    rng = np.random.default_rng(1)
    for _ in range(3):
        z = rng.normal(size=8)
        rhs_lon = lambda t, x: A_lon @ x + B_lon[:, 0] * z[3]  # noqa: E731
        rhs_lat = lambda t, x: A_lat @ x + B_lat[:, 0] * z[7]  # noqa: E731
        kw = dict(method="DOP853", rtol=1e-12, atol=1e-13)
        x_lon = solve_ivp(rhs_lon, (0, p.Ts), z[:3], **kw).y[:, -1]
        x_lat = solve_ivp(rhs_lat, (0, p.Ts), z[4:7], **kw).y[:, -1]
        expect = np.r_[x_lon, p.decay_factor * z[3], x_lat, p.decay_factor * z[7]]
        np.testing.assert_allclose(Az @ z, expect, rtol=1e-9, atol=1e-10)
    # No coupling between the two axes.
    lon, lat = [0, 1, 2, 3], [4, 5, 6, 7]
    assert not Az[np.ix_(lon, lat)].any() and not Az[np.ix_(lat, lon)].any()
    assert np.max(np.abs(np.linalg.eigvals(Az))) < 1.0


def test_augmented_generator_holds_v_and_integrates_position(paper: QuadrotorParameters) -> None:
    M = augmented_generator(paper)
    assert M.shape == (10, 10) and not M[8:].any()
    F, _ = plant_closed_loop(paper)
    assert F[0, 2] == 1.0 and F[1, 5] == 1.0 and not F[:, :2].any()


def test_design_state_round_trip(rng: np.random.Generator) -> None:
    s = rng.normal(size=(4, 8))
    v = rng.normal(size=(4, 2))
    z = design_state(s, v)
    np.testing.assert_array_equal(z[:, [0, 1, 2, 4, 5, 6]], s[:, 2:])
    np.testing.assert_array_equal(z[:, [3, 7]], v)
    s2, v2 = plant_state(z, s[:, :2])
    np.testing.assert_array_equal(s2, s)
    np.testing.assert_array_equal(v2, v)
