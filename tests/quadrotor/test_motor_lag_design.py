"""Motor lag inside the tilt design: the lagged design model, the lag states' kinematics, the
law's leads (exact), and the bounds of what is left (refgov.quadrotor.motor_lag)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.core.reproducible import expm
from refgov.flight.plants.nonlinear import NonlinearPlant
from refgov.quadrotor.closed_loop import design_system, lagged_closed_loop_matrices
from refgov.quadrotor.control import wrench_polynomial
from refgov.quadrotor.disturbance import DisturbanceSpec
from refgov.quadrotor.mismatch import MismatchRegion
from refgov.quadrotor.motor_lag import lag_errors
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust import compute_robust_design
from refgov.quadrotor.robust_tilt import design_lag, tilt_gains
from refgov.quadrotor.thrust import torque_bounds
from refgov.quadrotor.tilt_loop import held_torque_jerk, tilt_acceleration, tilt_design_state
from refgov.quadrotor.tilt_mismatch import body_accel_bound, torque_accel_bound

TAU = 0.005
#: A vehicle with J_xx != J_yy != J_zz, so that the gyroscopic terms are not zero.
ANISOTROPIC = dict(J_xx=0.0021, J_zz=0.0045)


def _law(p: QuadrotorParameters, X: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``(u_lon, u_lat)``: the torque laws (Eqs. 19, 29 over the inertia) at the tilt state."""
    z = tilt_design_state(X)
    zz = (z[2], z[3], z[4], v[0], z[5], z[6], z[7], v[1])
    W = wrench_polynomial(p).coefficients @ np.array((1.0, *zz, zz[1] * zz[0], zz[5] * zz[4]))
    return np.array([W[2] / p.J_yy, W[1] / p.J_xx])


def _random_state(rng: np.random.Generator) -> np.ndarray:
    X = np.zeros(12)
    X[3:6] = rng.normal(size=3)
    X[6:9] = rng.uniform(-0.4, 0.4, 3)
    X[9:12] = rng.normal(size=3)
    return X


def test_lagged_design_model_is_the_exact_zoh_of_its_generator_and_tends_to_the_paper_model() -> None:
    p = QuadrotorParameters()
    A_lon, B_lon, A_lat, B_lat = lagged_closed_loop_matrices(p, TAU)
    A_z = design_system(p, TAU)
    assert A_z.shape == (10, 10)
    block = np.zeros((5, 5))
    block[:4, :4], block[:4, 4:] = A_lon, B_lon
    E = expm(block * p.Ts)
    idx = [0, 1, 2, 8]
    np.testing.assert_allclose(A_z[np.ix_(idx, idx)], E[:4, :4], rtol=0, atol=1e-12)
    np.testing.assert_allclose(A_z[idx, 3], E[:4, 4], rtol=0, atol=1e-12)
    # On the slow manifold (a = u) a fast lag is the paper's loop: tau 1e-5 s moves the 8
    # paper coordinates after one sample by O(tau).
    fast = design_system(p, 1e-5)
    z = np.array([0.5, 0.1, -0.2, 0.7, -0.3, 0.05, 0.1, 0.2])
    u_lon = A_lon[3, :3] * TAU @ z[:3] + B_lon[3, 0] * TAU * z[3]  # the law, from the generator
    u_lat = A_lat[3, :3] * TAU @ z[4:7] + B_lat[3, 0] * TAU * z[7]
    z10 = np.concatenate([z, [u_lon, u_lat]])
    np.testing.assert_allclose((fast @ z10)[:8], design_system(p) @ z, rtol=0, atol=1e-3)
    assert np.max(np.abs((A_z @ z10)[:8] - design_system(p) @ z)) > 1e-3  # 5 ms is not nothing
    with pytest.raises(Exception, match="positive"):
        lagged_closed_loop_matrices(p, 0.0)


