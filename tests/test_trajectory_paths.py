"""Open paths: the minimum-snap polynomial through waypoints and the quintic spline through samples.

Derivatives are checked against finite differences as in test_trajectories.py; the minimum-snap
property against feasible perturbations built here from scratch (their own constraint matrix).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from refgov.base.errors import ConfigError
from refgov.quadrotor.trajectories import (
    FlatOutput,
    MinimumSnapPath,
    SplinePath,
    Trajectory,
    speed_durations,
)

# 8th-order central difference of the first derivative (test-only), as in test_trajectories.py.
_STENCIL = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
_OFFSETS = np.arange(-4, 5)
H = 1e-3
#: Stencils stay this far (s) from a breakpoint (waypoint, knot, end), so none straddles one.
CLEAR = 5 * H


def _fd(traj: Trajectory, order: int, t: np.ndarray) -> np.ndarray:
    """Finite difference of derivative ``order - 1`` at times t, shape (len(t), 2)."""
    samples = traj.flat(t[:, None] + H * _OFFSETS[None, :]).derivative(order - 1)
    return np.einsum("j,njk->nk", _STENCIL, samples) / H


def _assert_derivatives(traj: Trajectory, t: np.ndarray) -> None:
    flat = traj.flat(t)
    for order in range(1, 5):
        exact = flat.derivative(order)
        scale = max(1.0, float(np.max(np.abs(exact))))
        np.testing.assert_allclose(_fd(traj, order, t), exact, rtol=0, atol=1e-8 * scale,
                                   err_msg=f"order {order}")


def _away_from(t: np.ndarray, breakpoints: np.ndarray) -> np.ndarray:
    return t[np.min(np.abs(t[:, None] - np.asarray(breakpoints)[None, :]), axis=1) > CLEAR]


SQUARE = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [0.0, 0.0]]
PATHS = {
    "one segment": MinimumSnapPath([[1.0, -1.0], [3.0, 2.0]], [0.5, 3.0]),
    "two segments": MinimumSnapPath([[0.0, 0.0], [2.0, 1.0], [1.0, 3.0]], [0.0, 1.5, 4.0]),
    "uneven times": MinimumSnapPath([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0], [-1.0, 2.5], [0.0, -1.0]],
                                    [0.0, 0.7, 3.0, 3.4, 6.0]),
    "square by speed": MinimumSnapPath.from_speed(SQUARE, 3.5),
}


def _limit(path: MinimumSnapPath, seg: int, k: int, tau: float) -> np.ndarray:
    """One-sided k-th derivative of segment ``seg`` at its start (tau 0) or end (tau 1), from
    the coefficients (in segment time tau = (t - t_i) / T_i)."""
    c = path.coefficients[seg]
    row = np.array([math.perm(j, k) * tau ** (j - k) if j >= k else 0.0 for j in range(c.shape[0])])
    return row @ c / path.durations[seg] ** k


@pytest.mark.parametrize("name", sorted(PATHS))
def test_min_snap_derivatives_match_finite_differences(name: str) -> None:
    path = PATHS[name]
    t = np.linspace(path.times[0] - 1.0, path.end_time + 1.0, 157)
    _assert_derivatives(path, _away_from(t, path.times))


@pytest.mark.parametrize("name", sorted(PATHS))
def test_min_snap_passes_through_every_waypoint_at_its_time(name: str) -> None:
    path = PATHS[name]
    np.testing.assert_allclose(path.flat(path.times).pos, path.points, rtol=0, atol=1e-9)
    for i in range(path.durations.size):  # both ends of every segment
        np.testing.assert_allclose(_limit(path, i, 0, 0.0), path.points[i], rtol=0, atol=1e-9)
        np.testing.assert_allclose(_limit(path, i, 0, 1.0), path.points[i + 1], rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_min_snap_is_continuous_through_the_4th_derivative(name: str) -> None:
    path = PATHS[name]
    for i in range(1, path.durations.size):
        for k in range(5):
            left, right = _limit(path, i - 1, k, 1.0), _limit(path, i, k, 0.0)
            scale = max(1.0, float(np.max(np.abs(left))))
            np.testing.assert_allclose(right, left, rtol=0, atol=1e-8 * scale,
                                       err_msg=f"waypoint {i}, derivative {k}")
        # ... and flat() agrees with both limits just around the waypoint.
        eps = 1e-9
        a, b = path.flat(path.times[i] - eps), path.flat(path.times[i] + eps)
        for k in range(5):
            np.testing.assert_allclose(a.derivative(k), b.derivative(k), rtol=0, atol=1e-5)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_min_snap_starts_and_ends_at_rest_and_holds(name: str) -> None:
    path = PATHS[name]
    M = path.durations.size
    for k in range(1, 5):
        np.testing.assert_allclose(_limit(path, 0, k, 0.0), 0.0, rtol=0, atol=1e-9)
        np.testing.assert_allclose(_limit(path, M - 1, k, 1.0), 0.0, rtol=0, atol=1e-9)
    before = path.flat(np.array([path.times[0] - 5.0, path.times[0] - 1e-12]))
    after = path.flat(np.array([path.end_time, path.end_time + 100.0]))
    np.testing.assert_array_equal(before.pos, np.broadcast_to(path.points[0], (2, 2)))
    np.testing.assert_array_equal(after.pos, np.broadcast_to(path.points[-1], (2, 2)))
    for k in range(1, 5):
        assert not before.derivative(k).any() and not after.derivative(k).any()


def test_one_segment_is_the_rest_to_rest_hermite_polynomial() -> None:
    # The only degree-9 polynomial with derivatives 1..4 zero at both ends:
    # s(u) = 126 u^5 - 420 u^6 + 540 u^7 - 315 u^8 + 70 u^9.
    p0, p1, t0, t1 = np.array([1.0, -1.0]), np.array([3.0, 2.0]), 0.5, 3.0
    path = PATHS["one segment"]
    t = np.linspace(t0, t1, 41)
    u = (t - t0) / (t1 - t0)
    s = 126 * u**5 - 420 * u**6 + 540 * u**7 - 315 * u**8 + 70 * u**9
    np.testing.assert_allclose(path.flat(t).pos, p0 + s[:, None] * (p1 - p0), rtol=0, atol=1e-12)


def _feasible_perturbation_basis(path: MinimumSnapPath) -> tuple[np.ndarray, int]:
    """Null space of the constraints on piecewise degree-9 coefficients (physical time, one axis).

    Built independently of the class: segment i is ``sum_j a_ij (t - t_i)^j``; a perturbation
    vanishes at both ends of every segment, has derivatives 1..4 continuous at the interior
    waypoints and zero at both ends.
    """
    n, M, T = path.degree + 1, path.durations.size, path.durations

    def row(seg: int, k: int, dt: float) -> np.ndarray:
        r = np.zeros(n * M)
        for j in range(k, n):
            r[seg * n + j] = math.perm(j, k) * dt ** (j - k)
        return r

    rows = []
    for i in range(M):
        rows += [row(i, 0, 0.0), row(i, 0, T[i])]
    for k in range(1, 5):
        rows += [row(0, k, 0.0), row(M - 1, k, T[M - 1])]
        rows += [row(i - 1, k, T[i - 1]) - row(i, k, 0.0) for i in range(1, M)]
    return scipy.linalg.null_space(np.array(rows)), n


def _snap_quadrature(path: MinimumSnapPath, extra: np.ndarray | None = None, n: int = 10) -> float:
    """``int |d4 p + d4 delta|^2 dt`` by Gauss-Legendre (exact for these degrees); ``extra`` holds
    the perturbation's coefficients per axis, shape (n M, 2), in physical time."""
    nodes, weights = np.polynomial.legendre.leggauss(12)
    total = 0.0
    for i, (t0, T) in enumerate(zip(path.times[:-1], path.durations)):
        dt = 0.5 * T * (nodes + 1.0)
        snap = path.flat(t0 + dt).d4
        if extra is not None:
            for j in range(4, n):
                snap = snap + math.perm(j, 4) * dt[:, None] ** (j - 4) * extra[i * n + j]
        total += 0.5 * T * float(np.sum(weights[:, None] * snap**2))
    return total


