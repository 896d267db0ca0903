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
from refgov.quadrotor.tilt_mismatch import body_accel_bound, held_jerk_rate, tilt_bounds, torque_accel_bound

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


def _rotation_rhs(p: QuadrotorParameters, X: np.ndarray, torques: np.ndarray, r_dot: float) -> np.ndarray:
    """The attitude part of the rigid body's flow (Euler kinematics, Euler's equation for p, q)."""
    phi, th, _, pr, q, r = X[6:12]
    d = np.zeros(12)
    d[6] = pr + (q * math.sin(phi) + r * math.cos(phi)) * math.tan(th)
    d[7] = q * math.cos(phi) - r * math.sin(phi)
    d[8] = (q * math.sin(phi) + r * math.cos(phi)) / math.cos(th)
    d[9] = (torques[0] - q * r * (p.J_zz - p.J_yy)) / p.J_xx
    d[10] = (torques[1] - r * pr * (p.J_xx - p.J_zz)) / p.J_yy
    d[11] = r_dot
    return d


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
    for _ in range(50):
        X, torques, r_dot = _random_state(rng), rng.normal(size=2) * 0.3, float(rng.normal())
        d, h = _rotation_rhs(p, X, torques, r_dot), 1e-6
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


def test_a_lag_design_is_the_tilt_loops() -> None:
    lagged = QuadrotorParameters(tau_m=TAU)
    tilt = DisturbanceSpec(wind_max=(1.0, 1.0), model_mismatch="nonlinear", inner_loop="tilt",
                           rate_max_deg_s=75.0, speed_max_mps=3.0)
    assert design_lag(lagged, tilt) == TAU
    assert design_lag(QuadrotorParameters(), tilt) is None
    assert design_lag(lagged, DisturbanceSpec(wind_max=(1.0, 1.0))) is None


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
    from refgov.io.cache import write_entry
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
    write_entry(path, "k", _cache_arrays(design))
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


@pytest.mark.parametrize("inertia", [{}, ANISOTROPIC])
def test_held_jerk_rate_bounds_how_fast_the_held_torque_jerk_moves_along_the_rigid_body(inertia) -> None:  # noqa: ANN001
    """States inside the region (corners often), torques and yaw acceleration moving: the rate of
    ``rho`` (central differences along the flow) never exceeds the derived bound where ``t''``,
    its rate and ``r''`` are within what the bound assumes, and reaches a part of it."""
    p = QuadrotorParameters(**inertia)
    fb = tilt_bounds(p, math.radians(75.0), (1.0, 1.0), (3.0, 3.0), tilt_gains())
    reg = fb.region
    accel, accel_rate, yaw_jerk = 100.0, 3000.0, 200.0
    bound = np.array(held_jerk_rate(p, reg, accel, accel_rate, fb.yaw_accel, yaw_jerk))
    rng = np.random.default_rng(23)
    worst, checked, eps = np.zeros(2), 0, 1e-6
    for k in range(3000):
        pick = (lambda b: math.copysign(b, rng.uniform(-1, 1)) * (1.0 if rng.random() < 0.7 else rng.random())) \
            if k % 2 == 0 else (lambda b: rng.uniform(-b, b))  # noqa: E731
        X = np.zeros(12)
        X[6:12] = [pick(reg.phi), pick(reg.theta), pick(reg.psi), pick(reg.rate), pick(reg.rate), pick(reg.r)]
        torques = rng.uniform(-1.0, 1.0, 2) * 0.2
        torque_rate = rng.uniform(-1.0, 1.0, 2) * 6.0
        r_dot, r_ddot = pick(fb.yaw_accel), pick(yaw_jerk)

        def along(s: float) -> tuple[np.ndarray, np.ndarray, float]:
            return (X + s * _rotation_rhs(p, X, torques, r_dot), torques + s * torque_rate, r_dot + s * r_ddot)

        if np.max(np.abs(tilt_acceleration(p, X, torques))) > accel:
            continue
        plus, minus = along(eps), along(-eps)
        a_rate = (tilt_acceleration(p, *plus[:2]) - tilt_acceleration(p, *minus[:2])) / (2 * eps)
        if np.max(np.abs(a_rate)) > accel_rate:
            continue
        fd = (held_torque_jerk(p, *plus) - held_torque_jerk(p, *minus)) / (2 * eps)
        worst = np.maximum(worst, np.abs(fd))
        checked += 1
    assert checked > 1000, checked
    assert np.all(worst <= bound), (worst, bound)
    assert np.min(worst / bound) > 0.1, (worst, bound)  # measured 0.19-0.23