def test_tilt_acceleration_of_the_commanded_torques_is_the_law() -> None:
    p = QuadrotorParameters(**ANISOTROPIC)
    from refgov.quadrotor.tilt_loop import TiltLaw

    law = TiltLaw(p)
    rng = np.random.default_rng(0)
    for _ in range(50):
        X, v = _random_state(rng), rng.normal(size=2)
        w = law.wrench(X, v, 0.3)
        np.testing.assert_allclose(tilt_acceleration(p, X, w[1:3]), _law(p, X, v), rtol=1e-9, atol=1e-9)


def test_held_torque_jerk_is_the_derivative_of_the_lag_states_with_the_torques_held() -> None:
    p = QuadrotorParameters(**ANISOTROPIC)
    rng = np.random.default_rng(3)

    def rotation_rhs(X: np.ndarray, torques: np.ndarray, r_dot: float) -> np.ndarray:
        phi, th, _, pr, q, r = X[6:12]
        d = np.zeros(12)
        d[6] = pr + (q * math.sin(phi) + r * math.cos(phi)) * math.tan(th)
        d[7] = q * math.cos(phi) - r * math.sin(phi)
        d[8] = (q * math.sin(phi) + r * math.cos(phi)) / math.cos(th)
        d[9] = (torques[0] - q * r * (p.J_zz - p.J_yy)) / p.J_xx
        d[10] = (torques[1] - r * pr * (p.J_xx - p.J_zz)) / p.J_yy
        d[11] = r_dot
        return d

    for _ in range(50):
        X, torques, r_dot = _random_state(rng), rng.normal(size=2) * 0.3, float(rng.normal())
        d, h = rotation_rhs(X, torques, r_dot), 1e-6
        fd = (tilt_acceleration(p, X + h * d, torques) - tilt_acceleration(p, X - h * d, torques)) / (2 * h)
        np.testing.assert_allclose(held_torque_jerk(p, X, torques, r_dot), fd, rtol=1e-6, atol=1e-5)


@pytest.mark.parametrize("inertia", [{}, ANISOTROPIC])
def test_the_lagged_tilt_law_makes_the_lag_states_an_exact_first_order_lag_of_the_law(inertia) -> None:
    """On the plant's own flow (rigid body plus rotor lags): ``a' = (u - a) / tau_m`` for the lag
    states, and the applied yaw torque's error to the yaw law decays, ``e' = -e / tau_m``."""
    p = QuadrotorParameters(tau_m=TAU, **inertia)
    plant = NonlinearPlant(p, inner_loop="tilt")
    law = plant.inner._tilt
    rng = np.random.default_rng(2)
    for _ in range(100):
        X, T, v = _random_state(rng), p.hover_thrust + rng.normal(size=4) * 0.3, rng.normal(size=2)

        def flow(Y: np.ndarray) -> np.ndarray:
            T_c = plant._Minv @ plant.commanded_wrench(Y[:12], v, Y[12:])
            return np.concatenate([plant.rhs(Y[:12], Y[12:]), (T_c - Y[12:]) / TAU])

        def lag_states(Y: np.ndarray) -> np.ndarray:
            return tilt_acceleration(p, Y[:12], (plant._M @ Y[12:])[1:3])

        def yaw_error(Y: np.ndarray) -> float:
            X_ = Y[:12]
            desired = (p.J_zz * (-law.k_psi * X_[8] - law.k_r * X_[11]) + X_[9] * X_[10] * (p.J_yy - p.J_xx))
            return float((plant._M @ Y[12:])[3] - desired)

        Y = np.concatenate([X, T])
        d, h = flow(Y), 1e-6
        a_dot = (lag_states(Y + h * d) - lag_states(Y - h * d)) / (2 * h)
        expected = (_law(p, X, v) - lag_states(Y)) / TAU
        np.testing.assert_allclose(a_dot, expected, rtol=1e-7, atol=1e-5 * (1 + np.max(np.abs(expected))))
        e_dot = (yaw_error(Y + h * d) - yaw_error(Y - h * d)) / (2 * h)
        assert e_dot == pytest.approx(-yaw_error(Y) / TAU, rel=1e-6, abs=1e-7)


