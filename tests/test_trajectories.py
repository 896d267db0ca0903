"""Trajectories: each closed-form derivative against a finite difference of the previous one."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.quadrotor.trajectories import Circle, FlatOutput, Lemniscate, RampedCircle, Trajectory

# 8th-order central difference of the first derivative (test-only).
_STENCIL = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
_OFFSETS = np.arange(-4, 5)
H = 1e-3


def _fd(traj: Trajectory, order: int, t: np.ndarray) -> np.ndarray:
    """Finite difference of derivative ``order - 1`` at times t, shape (len(t), 2)."""
    samples = traj.flat(t[:, None] + H * _OFFSETS[None, :]).derivative(order - 1)  # (n, 9, 2)
    return np.einsum("j,njk->nk", _STENCIL, samples) / H


TRAJECTORIES = [
    Circle(1.8, 1.0),
    Circle(0.7, -2.5, center=(1.0, -2.0), phase=0.4),
    RampedCircle(1.8, 0.5, 2.5, 30.0),
    RampedCircle(1.2, 2.0, -1.0, 3.0, center=(0.5, 0.5), phase=1.0),
    Lemniscate(2.0, 1.3),
    Lemniscate(1.0, -0.7, center=(-1.0, 3.0), phase=0.2),
]


@pytest.mark.parametrize("traj", TRAJECTORIES, ids=lambda t: type(t).__name__)
def test_derivatives_match_finite_differences(traj: Trajectory) -> None:
    # Times away from the ramp's breakpoints (0 and T_r) so that no stencil straddles one.
    t = np.concatenate([np.linspace(-3.0, -0.1, 7), np.linspace(0.1, 2.8, 11), np.linspace(3.2, 40.0, 9)])
    if isinstance(traj, RampedCircle):
        Tr = traj.ramp_duration
        t = t[(np.abs(t) > 0.05) & (np.abs(t - Tr) > 0.05)]
    flat = traj.flat(t)
    for order in range(1, 5):
        exact = flat.derivative(order)
        scale = max(1.0, float(np.max(np.abs(exact))))
        np.testing.assert_allclose(_fd(traj, order, t), exact, rtol=0, atol=1e-8 * scale, err_msg=f"order {order}")


def test_shapes_and_protocol() -> None:
    for traj in TRAJECTORIES:
        assert isinstance(traj, Trajectory)
        f = traj.flat(0.3)
        assert isinstance(f, FlatOutput)
        assert all(f.derivative(k).shape == (2,) for k in range(5))
        g = traj.flat(np.zeros((3, 4)))
        assert g.as_array().shape == (5, 3, 4, 2)
        np.testing.assert_array_equal(g.pos[1, 2], traj.flat(0.0).pos)


def test_circle_geometry() -> None:
    c = Circle(1.8, 1.3, center=(0.2, -0.4), phase=0.5)
    t = np.linspace(0, 10, 101)
    f = c.flat(t)
    np.testing.assert_allclose(np.hypot(*(f.pos - c.center).T), 1.8, rtol=1e-14)
    np.testing.assert_allclose(np.hypot(*f.d1.T), 1.8 * 1.3, rtol=1e-14)
    np.testing.assert_allclose(f.d2, -(1.3**2) * (f.pos - c.center), rtol=1e-12, atol=1e-14)


def test_ramped_circle_rate_phase_and_breakpoints() -> None:
    rc = RampedCircle(1.5, 0.5, 2.5, 10.0, phase=0.3)
    assert rc.acceleration == pytest.approx(0.2, rel=1e-14)
    np.testing.assert_allclose(rc.rate([-1.0, 0.0, 5.0, 10.0, 20.0]), [0.5, 0.5, 1.5, 2.5, 2.5], rtol=1e-14)
    # Position and velocity continuous at the breakpoints, acceleration jumps tangentially there.
    for tb in (0.0, 10.0):
        eps = 1e-9
        a, b = rc.flat(tb - eps), rc.flat(tb + eps)
        np.testing.assert_allclose(a.pos, b.pos, atol=1e-8)
        np.testing.assert_allclose(a.d1, b.d1, atol=1e-8)
        jump = np.hypot(*(b.d2 - a.d2))
        assert jump == pytest.approx(1.5 * rc.acceleration, rel=1e-6)
    # The phase is the integral of the rate: compare with a trapezoidal quadrature.
    t = np.linspace(0.0, 14.0, 140001)
    w = rc.rate(t)
    phase = 0.3 + np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])
    pos = rc.flat(t).pos
    np.testing.assert_allclose(pos, 1.5 * np.c_[np.cos(phase), np.sin(phase)], atol=1e-6)


def test_ramped_circle_with_equal_rates_is_a_circle() -> None:
    t = np.linspace(-1, 5, 50)
    a = RampedCircle(1.1, 0.8, 0.8, 2.0, phase=0.1).flat(t).as_array()
    b = Circle(1.1, 0.8, phase=0.1).flat(t).as_array()
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def test_lemniscate_shape() -> None:
    lem = Lemniscate(2.0, 1.0)
    t = np.linspace(0, 2 * np.pi, 1001)
    x, y = lem.flat(t).pos.T
    np.testing.assert_allclose(y**2, x**2 * (1 - x**2 / 4.0), atol=1e-12)  # Gerono: a^2 y^2 = x^2 (a^2 - x^2)
    assert np.ptp(x) == pytest.approx(4.0, rel=1e-6) and np.ptp(y) == pytest.approx(2.0, rel=1e-6)


@pytest.mark.parametrize(
    "make",
    [
        lambda: Circle(0.0, 1.0),
        lambda: Circle(-1.0, 1.0),
        lambda: Circle(1.0, float("nan")),
        lambda: Circle(1.0, "fast"),
        lambda: Circle(1.0, 1.0, center=(0.0,)),
        lambda: RampedCircle(1.0, 0.5, 1.0, 0.0),
        lambda: Lemniscate(0.0, 1.0),
    ],
)
def test_invalid_trajectories(make) -> None:
    with pytest.raises(ConfigError):
        make()