@pytest.mark.parametrize("name", ["two segments", "uneven times", "square by speed"])
def test_min_snap_is_minimal_among_feasible_perturbations(name: str) -> None:
    path = PATHS[name]
    basis, n = _feasible_perturbation_basis(path)
    assert basis.shape[1] > 0  # there is freedom to minimise over
    J = _snap_quadrature(path)
    assert path.snap_integral() == pytest.approx(J, rel=1e-9)
    rng = np.random.default_rng(7)
    for _ in range(5):
        delta = basis @ rng.normal(size=(basis.shape[1], 2))
        delta /= np.max(np.abs(delta))
        # Optimality: the snap cost's first variation along every feasible direction is 0, i.e.
        # <d4 p, d4 delta> = 0 (J(p + e delta) = J + 2 e <.,.> + e^2 |d4 delta|^2) ...
        eps = 1e-3
        plus, minus = _snap_quadrature(path, eps * delta, n), _snap_quadrature(path, -eps * delta, n)
        inner = (plus - minus) / (4 * eps)
        delta_norm = math.sqrt((0.5 * (plus + minus) - J)) / eps
        assert abs(inner) <= 1e-7 * math.sqrt(J) * delta_norm
        # ... so every perturbed feasible polynomial costs more.
        for eps in (1e-4, 1e-2, 1.0):
            assert _snap_quadrature(path, eps * delta, n) > J
            assert _snap_quadrature(path, -eps * delta, n) > J