def test_the_plant_reports_the_lag_states_after_the_tilt_coordinates() -> None:
    p = QuadrotorParameters(tau_m=TAU)
    plant = NonlinearPlant(p, inner_loop="tilt")
    plant.reset(np.zeros(8))
    plant.advance(np.array([1.0, -0.5]), p.Ts)
    z = plant.design_state()
    assert z.shape == (10,)
    np.testing.assert_allclose(z[:8], tilt_design_state(plant.native_state), rtol=0, atol=0)
    np.testing.assert_allclose(z[8:], tilt_acceleration(p, plant.native_state, (plant._M @ plant._T)[1:3]),
                               rtol=0, atol=0)
    assert np.max(np.abs(z[8:])) > 1.0  # a step in the reference did move them
    assert NonlinearPlant(QuadrotorParameters(), inner_loop="tilt").design_state().shape == (8,)


def _region(p: QuadrotorParameters) -> MismatchRegion:
    return MismatchRegion(theta=p.theta_max, phi=p.phi_max, rate=math.radians(75), coning=0.5, vx=3.0,
                          vy=3.0, wind=(2.0, 2.0), psi=0.3, r=0.4, vz=0.2, az=0.5)


@pytest.mark.parametrize("inertia", [{}, ANISOTROPIC])
def test_torque_and_body_acceleration_bounds_hold_on_sampled_states(inertia) -> None:
    p = QuadrotorParameters(**inertia)
    region = _region(p)
    torques = torque_bounds(p)
    bound = np.array(torque_accel_bound(p, region, torques))
    accel = 100.0
    body = body_accel_bound(p, region, accel)
    rng = np.random.default_rng(1)
    worst, worst_body = np.zeros(2), 0.0
    from refgov.quadrotor.tilt_loop import tilt_coordinates

    for _ in range(4000):
        X = np.zeros(12)
        X[6], X[7], X[8] = (rng.uniform(-b, b) for b in (region.phi, region.theta, region.psi))
        X[9:11] = rng.uniform(-region.rate, region.rate, 2)
        X[11] = rng.uniform(-region.r, region.r)
        tq = rng.choice([-1.0, 1.0], 2) * np.array(torques)
        worst = np.maximum(worst, np.abs(tilt_acceleration(p, X, tq)))
        # (q', p') = G^-1 (n_z t'' + f) for a t'' at the corners of the box: its norm.
        target = rng.choice([-1.0, 1.0], 2) * accel
        t, t_dot, n, n_dot, R = tilt_coordinates(X)
        P = np.array([[1.0, 0.0, -t[0]], [0.0, 1.0, -t[1]]])
        G = P @ np.column_stack([R[:, 0], -R[:, 1]])
        pr, q, r = X[9:12]
        f = 2.0 * n_dot[2] * t_dot - P @ (R @ np.array([r * pr, r * q, -(pr * pr + q * q)]))
        worst_body = max(worst_body, float(np.linalg.norm(np.linalg.solve(G, n[2] * target + f))))
    assert np.all(worst <= bound)
    assert np.all(worst >= 0.6 * bound)  # the enclosure is not loose
    assert worst_body <= body
    assert worst_body >= 0.6 * body


