"""The full nonlinear plant: agreement with the design model where its assumptions hold, and
governed paper-b/paper-c flights checked against thrusts and angles recomputed from its states."""

from __future__ import annotations

import numpy as np
import pytest
from plants_helpers import PARAMS, expected_thrusts

from refgov.base.constants import VIOLATION_TOL
from refgov.flight.plants import make_plant
from refgov.flight.plants.nonlinear import euler_rotation
from refgov.quadrotor.thrust import envelope_violation
from refgov.flight.simulation import simulate
from refgov.quadrotor.trajectories import Circle


def test_rotation_matrix_is_eq_1_at_small_angles() -> None:
    phi, theta = 1e-4, -2e-4
    R1 = np.array([[1.0, 0.0, theta], [0.0, 1.0, -phi], [-theta, phi, 1.0]])  # Eq. (1)
    np.testing.assert_allclose(euler_rotation(phi, theta, 0.0), R1, rtol=0, atol=1e-7)
    R = euler_rotation(0.3, -0.4, 0.2)
    np.testing.assert_allclose(R @ R.T, np.eye(3), rtol=0, atol=1e-15)


@pytest.mark.parametrize("inner_rate_hz, pos_mm, angle_deg", [(None, 0.5, 0.01), (1000, 0.5, 0.03)])
def test_agrees_with_the_design_plant_on_a_slow_large_circle(inner_rate_hz, pos_mm, angle_deg) -> None:  # noqa: ANN001
    """R = 5 m at 0.2 rad/s (1 m/s; tilt below 3.5 deg), started on the reference speed 5 cm off.

    Measured: 0.16 mm (continuous inner loop) and 0.19 mm (sampled at 1 kHz) of position
    difference over 10 s, 0.004 / 0.008 deg of pitch/roll difference, 2.7 mN of rotor thrust;
    altitude held to 1 um. The bounds leave about 2.5x (position) and 2.5-4x (angles) headroom.
    """
    tr = Circle(5.0, 0.2)
    f = tr.flat(0.0)
    s0 = np.zeros(8)
    s0[:2] = np.asarray(f.pos) + 0.05
    s0[[2, 5]] = np.asarray(f.d1)
    lin = simulate(PARAMS, tr, s0, 10.0)
    nl = simulate(PARAMS, tr, s0, 10.0, plant=make_plant("nonlinear", PARAMS, inner_rate_hz=inner_rate_hz))
    assert np.degrees(np.abs(lin.s[:, [3, 6]]).max()) < 3.5  # small angles indeed
    pos_err = np.hypot(*(nl.s[:, :2] - lin.s[:, :2]).T)
    assert pos_err.max() < pos_mm * 1e-3
    assert np.degrees(np.abs(nl.s[:, [3, 6]] - lin.s[:, [3, 6]]).max()) < angle_deg
    np.testing.assert_allclose(nl.thrusts, lin.thrusts, rtol=0, atol=5e-3)  # N
    assert np.abs(nl.native_states[:, 2]).max() < 1e-5  # altitude, m
    assert nl.summary_metrics()["violations"] == 0


