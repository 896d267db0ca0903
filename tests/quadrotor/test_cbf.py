"""The CBF-QP filter: its barrier rows against the barriers computed from the loop, the QP's
minimiser against an exact 2-D projection, infeasibility as a typed error, bad input."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.flight.simulation import simulate
from refgov.quadrotor.cbf import CbfPolicy, FilterInfeasibleError, barrier_rows
from refgov.quadrotor.closed_loop import plant_closed_loop
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.scenarios import get_scenario
from refgov.quadrotor.thrust import design_angle_bounds, design_thrust_bounds, rotor_thrusts

P = QuadrotorParameters()
F, G = plant_closed_loop(P)


def _random_state(rng: np.random.Generator) -> np.ndarray:
    s = np.zeros(8)
    s[[2, 5]] = rng.uniform(-2, 2, 2)
    s[[3, 6]] = rng.uniform(-0.4, 0.4, 2)
    s[[4, 7]] = rng.uniform(-2, 2, 2)
    return s


def test_rows_are_the_barrier_conditions() -> None:
    """b - A v equals psi_2 of the tilt barriers (h'' + 2 a h' + a^2 h, h'' from s' = F s + G v)
    and h' + a h of the thrust barriers (h' by a central difference along the held loop)."""
    rng = np.random.default_rng(0)
    alpha = 7.0
    theta_lim, phi_lim = design_angle_bounds(P)
    lo, hi = design_thrust_bounds(P)
    for _ in range(20):
        s, v = _random_state(rng), rng.uniform(-3, 3, 2)
        A, b = barrier_rows(P, s, alpha)
        psi = b - A @ v
        sdot = F @ s + G @ v
        expected = []
        for angle, rate, lim in ((3, 4, theta_lim), (6, 7, phi_lim)):
            for sign in (1.0, -1.0):
                h, dh, ddh = lim - sign * s[angle], -sign * s[rate], -sign * sdot[rate]
                expected.append(ddh + 2 * alpha * dh + alpha**2 * h)
        step = 1e-6
        T = rotor_thrusts(P, s, v)
        dT = (rotor_thrusts(P, s + step * sdot, v) - rotor_thrusts(P, s - step * sdot, v)) / (2 * step)
        expected += list(-dT + alpha * (hi - T)) + list(dT + alpha * (T - lo))
        np.testing.assert_allclose(psi, expected, rtol=1e-6, atol=1e-6)


def _projection(A: np.ndarray, b: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The point of {A v <= b} (2-D) closest to target: by enumeration of the target, its
    projections on each line and the lines' intersections (exact for a 2-D polygon)."""
    candidates = [target]
    for a, c in zip(A, b):
        if a @ a > 0:
            candidates.append(target - (a @ target - c) / (a @ a) * a)
    for i, j in itertools.combinations(range(len(b)), 2):
        M = A[[i, j]]
        if abs(np.linalg.det(M)) > 1e-12:
            candidates.append(np.linalg.solve(M, b[[i, j]]))
    feasible = [c for c in candidates if np.all(A @ c <= b + 1e-9 * (1 + np.abs(b)))]
    return min(feasible, key=lambda c: float(np.linalg.norm(c - target)))


def test_qp_answer_is_the_closest_reference() -> None:
    rng = np.random.default_rng(1)
    policy = CbfPolicy(P, alpha=5.0)
    solved = 0
    for _ in range(60):
        s, v_nom = _random_state(rng), rng.uniform(-6, 6, 2)
        A, b = barrier_rows(P, s, 5.0)
        exact = _projection(A, b, v_nom)
        step = policy.step(0.0, s, v_nom)
        np.testing.assert_allclose(step.v, exact, rtol=0, atol=1e-6)
        if step.kappa == 1.0:
            np.testing.assert_array_equal(step.v, v_nom)  # feasible: passed unchanged
        else:
            solved += 1
            assert np.max(A @ step.v - b) <= 1e-6
    assert solved > 10 and policy.solved_steps == solved


def test_infeasible_qp_is_a_typed_error() -> None:
    spec = get_scenario("paper-c")
    with pytest.raises(FilterInfeasibleError, match="infeasible at t = "):
        simulate(P, spec.trajectory(), spec.initial_state(P), spec.duration, CbfPolicy(P, alpha=100.0))


def test_failed_stream_filters_zero_and_bad_alpha() -> None:
    policy = CbfPolicy(P)
    step = policy.step(0.0, np.zeros(8), np.array([np.nan, 1.0]))
    np.testing.assert_array_equal(step.v, [0.0, 0.0])
    for bad in (0.0, -2.0, float("inf")):
        with pytest.raises(ConfigError, match="'alpha'"):
            CbfPolicy(P, alpha=bad)
        with pytest.raises(ConfigError, match="'alpha'"):
            barrier_rows(P, np.zeros(8), bad)