def test_collective_lag_error_bounds_a_flight_of_the_lagged_rigid_body() -> None:
    """Fly the lagged rigid body (tilt loop, no governor) through a reference step in a gusty
    wind; the applied collective's error to the command stays within the bound computed from
    the flight's own extremes (every quantity of the bound is a sup the flight shows)."""
    from refgov.flight.wind import make_wind

    p = QuadrotorParameters(tau_m=0.02)
    wind = make_wind("steps:1.5", seed=4, duration=3.0, sample_time=p.Ts)
    plant = NonlinearPlant(p, inner_loop="tilt", wind=wind)
    plant.reset(np.zeros(8))
    errors, states, cmd_rates = [], [], []
    for k in range(300):
        v = np.array([1.5, -1.0]) if k < 150 else np.zeros(2)
        plant.advance(v, p.Ts)
        X, T = plant.native_state, plant._T
        c_applied = (plant._M @ T)[0] / p.m
        c_cmd = plant.commanded_wrench(X, v, T)[0] / p.m
        errors.append(abs(c_applied - c_cmd))
        states.append(np.concatenate([X, plant.rhs(X, T, plant._wind_at(plant._t))]))
        cmd_rates.append(c_cmd)
    S = np.array(states)
    theta, phi = float(np.max(np.abs(S[:, 7]))), float(np.max(np.abs(S[:, 6])))
    rate = float(np.max(np.abs(S[:, 9:11])))
    region = MismatchRegion(theta=theta, phi=phi, rate=rate, coning=rate * math.sin(phi),
                            vx=float(np.max(np.abs(S[:, 3]))), vy=float(np.max(np.abs(S[:, 4]))),
                            wind=(1.5, 1.5), psi=float(np.max(np.abs(S[:, 8]))), r=float(np.max(np.abs(S[:, 11]))),
                            vz=float(np.max(np.abs(S[:, 5]))),
                            az=float(np.max(np.abs(9.0 * (0.0 - S[:, 2]) - 6.0 * S[:, 5]))))
    rates = (float(np.max(np.abs(S[:, 15]))), float(np.max(np.abs(S[:, 16]))))
    bound = lag_errors(p, region, tilt_gains(), 0.02, rates,
                       float(np.max(np.abs(S[:, 23]))), float(np.max(np.hypot(S[:, 21], S[:, 22]))))
    assert max(errors) <= bound.collective
    assert max(errors) >= 0.05 * bound.collective  # measured 0.23 of it
    assert bound.yaw_lead > 0.0


def test_a_lag_design_is_the_tilt_loops_and_refuses_a_sampled_loop() -> None:
    lagged = QuadrotorParameters(tau_m=TAU)
    tilt = DisturbanceSpec(wind_max=(1.0, 1.0), model_mismatch="nonlinear", inner_loop="tilt",
                           rate_max_deg_s=75.0, speed_max_mps=3.0)
    assert design_lag(lagged, tilt) == TAU
    assert design_lag(QuadrotorParameters(), tilt) is None
    assert design_lag(lagged, DisturbanceSpec(wind_max=(1.0, 1.0))) is None
    sampled = dataclasses.replace(tilt, inner_rate_hz=1000.0)
    with pytest.raises(ConfigError, match="motor lag"):
        compute_robust_design(lagged, sampled)


@pytest.mark.parametrize("lag", [None, TAU])
def test_the_tubes_symmetric_shortcut_is_the_full_set_of_lps(lag, monkeypatch) -> None:  # noqa: ANN001
    """The tilt region's rows are mirrored bit for bit, so tube_extremes solves half its LPs;
    the answers are those of solving every one (to the LP tolerance)."""
    from refgov.core.sets import Polyhedron, Zonotope, robust_maximal_admissible_set
    from refgov.quadrotor import robust
    from refgov.quadrotor.robust_tilt import _lag_rows, _padded, tilt_region_rows

    p = QuadrotorParameters(tau_m=lag)
    A = design_system(p, lag)
    n = A.shape[0]
    H1, h1 = tilt_region_rows(p, math.radians(75), 0.17, 3.0)
    H1 = _padded(H1, n)
    if lag is not None:
        H1, h1 = np.vstack([H1, _lag_rows(p)[0]]), np.concatenate([h1, _lag_rows(p)[1]])
    region = robust_maximal_admissible_set(A, H1, h1, np.eye(n), Zonotope(np.zeros(n), np.zeros((n, 0)))).polyhedron
    assert region.central_partners() is not None
    fast = robust.tube_extremes(p, region, points=3, lag=lag)
    monkeypatch.setattr(Polyhedron, "central_partners", lambda self: None)
    full = robust.tube_extremes(p, region, points=3, lag=lag)
    for a, b in ((fast.value, full.value), (fast.rate, full.rate), (fast.curvature, full.curvature)):
        np.testing.assert_allclose(a, b, rtol=1e-7, atol=1e-9)