def test_speed_durations_rule() -> None:
    d = speed_durations(np.array(SQUARE), 2.0)
    np.testing.assert_allclose(d, [4.0, 2.0, 2.0, 4.0], rtol=1e-15)  # ends at rest: twice L / v
    np.testing.assert_allclose(speed_durations(np.array([[0.0, 0.0], [3.0, 4.0]]), 5.0), [2.0],
                               rtol=1e-15)
    path = MinimumSnapPath.from_speed(SQUARE, 2.0, start_time=1.0)
    np.testing.assert_allclose(path.times, [1.0, 5.0, 7.0, 9.0, 13.0], rtol=1e-15)


@pytest.mark.parametrize(
    "make",
    [
        lambda: MinimumSnapPath([[0.0, 0.0]], [0.0]),
        lambda: MinimumSnapPath([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]], [0.0, 1.0, 2.0]),
        lambda: MinimumSnapPath([[0.0, 0.0], [1.0, 0.0]], [0.0, 0.0]),
        lambda: MinimumSnapPath([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], [0.0, 2.0, 1.0]),
        lambda: MinimumSnapPath([[0.0, 0.0], [1.0, 0.0]], [0.0, 1.0, 2.0]),
        lambda: MinimumSnapPath([[0.0, 0.0], [1.0, 0.0]], [-1.0, 1.0]),
        lambda: MinimumSnapPath([[0.0, 0.0], [1.0, math.nan]], [0.0, 1.0]),
        lambda: MinimumSnapPath.from_speed([[0.0, 0.0], [1.0, 0.0]], 0.0),
        lambda: MinimumSnapPath.from_speed([[0.0, 0.0], [1.0, 0.0]], -1.0),
        # durations 1e-4 s beside 1 s: refused as ill-conditioned instead of solved inaccurately
        lambda: MinimumSnapPath([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], [0.0, 1.0, 1.0001, 2.0001]),
        lambda: MinimumSnapPath([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], [0.0, 1.0, 1e4]),
    ],
)
def test_invalid_minimum_snap_paths(make) -> None:  # noqa: ANN001
    with pytest.raises(ConfigError):
        make()


def test_many_waypoints_solve() -> None:
    pts = np.random.default_rng(3).normal(size=(61, 2)) * 3.0
    path = MinimumSnapPath.from_speed(pts, 2.0)
    np.testing.assert_allclose(path.flat(path.times).pos, pts, rtol=0, atol=1e-9)


# ---------------------------------------------------------------------- splines
def _curve(t: np.ndarray) -> np.ndarray:
    """A smooth test curve and its analytic derivatives, shape (5, n, 2)."""
    a, b = 0.5, 0.3
    return np.stack([
        np.stack([np.sin(a * t + k * np.pi / 2) * a**k, 2.0 * np.cos(b * t + k * np.pi / 2) * b**k], axis=-1)
        for k in range(5)
    ])