@pytest.mark.parametrize("inertia", [{}, ANISOTROPIC])
def test_a_sampled_lagged_hold_obeys_the_lag_channels_equation_term_by_term(inertia) -> None:  # noqa: ANN001
    """One inner period of the lagged rigid body with the tilt law's command held (integrated
    to 1e-11): at the sample the command is the lead, ``Phi(x_j, tau_c) = u_j - tau_m rho_j``;
    within it ``a' = (u - a) / tau_m + [u_j - u + Phi(x, tau_c) - Phi(x_j, tau_c)] / tau_m +
    [rho - rho_j]`` (robust_tilt._sampled_lag_terms), whose brackets the design bounds by ``h (U +
    D_c) / tau_m + h sup |rho'|``."""
    from scipy.integrate import solve_ivp

    p = QuadrotorParameters(tau_m=TAU, **inertia)
    plant = NonlinearPlant(p, inner_loop="tilt", inner_rate_hz=1000.0)
    rng = np.random.default_rng(5)
    M = plant._M
    h = 1e-3
    for _ in range(6):
        X = _random_state(rng) * np.r_[np.zeros(3), np.ones(3), np.full(3, 0.8), np.full(3, 0.6)]
        T_a = p.hover_thrust + rng.uniform(-0.3, 0.3, 4)
        v = rng.uniform(-2.0, 2.0, 2)
        T_c = plant._Minv @ plant.commanded_wrench(X, v, T_a)
        tau_c = (M @ T_c)[1:3]
        r_dot0 = plant.rhs(X, T_a)[11]
        rho_j = held_torque_jerk(p, X, (M @ T_a)[1:3], r_dot0)
        u_j = _law(p, X, v)
        np.testing.assert_allclose(tilt_acceleration(p, X, tau_c), u_j - TAU * rho_j, rtol=1e-9, atol=1e-9)

        def flow(t: float, Y: np.ndarray) -> np.ndarray:
            return np.concatenate([plant.rhs(Y[:12], Y[12:]), (T_c - Y[12:]) / TAU])

        sol = solve_ivp(flow, (0.0, h), np.concatenate([X, T_a]), rtol=1e-11, atol=1e-12, dense_output=True)
        law = plant.inner._tilt

        def yaw_law(Xq: np.ndarray) -> float:  # tau_3d = J_zz (-k_psi psi - k_r r) + p q (J_yy - J_xx)
            return p.J_zz * (-law.k_psi * Xq[8] - law.k_r * Xq[11]) + Xq[9] * Xq[10] * (p.J_yy - p.J_xx)

        rate_j = law._yaw_torque_rate(X, M @ T_a)
        np.testing.assert_allclose((M @ T_c)[3], yaw_law(X) + TAU * rate_j, rtol=1e-9, atol=1e-12)

        def yaw_error(s_: float) -> float:
            Y_ = sol.sol(s_)
            return float((M @ Y_[12:])[3] - yaw_law(Y_[:12]))

        def lag_state(s: float) -> np.ndarray:
            Y = sol.sol(s)
            return tilt_acceleration(p, Y[:12], (M @ Y[12:])[1:3])

        for s in np.linspace(0.1, 1.0, 4) * h:
            Y = sol.sol(s)
            Xs, tau_a = Y[:12], (M @ Y[12:])[1:3]
            a = lag_state(s)
            a_dot = (lag_state(s + 1e-7) - lag_state(s - 1e-7)) / 2e-7
            u = _law(p, Xs, v)
            rho = held_torque_jerk(p, Xs, tau_a, plant.rhs(Xs, Y[12:])[11])
            held = tilt_acceleration(p, Xs, tau_c) - tilt_acceleration(p, X, tau_c)
            predicted = (u - a) / TAU + (u_j - u + held) / TAU + (rho - rho_j)
            np.testing.assert_allclose(a_dot, predicted, rtol=1e-5, atol=0.5)
            # The yaw torque's error e = tau_3a - tau_3d: e' = -e / tau + [tau_3d(x_j) - tau_3d(x)] / tau
            # + [tau_3d'(x_j) - tau_3d'(x)] (motor_lag.sampled_lag_terms).
            e = yaw_error(s)
            e_dot = (yaw_error(s + 1e-7) - yaw_error(s - 1e-7)) / 2e-7
            rate = law._yaw_torque_rate(Xs, M @ Y[12:])
            expected = -e / TAU + (yaw_law(X) - yaw_law(Xs)) / TAU + (rate_j - rate)
            np.testing.assert_allclose(e_dot, expected, rtol=1e-5, atol=1e-7)


