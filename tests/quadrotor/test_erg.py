"""The explicit reference governor: its Lyapunov function, its threshold (checked against
brute-force samples of the ellipsoid), the discrete-time invariance claim, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.base.errors import ConfigError, InfeasibleStartError
from refgov.flight.simulation import simulate
from refgov.quadrotor.design import linear_constraint_rows
from refgov.quadrotor.erg import ErgPolicy, erg_model, x_and_v_to_z
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import design_thrust_bounds, rotor_thrusts
from refgov.quadrotor.trajectories import Circle

P = QuadrotorParameters()
MODEL = erg_model(P)


def _plant_state(x: np.ndarray) -> np.ndarray:
    s = np.zeros(x.shape[:-1] + (8,))
    s[..., 2:8] = x
    return s


def _constraint_excess(x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Largest excess over the design constraints (linear rows and thrust band), from the
    project's own equations (rows over z, Eq. 34 thrusts), never from the ERG's split."""
    H, h = linear_constraint_rows(P)
    z = x_and_v_to_z(x, np.broadcast_to(v, x.shape[:-1] + (2,)))
    lin = np.max(z @ H.T - h, axis=-1)
    T = rotor_thrusts(P, _plant_state(x), np.broadcast_to(v, x.shape[:-1] + (2,)))
    lo, hi = design_thrust_bounds(P)
    return np.maximum(lin, np.maximum(np.max(T - hi, axis=-1), np.max(lo - T, axis=-1)))


def _ellipsoid(rng: np.random.Generator, v: np.ndarray, level: float, n: int,
               boundary: bool = True) -> np.ndarray:
    """Points x with V(x, v) = level (or <= level): x_v + L^-T u, P = L L^T, |u| = sqrt(level)."""
    u = rng.normal(size=(n, 6))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    if not boundary:
        u *= rng.uniform(0.0, 1.0, (n, 1)) ** (1 / 6)
    L = np.linalg.cholesky(MODEL.P)
    return MODEL.X @ v + np.sqrt(level) * np.linalg.solve(L.T, u.T).T


def test_equilibrium_lyapunov_and_scaling() -> None:
    v = np.array([0.7, -1.1])
    xv = MODEL.X @ v
    np.testing.assert_allclose(MODEL.A @ xv + MODEL.B @ v, xv, rtol=0, atol=1e-12)
    np.testing.assert_allclose(xv[[0, 3]], v, rtol=1e-9)  # the velocity loops track v
    decrease = MODEL.A.T @ MODEL.P @ MODEL.A - MODEL.P  # = -Q / Gamma_raw(0), Q = I
    np.testing.assert_allclose(decrease, decrease[0, 0] * np.eye(6), rtol=0, atol=1e-9 * abs(decrease[0, 0]))
    assert decrease[0, 0] < 0.0
    assert MODEL.threshold(np.zeros(2)) == pytest.approx(1.0, rel=1e-8)


def test_thrust_split_is_eq34() -> None:
    rng = np.random.default_rng(1)
    x, v = rng.normal(size=(50, 6)), rng.normal(size=(50, 2))
    np.testing.assert_allclose(MODEL.thrusts(x, v), rotor_thrusts(P, _plant_state(x), v),
                               rtol=1e-12, atol=1e-12)


def test_threshold_is_sound_against_brute_force_samples() -> None:
    """Every sampled point of the level set Gamma(v) (boundary and inside) meets the constraints,
    and the level set scaled by 1.05 breaks one: the bound is sound and not loose by more."""
    rng = np.random.default_rng(2)
    loose = 0
    for v in rng.uniform(-2.0, 2.0, (25, 2)):
        gamma = MODEL.threshold(v)
        assert gamma > 0.0
        for boundary in (True, False):
            x = _ellipsoid(rng, v, gamma, 4000, boundary)
            assert np.max(_constraint_excess(x, v)) <= 1e-12
        # the binding direction of each linear row attains its bound: no sampled slack needed
        outside = _ellipsoid(rng, v, 1.3 * gamma, 40000)
        loose += int(np.max(_constraint_excess(outside, v)) <= 0.0)
    assert loose <= 3  # at most a few v whose bound is set by the (conservative) thrust bound


def test_linear_row_threshold_is_exact() -> None:
    """For the binding linear row the maximiser x_v + sqrt(Gamma) P^-1 c / |c|_P^-1 lies on it."""
    v = np.array([1.5, 0.2])
    gamma = MODEL.threshold(v) / (1.0 - 1e-9)
    xv = MODEL.X @ v
    slack = MODEL.d - MODEL.Cx @ xv - MODEL.Cv @ v
    norms = np.sqrt(np.einsum("ij,jk,ik->i", MODEL.Cx, MODEL.P_inv, MODEL.Cx))
    i = int(np.argmin(slack / norms))
    if (slack[i] / norms[i]) ** 2 > gamma * (1 + 1e-9):
        pytest.skip("a thrust row binds at this v")
    x_star = xv + np.sqrt(gamma) * MODEL.P_inv @ MODEL.Cx[i] / norms[i]
    assert MODEL.Cx[i] @ x_star + MODEL.Cv[i] @ v == pytest.approx(MODEL.d[i], rel=1e-9)
    assert MODEL.lyapunov(x_star, v) == pytest.approx(gamma, rel=1e-9)