T_SAMPLES = np.linspace(0.0, 20.0, 201)
SPLINE = SplinePath(T_SAMPLES, _curve(T_SAMPLES)[0])


def test_spline_reproduces_its_samples() -> None:
    np.testing.assert_allclose(SPLINE.flat(T_SAMPLES[:-1]).pos, _curve(T_SAMPLES)[0][:-1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(SPLINE.flat(T_SAMPLES[-1]).pos, _curve(T_SAMPLES)[0][-1], rtol=0, atol=1e-12)


def test_spline_derivatives_match_finite_differences() -> None:
    t = np.linspace(-1.0, 21.0, 90)
    _assert_derivatives(SPLINE, _away_from(t, T_SAMPLES))
    noisy = SplinePath(T_SAMPLES, _curve(T_SAMPLES)[0] + 0.01 * np.random.default_rng(1).normal(size=(201, 2)),
                       smoothing=0.02)
    _assert_derivatives(noisy, _away_from(t, T_SAMPLES))


def test_spline_recovers_a_known_curve_and_its_snap() -> None:
    t = np.linspace(2.0, 18.0, 333)  # away from the not-a-knot ends
    truth, flat = _curve(t), SPLINE.flat(t)
    # Spacing h = 0.1 s: a quintic spline's k-th derivative error is O(h^(6-k)).
    for k, atol in enumerate((1e-9, 1e-8, 1e-7, 1e-6, 2e-5)):
        np.testing.assert_allclose(flat.derivative(k), truth[k], rtol=0, atol=atol, err_msg=f"order {k}")


def test_smoothing_spline_stays_within_its_residual_budget() -> None:
    rng = np.random.default_rng(2)
    xy = _curve(T_SAMPLES)[0] + 0.01 * rng.normal(size=(201, 2))
    s = 0.02
    path = SplinePath(T_SAMPLES, xy, smoothing=s)
    fit = np.array([spl(T_SAMPLES) for spl in path._splines]).T  # the spline itself, before the hold
    residual = np.sum((fit - xy) ** 2, axis=0)
    assert np.all(residual <= s * (1 + 1e-3))
    assert np.all(residual > 0.0)  # it smooths: it does not interpolate the noise
    np.testing.assert_allclose(path.flat(np.linspace(2, 18, 50)).pos, _curve(np.linspace(2, 18, 50))[0],
                               rtol=0, atol=0.01)


def test_spline_holds_outside_its_samples() -> None:
    f = SPLINE.flat(np.array([-3.0, 20.0, 25.0]))
    end = SPLINE.flat(20.0 - 1e-9).pos
    np.testing.assert_allclose(f.pos[0], _curve(np.array([0.0]))[0][0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(f.pos[1:], np.broadcast_to(end, (2, 2)), rtol=0, atol=1e-9)
    for k in range(1, 5):
        assert not f.derivative(k).any()


@pytest.mark.parametrize(
    "t, xy, smoothing",
    [
        (np.arange(5.0), np.zeros((5, 2)), 0.0),  # fewer than degree + 1
        (np.array([0, 1, 2, 2, 3, 4, 5.0]), np.zeros((7, 2)), 0.0),  # not increasing
        (np.arange(7.0), np.full((7, 2), np.inf), 0.0),
        (np.arange(7.0), np.zeros((7, 4)), 0.0),
        (np.arange(7.0), np.zeros((7, 2)), -1.0),
    ],
)
def test_invalid_splines(t: np.ndarray, xy: np.ndarray, smoothing: float) -> None:
    with pytest.raises(ConfigError):
        SplinePath(t, xy, smoothing)


def test_protocol_and_shapes() -> None:
    for traj in (*PATHS.values(), SPLINE):
        assert isinstance(traj, Trajectory)
        f = traj.flat(0.3)
        assert isinstance(f, FlatOutput) and all(f.derivative(k).shape == (2,) for k in range(5))
        g = traj.flat(np.full((3, 4), 0.9))
        assert g.as_array().shape == (5, 3, 4, 2)
        np.testing.assert_array_equal(g.as_array()[:, 1, 2], traj.flat(0.9).as_array())