def test_a_lagged_design_state_round_trips_through_the_cache(tmp_path) -> None:  # noqa: ANN001
    """A design of 10 coordinates (the lag states) is read back from the cache (it was once
    refused as 'inconsistent shapes' and recomputed on every run); the paper's vehicle keeps 8."""
    from refgov.core.monomials import monomial_basis
    from refgov.io.results import save_npz
    from refgov.quadrotor.design import EnvelopeDesign, _admissible, _cache_arrays, _load_cached
    from refgov.quadrotor.loop import paper_loop

    p = QuadrotorParameters(tau_m=TAU)
    A = design_system(p, TAU)
    H = np.vstack([np.eye(10), -np.eye(10)])
    Z1 = _admissible("Z1", paper_loop(p), H, np.ones(20), A, np.eye(10, dtype=int), 3, 20, 0.1)
    basis = monomial_basis(10, 1)
    from refgov.core.lifting import lifted_dynamics

    Z = _admissible("Z", paper_loop(p), np.vstack([np.eye(basis.size), -np.eye(basis.size)]),
                    np.ones(2 * basis.size), lifted_dynamics(A, basis), basis.exponents, 3, 20, 0.1)
    design = EnvelopeDesign(p, "full", Z1, Z, -np.ones(basis.size), np.ones(basis.size))
    path = tmp_path / "envelope-k.npz"
    save_npz(path, _cache_arrays(design, "k"))
    back = _load_cached(path, "k", p, "full")
    assert back.from_cache and back.Z1.dynamics.shape == (10, 10)
    np.testing.assert_array_equal(back.Z1.H, Z1.H)
    from refgov.base.errors import CacheError

    with pytest.raises(CacheError, match="10 coordinates"):
        _load_cached(path, "k", QuadrotorParameters(), "full")  # no tau_m: not this vehicle's state


def test_a_lag_design_that_does_not_exist_says_what_the_lag_costs() -> None:
    from refgov.base.errors import DisturbanceTooLargeError
    from refgov.quadrotor import robust

    spec = DisturbanceSpec(wind_max=(2.0, 2.0), model_mismatch="nonlinear", inner_loop="tilt",
                           rate_max_deg_s=75.0, speed_max_mps=3.0)
    with pytest.raises(DisturbanceTooLargeError, match=r"scaled.*motor lag \(tau_m = 0.005 s\)") as info:
        with robust._in_terms_of(spec, TAU):
            raise DisturbanceTooLargeError("W scaled by less than 0.99 would fit", 0.99)
    assert info.value.largest_scale == pytest.approx(0.99, rel=0, abs=0)
    assert "\n" not in str(info.value)


def test_rotorpy_leads_its_motors_and_reports_the_lag_states_from_its_rotor_speeds() -> None:
    pytest.importorskip("rotorpy")
    from refgov.flight.plants.rotorpy_plant import RotorPyPlant, _native12

    p = QuadrotorParameters(tau_m=TAU)
    plant = RotorPyPlant(p, inner_loop="tilt")
    plant.reset(np.zeros(8))
    plant.controller.v = np.array([1.0, 0.0])
    plant.advance(np.array([1.0, 0.0]), p.Ts)
    z = plant.design_state()
    assert z.shape == (10,)
    X = _native12(plant.state)
    W = plant.vehicle.f_to_TM @ (plant.k_eta * plant.state["rotor_speeds"] ** 2)
    np.testing.assert_allclose(z[8:], tilt_acceleration(p, X, W[1:3]), rtol=0, atol=0)
    assert abs(z[8]) > 1.0
    # The commanded wrench differs from the lead-free law's by the leads (here: a moving state).
    led = plant.inner.wrench(X, np.array([1.0, 0.0]), W)
    plain = plant.inner.wrench(X, np.array([1.0, 0.0]))
    assert np.max(np.abs(led[1:] - plain[1:])) > 1e-6
    ideal = RotorPyPlant(QuadrotorParameters(), inner_loop="tilt")
    ideal.reset(np.zeros(8))
    assert ideal.design_state().shape == (8,)  # no tau_m on the vehicle: no lag states, no leads