def test_a_led_rotor_speed_lag_is_a_thrust_lag_plus_a_sawtooth_residual() -> None:
    """RotorPy's motors (``omega' = (omega_c - omega) / tau``, ``T = k omega^2``) with the speed
    lead ``omega_c = (omega_j^2 + T* / k) / (2 omega_j)`` held over a period: ``T'`` against the
    thrust lag ``(T* - T) / tau`` is ``k Delta^2 (1 - e^(-2 s / tau)) / tau`` exactly, within
    ``[0, s (T* - T_j)^2 / (2 F tau^2)]``; the command's thrust exceeds ``T*`` by at most ``(T* -
    T_j)^2 / (4 F)``; the speed never falls below ``sqrt(F / k)`` (motor_lag.rotor_speed_terms)."""
    rng = np.random.default_rng(9)
    k, tau, F, h = 5.57e-6, TAU, 0.4, 1e-3
    T_j = rng.uniform(F, 4.5, 500)
    T_star = rng.uniform(F, 4.5, 500)
    w_j = np.sqrt(T_j / k)
    w_c = (w_j * w_j + T_star / k) / (2.0 * w_j)
    delta = w_c - w_j
    gap2 = (T_star - T_j) ** 2
    assert np.all(k * w_c ** 2 - T_star <= gap2 / (4.0 * F) * (1 + 1e-9) + 1e-12)
    np.testing.assert_allclose(k * w_c ** 2 - T_star, k * delta ** 2, rtol=1e-9, atol=1e-12)
    for s_ in np.linspace(0.0, h, 6):
        w = w_c + (w_j - w_c) * math.exp(-s_ / tau)  # the held command's exact response
        T = k * w * w
        residual = 2.0 * k * w * (w_c - w) / tau - (T_star - T) / tau
        np.testing.assert_allclose(residual, k * delta ** 2 * (1.0 - math.exp(-2.0 * s_ / tau)) / tau,
                                   rtol=1e-7, atol=1e-6)
        assert np.all(residual >= -1e-6)
        assert np.all(residual <= s_ * gap2 / (2.0 * F * tau * tau) * (1 + 1e-9) + 1e-6)
        assert np.all(w >= math.sqrt(F / k) * (1 - 1e-12))
    # Unled (RotorPy converting T* itself), the residual is one-signed the other way and much larger.
    unled = -(np.sqrt(T_star) - np.sqrt(T_j)) ** 2 / tau
    led_peak = k * delta ** 2 * (1.0 - math.exp(-2.0 * h / tau)) / tau
    assert np.all(unled <= 0.0) and np.median(led_peak / np.maximum(-unled, 1e-300)) < 0.5


def test_rotorpys_speed_lead_commands_the_speeds_and_its_motors_follow_them() -> None:
    pytest.importorskip("rotorpy")
    from refgov.flight.plants.rotorpy_plant import RotorPyPlant

    p = QuadrotorParameters(tau_m=TAU)
    plant = RotorPyPlant(p, inner_loop="tilt", speed_lead=True)
    plant.reset(np.zeros(8))
    plant.controller.v = np.array([1.0, 0.0])
    state = {key: np.copy(value) for key, value in plant.state.items()}
    control = plant.controller.update(0.0, state)
    W = np.concatenate(([control["cmd_thrust"]], control["cmd_moment"]))
    w_j = state["rotor_speeds"]
    T_star = plant.vehicle.TM_to_f @ W
    np.testing.assert_allclose(control["cmd_motor_speeds"], (w_j ** 2 + T_star / plant.k_eta) / (2 * w_j), rtol=1e-12)
    np.testing.assert_allclose(plant.commanded_thrusts(control), plant.k_eta * control["cmd_motor_speeds"] ** 2,
                               rtol=1e-12)
    after = plant.vehicle.step(state, control, plant.inner_dt)
    expected = control["cmd_motor_speeds"] + (w_j - control["cmd_motor_speeds"]) * math.exp(-plant.inner_dt / TAU)
    np.testing.assert_allclose(after["rotor_speeds"], expected, rtol=1e-6)
    with pytest.raises(ConfigError, match="speed_lead"):
        RotorPyPlant(QuadrotorParameters(), inner_loop="tilt", speed_lead=True)