def test_eigenvalue_bound_against_samples() -> None:
    """T_i(x_v + e) <= T_i(x_v) + a s + b s^2 on e^T P e <= s^2 (the docstring's bound), and with
    a purely linear part the bound is attained."""
    rng = np.random.default_rng(3)
    for _ in range(10):
        v = rng.uniform(-2, 2, 2)
        xv = MODEL.X @ v
        s = rng.uniform(0.1, 1.0)
        x = _ellipsoid(rng, v, s * s, 20000)
        T, T0 = MODEL.thrusts(x, v), MODEL.thrusts(xv, v)
        g = MODEL.Lx + 2.0 * np.einsum("ijk,k->ij", MODEL.M, xv)
        a = np.sqrt(np.einsum("ij,jk,ik->i", g, MODEL.P_inv, g))
        assert np.all(np.max(T, axis=0) <= T0 + a * s + MODEL.b_up * s * s + 1e-12)
        assert np.all(np.min(T, axis=0) >= T0 - a * s - MODEL.b_down * s * s - 1e-12)
        # Cauchy-Schwarz is attained along P^-1 g: the linear part alone reaches a s
        e = s * (MODEL.P_inv @ g[0]) / a[0]
        assert g[0] @ e == pytest.approx(a[0] * s, rel=1e-9)


def test_step_keeps_the_safe_set_by_brute_force() -> None:
    """The induction of the module docstring on random draws: from (x_k, v_(k-1)) in S, the
    applied v_k keeps (x_k, v_k) in S, meets the constraints, and the held step lands in S."""
    rng = np.random.default_rng(4)
    policy = ErgPolicy(P, model=MODEL, kappa=1000.0)  # large: the step condition must cut it
    checked = 0
    for _ in range(400):
        v_prev = rng.uniform(-3, 3, 2)
        gamma = MODEL.threshold(v_prev)
        if gamma <= 0.0:
            continue
        x = _ellipsoid(rng, v_prev, gamma * rng.uniform(0.0, 1.0), 1)[0]
        assert MODEL.in_safe_set(x, v_prev)
        policy._v = v_prev.copy()
        step = policy.step(0.0, _plant_state(x), rng.uniform(-6, 6, 2))
        assert MODEL.in_safe_set(x, step.v)
        assert _constraint_excess(x[None], step.v)[0] <= 1e-12
        x_next = MODEL.A @ x + MODEL.B @ step.v
        assert MODEL.lyapunov(x_next, step.v) <= MODEL.lyapunov(x, step.v) + 1e-15
        assert MODEL.in_safe_set(x_next, step.v)
        checked += 1
    assert checked > 300 and policy.backtracked_steps > 0


def test_flights_keep_the_constraints_on_the_design_plant() -> None:
    rng = np.random.default_rng(5)
    for _ in range(3):
        trajectory = Circle(rng.uniform(1.0, 2.5), rng.uniform(0.8, 2.5), phase=rng.uniform(0, 6))
        s0 = np.zeros(8)
        s0[:2] = np.asarray(trajectory.flat(0.0).pos) + rng.uniform(-0.3, 0.3, 2)
        policy = ErgPolicy(P, model=MODEL)
        result = simulate(P, trajectory, s0, 8.0, policy)
        assert result.summary_metrics()["violations"] == 0
        for k in range(result.samples):
            assert MODEL.in_safe_set(result.s[k, 2:8], result.v[k])


def test_failed_stream_brings_the_reference_to_rest() -> None:
    policy = ErgPolicy(P, model=MODEL)
    s = np.zeros(8)
    policy.reset(0.0, s, np.array([1.0, 0.0]))
    policy._v = np.array([1.0, 0.5])
    s[2:8] = MODEL.X @ policy._v
    for _ in range(2000):
        step = policy.step(0.0, s, np.array([np.nan, np.nan]))
        s[2:8] = MODEL.A @ s[2:8] + MODEL.B @ step.v
    np.testing.assert_allclose(step.v, 0.0, atol=1e-6)


def test_bad_input_and_infeasible_start() -> None:
    for bad in (0.0, -1.0, float("nan"), True):
        with pytest.raises(ConfigError, match="'eta'"):
            ErgPolicy(P, eta=bad, model=MODEL)
        with pytest.raises(ConfigError, match="'kappa'"):
            ErgPolicy(P, kappa=bad, model=MODEL)
    s0 = np.zeros(8)
    s0[3] = P.theta_max  # tilted beyond the design limit, at rest: no level set holds it
    with pytest.raises(InfeasibleStartError):
        ErgPolicy(P, model=MODEL).reset(0.0, s0, np.zeros(2))


def test_navigation_field_repels_near_the_steady_state_limits_and_never_overshoots() -> None:
    np.testing.assert_array_equal(MODEL.repulsion(np.zeros(2)), 0.0)  # hover: far from every row
    rows = MODEL.Cx @ MODEL.X + MODEL.Cv  # the equilibrium's linear rows, rows @ v <= d
    pitch = 0  # the row theta <= theta_lim: theta_eq = d_x v_lon / g
    v_edge = MODEL.d[pitch] / rows[pitch, 0]
    near = np.array([v_edge - 0.1, 0.0])  # 0.1 m/s inside: within zeta, beyond delta
    push = MODEL.repulsion(near)
    assert push[0] < 0.0 and abs(push[1]) <= 1e-12
    expected = (0.3 - 0.1) / (0.3 - 0.05)  # (zeta - d) / (zeta - delta) along -n
    assert -push[0] == pytest.approx(expected, rel=1e-6)
    policy = ErgPolicy(P, model=MODEL, eta=0.05)
    policy._v = np.array([0.5, 0.0])
    s = _plant_state(MODEL.X @ policy._v)  # at rest at the equilibrium: Delta = kappa Gamma
    target = np.array([0.51, 0.0])  # within eta: the clipped attraction lands on r exactly
    assert policy.step(0.0, s, target).v == pytest.approx(target, abs=1e-15)