@pytest.mark.parametrize("scenario", ["paper-b", "paper-c"])
def test_governed_flight_outputs_match_recomputed_thrusts_and_angles(short_flights, scenario) -> None:  # noqa: ANN001
    r = short_flights[("nonlinear", scenario)]
    X = r.native_states
    assert r.plant == "nonlinear" and X.shape == (r.samples, 12)
    # The measured state is the rigid body's: Euler pitch/roll, body rates, world velocities.
    np.testing.assert_array_equal(r.s, X[:, [0, 1, 3, 7, 10, 4, 6, 9]])
    T = expected_thrusts(PARAMS, X, r.v)
    np.testing.assert_allclose(r.thrusts, T, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(r.applied_thrusts, np.clip(T, 0.0, PARAMS.T_max), rtol=1e-10, atol=1e-10)
    viol = envelope_violation(PARAMS, T, X[:, 7], X[:, 6])
    m = r.summary_metrics()
    assert m["plant"] == "nonlinear"
    assert m["min_rotor_thrust_N"] == pytest.approx(T.min(), abs=1e-10)
    assert m["max_rotor_thrust_N"] == pytest.approx(T.max(), abs=1e-10)
    assert m["max_abs_pitch_deg"] == pytest.approx(np.degrees(np.abs(X[:, 7]).max()), abs=1e-12)
    assert m["max_abs_roll_deg"] == pytest.approx(np.degrees(np.abs(X[:, 6]).max()), abs=1e-12)
    assert m["violations"] == int(np.count_nonzero(viol > VIOLATION_TOL))
    thrust_miss = max(0.0, -T.min(), T.max() - PARAMS.T_max)  # N
    angle_miss = max(0.0, np.abs(X[:, 7]).max() - PARAMS.theta_max, np.abs(X[:, 6]).max() - PARAMS.phi_max)
    assert m["max_thrust_violation_N"] == pytest.approx(thrust_miss, abs=1e-10)
    assert m["max_angle_violation_deg"] == pytest.approx(np.degrees(angle_miss), abs=1e-9)
    assert max(thrust_miss, angle_miss) == pytest.approx(viol.max(), abs=1e-10)  # the two kinds of it
    # Dense output: thrusts and angles between samples, recomputed from the dense native states.
    _, s_in = r.intersample(3)
    assert s_in.shape == (r.samples, 3, 8)
    assert m["max_intersample_violation"] is not None
    # Governed, the thrusts stay well inside [0, T_max] (the angle limit binds); the mismatch costs
    # at most about 1 deg of tilt (measured 0.0047 deg on paper-b, 0.95 deg on paper-c).
    assert T.min() > 0.3 and T.max() < 2.7
    assert m["max_thrust_violation_N"] == 0.0 and m["max_angle_violation_deg"] < 1.2


def test_paper_c_governed_nonlinear_misses_the_angle_limit_by_under_a_degree(short_flights) -> None:  # noqa: ANN001
    """The documented mismatch: on the rigid body the governed paper-c overshoots 25 deg of roll."""
    r = short_flights[("nonlinear", "paper-c")]
    excess = np.degrees(max(np.abs(r.s[:, 3]).max(), np.abs(r.s[:, 6]).max())) - 25.0
    assert 0.1 < excess < 1.2
    d = short_flights[("design", "paper-c")]
    assert d.summary_metrics()["violations"] == 0  # the design plant keeps it at every sample


@pytest.mark.parametrize("thrust_law", ["eq10", "tilt-compensated"])
def test_inner_loop_evaluates_the_controllers_polynomial(thrust_law: str) -> None:
    """The inner loop's torques are ``wrench_polynomial`` (the one source of Eqs. 10, 11, 19, 29) at
    the measured design state, plus the yaw loop; with ``eq10`` its thrust is the polynomial's too."""
    from refgov.core.lifting import evaluate_polynomial
    from refgov.flight.plants.nonlinear import InnerLoop
    from refgov.quadrotor.control import wrench_polynomial

    aero = PARAMS.replace(A_aero=((0.01, 0.004, 0.02), (0.005, 0.012, -0.015), (0.003, -0.002, 0.001)),
                          B_aero=((0.005, 0.001, 0.0), (0.0008, 0.004, 0.0), (0.0, 0.0, 0.0)))
    loop = InnerLoop(aero, thrust_law=thrust_law)
    poly = wrench_polynomial(aero)
    rng = np.random.default_rng(11)
    for _ in range(50):
        X = rng.normal(0.0, 0.3, 12)
        v = rng.normal(0.0, 1.0, 2)
        z = np.array([X[3], X[7], X[10], v[0], X[4], X[6], X[9], v[1]])
        expected = evaluate_polynomial(poly.coefficients, poly.exponents, z)
        W = loop.wrench(X, v)
        np.testing.assert_allclose(W[1:3], expected[1:3], rtol=1e-12, atol=1e-14)
        yaw = aero.J_zz * (-loop.k_psi * X[8] - loop.k_r * X[11])
        np.testing.assert_allclose(W[3], expected[3] + yaw, rtol=1e-12, atol=1e-14)
        if thrust_law == "eq10":
            a_z = loop.k_z * (loop.z_ref - X[2]) - loop.k_vz * X[5]
            np.testing.assert_allclose(W[0], expected[0] + aero.m * a_z, rtol=1e-12, atol=1e-12)