@pytest.mark.parametrize("inertia", [{}, ANISOTROPIC])
def test_rotor_speed_terms_bound_what_the_one_signed_residuals_do_to_the_lag_states(inertia) -> None:  # noqa: ANN001
    """Residuals ``r_i`` in ``[0, thrust_rate_i]`` (vertices and random), at states across the
    region: the lag states' rate moves by ``Phi(x, tau + (M r)_(1,2)) - Phi(x, tau)`` (``Phi``
    affine in the torques), the collective's by ``sum r / m`` and the yaw torque's by ``(M
    r)_3``: within the bound (the collective's and yaw's, times ``tau_m``), and near it."""
    from refgov.quadrotor.motor_lag import rotor_speed_terms
    from refgov.quadrotor.thrust import mixing_matrix

    p = QuadrotorParameters(tau_m=TAU, **inertia)
    fb = tilt_bounds(p, math.radians(60.0), (0.5, 0.5), (3.0, 3.0), tilt_gains())
    reg = fb.region
    errors = lag_errors(p, reg, tilt_gains(), TAU, (5.0, 5.0), fb.yaw_accel, 50.0, hold=1e-3)
    floor = 0.5 * p.hover_thrust
    terms = rotor_speed_terms(p, reg, TAU, 1e-3, floor, (25.2, 25.2), (1400.0, 1400.0), errors, 2.0,
                              errors.collective)
    assert np.all(terms.thrust_rate > 0.0)
    np.testing.assert_allclose(terms.command_excess, terms.thrust_gap ** 2 / (4 * floor), rtol=1e-12)
    np.testing.assert_allclose(terms.thrust_rate, 1e-3 * terms.thrust_gap ** 2 / (2 * floor * TAU ** 2), rtol=1e-12)
    M = mixing_matrix(p)
    rng = np.random.default_rng(4)
    worst = np.zeros(3)
    for k in range(3000):
        X = np.zeros(12)
        X[6:12] = [rng.uniform(-reg.phi, reg.phi), rng.uniform(-reg.theta, reg.theta),
                   rng.uniform(-reg.psi, reg.psi), *rng.uniform(-reg.rate, reg.rate, 2), rng.uniform(-reg.r, reg.r)]
        torques = rng.uniform(-0.2, 0.2, 2)
        signs = rng.integers(0, 2, 4) if k % 2 else rng.random(4)
        W = M @ (terms.thrust_rate * signs)
        dt2 = tilt_acceleration(p, X, torques + W[1:3]) - tilt_acceleration(p, X, torques)
        worst = np.maximum(worst, [np.max(np.abs(dt2)), abs(W[0]) / p.m * TAU, abs(W[3]) / p.J_zz * TAU])
    bound = np.array([terms.lag_channel, terms.collective, terms.yaw_error])
    assert np.all(worst <= bound * (1 + 1e-9)), (worst, bound)
    assert np.all(worst >= 0.5 * bound), (worst, bound)


def test_the_rotorpy_mismatch_is_the_sampled_lagged_tilt_loop_and_rotorpy_leads_its_speeds() -> None:
    from refgov.flight.plants import plant_options

    spec = DisturbanceSpec(wind_max=(0.5, 0.5), model_mismatch="rotorpy", rate_max_deg_s=60.0, speed_max_mps=3.0)
    assert (spec.inner_loop, spec.inner_rate_hz) == ("tilt", 1000.0)  # the wrapper's 1 ms controller
    assert "model_mismatch = rotorpy" in spec.describe()
    assert plant_options("rotorpy", spec) == {"inner_loop": "tilt", "inner_dt": 1e-3, "speed_lead": True}
    assert plant_options("nonlinear", spec) == {"inner_loop": "tilt", "inner_rate_hz": 1000.0}
    nonlinear = dataclasses.replace(spec, model_mismatch="nonlinear")
    assert "speed_lead" not in plant_options("rotorpy", nonlinear)
    with pytest.raises(ConfigError, match="tau_m"):  # RotorPy's motors need the vehicle's time constant
        compute_robust_design(QuadrotorParameters(), spec)
    with pytest.raises(ConfigError, match="model_mismatch"):
        DisturbanceSpec(model_mismatch="rotorpi")


def test_the_rotorpy_example_is_the_rotorpy_design_at_20_deg() -> None:
    from pathlib import Path

    from refgov.quadrotor.config import read_config

    config = read_config(Path(__file__).resolve().parents[2] / "examples" / "rotorpy-guarantee.toml")
    assert config.params.tau_m == 0.005
    np.testing.assert_allclose(math.degrees(config.params.theta_max), 20.0, rtol=1e-12)
    spec = config.disturbance
    assert (spec.model_mismatch, spec.inner_loop, spec.inner_rate_hz, spec.rate_max_deg_s) == ("rotorpy", "tilt", 1000.0, 60.0)


def test_the_rotorpy_25_deg_example_is_the_20_deg_design_at_25_deg_with_a_gentler_loop() -> None:
    """examples/rotorpy-guarantee-25.toml: RotorPy's vehicle at the paper's 25 deg in 1 m/s, the
    roots of Eq. (18)'s ``s^3 + k3 s^2 + k2 s + k1`` at 0.892 times the paper's, 45 deg/s and
    speed rows at 1.5 m/s; nothing else differs from the paper's vehicle with 5 ms motors."""
    from pathlib import Path

    from refgov.quadrotor.config import read_config

    config = read_config(Path(__file__).resolve().parents[2] / "examples" / "rotorpy-guarantee-25.toml")
    p, paper = config.params, QuadrotorParameters(tau_m=0.005)
    assert dataclasses.replace(p, k1=paper.k1, k2=paper.k2, k3=paper.k3) == paper
    roots = np.sort_complex(np.roots([1.0, p.k3, p.k2, p.k1]))
    np.testing.assert_allclose(roots, 0.892 * np.sort_complex(np.roots([1.0, paper.k3, paper.k2, paper.k1])),
                               rtol=1e-4, atol=0.0)
    assert config.disturbance == DisturbanceSpec(wind_max=(1.0, 1.0), model_mismatch="rotorpy",
                                                 rate_max_deg_s=45.0, speed_max_mps=1.5)
    assert (config.disturbance.inner_loop, config.disturbance.inner_rate_hz) == ("tilt", 1000.0)


def test_heading_accel_bound_holds_on_states_across_the_region() -> None:
    """``psi''`` (central differences along the Euler kinematics, ``q'`` and ``r'`` at random
    within their bounds, corners often) never exceeds :func:`motor_lag.heading_accel_bound`,
    and reaches a fair part of it."""
    from refgov.quadrotor.motor_lag import heading_accel_bound

    p = QuadrotorParameters()
    reg = tilt_bounds(p, math.radians(75.0), (1.0, 1.0), (3.0, 3.0), tilt_gains()).region
    body_accel, yaw_accel = 120.0, 8.0
    bound = heading_accel_bound(reg, body_accel, yaw_accel)
    rng = np.random.default_rng(12)
    worst = 0.0
    for k in range(4000):
        pick = (lambda b: math.copysign(b, rng.uniform(-1, 1))) if k % 2 else (lambda b: rng.uniform(-b, b))  # noqa: E731
        phi, th, pr, q, r = pick(reg.phi), pick(reg.theta), pick(reg.rate), pick(reg.rate), pick(reg.r)
        q_dot, r_dot = pick(body_accel), pick(yaw_accel)

        def psi_rate(t: float) -> float:
            f = phi + t * (pr + (q * math.sin(phi) + r * math.cos(phi)) * math.tan(th))
            g = th + t * (q * math.cos(phi) - r * math.sin(phi))
            return ((q + t * q_dot) * math.sin(f) + (r + t * r_dot) * math.cos(f)) / math.cos(g)

        worst = max(worst, abs(psi_rate(1e-6) - psi_rate(-1e-6)) / 2e-6)
    assert worst <= bound, (worst, bound)
    assert worst >= 0.5 * bound, (worst, bound)
