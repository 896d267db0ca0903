"""Feedforward references r2 (22), r1 (30) against their definition (21) via (14), (23)-(25)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from refgov.quadrotor.control import nominal_reference, r1, r2, torque_commands
from refgov.quadrotor.model import simplified_model_rhs
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.flight.simulation import simulate
from refgov.quadrotor.trajectories import Circle, Lemniscate


def _independent_r(p: QuadrotorParameters, s: np.ndarray, v: np.ndarray, flat, axis: int) -> np.ndarray:
    """k1 v^d + k2 v^(1)d + k3 v^(2)d + v^(3)d (Eq. 21) from Eqs. (14), (23)-(25).

    The position derivatives come from the open-loop model (2)-(9): x' = v_x, x'' = v_x',
    x''' = d/dt(g theta - d v_x) = g theta' - d v_x' (and the lateral analogue with -g).
    """
    tau = np.stack(torque_commands(p, s, v), axis=-1)
    ds = simplified_model_rhs(p, s, tau)
    ipos, ivel, iang = (0, 2, 3) if axis == 0 else (1, 5, 6)
    g, d = (p.g, p.d_x) if axis == 0 else (-p.g, p.d_y)
    x1 = ds[:, ipos]
    x2 = ds[:, ivel]
    x3 = g * ds[:, iang] - d * ds[:, ivel]
    c = [flat.derivative(k)[:, axis] for k in range(5)]
    kp = p.k_p
    vd = -kp * (s[:, ipos] - c[0]) + c[1]  # (14)
    vd1 = -kp * (x1 - c[1]) + c[2]  # (23)
    vd2 = -kp * (x2 - c[2]) + c[3]  # (24)
    vd3 = -kp * (x3 - c[3]) + c[4]  # (25)
    return p.k1 * vd + p.k2 * vd1 + p.k3 * vd2 + vd3


@pytest.mark.parametrize("traj", [Circle(1.8, 1.0), Lemniscate(2.0, 0.8, center=(0.3, -0.2))])
def test_r2_r1_equal_their_definition_along_a_run(traj, make_params) -> None:
    rng = np.random.default_rng(7)
    for p in (QuadrotorParameters(), make_params(rng, aero_scale=0.05)):
        s0 = np.zeros(8)
        s0[:2] = traj.flat(0.0).pos + [2.0, 2.0]
        res = simulate(p, traj, s0, 3.0)
        flat = traj.flat(res.t)
        for axis, fn in ((0, r2), (1, r1)):
            got = fn(p, res.s, flat)
            want = _independent_r(p, res.s, res.v, flat, axis)
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * p.k1)
        np.testing.assert_allclose(
            nominal_reference(p, res.s, flat), np.stack([r2(p, res.s, flat), r1(p, res.s, flat)], -1) / p.k1,
            rtol=1e-13, atol=1e-13,
        )
        np.testing.assert_allclose(res.v_nom, nominal_reference(p, res.s, flat), rtol=1e-12, atol=1e-12)


def test_continuous_tracking_converges_like_the_error_polynomial() -> None:
    """With v = [r2, r1] / k1 applied continuously, x - x_c obeys the 4th-order polynomial after
    Eq. (27) = (s + k_p)(s^3 + k3 s^2 + k2 s + k1): the error decays like exp(-k_p t)."""
    p = QuadrotorParameters()
    traj = Circle(1.8, 1.0)

    def rhs(t: float, s: np.ndarray) -> np.ndarray:
        v = nominal_reference(p, s, traj.flat(t))
        return simplified_model_rhs(p, s, np.stack(torque_commands(p, s, v)))

    s0 = np.zeros(8)
    s0[:2] = traj.flat(0.0).pos + [0.5, 0.5]
    T = 8.0
    sol = solve_ivp(rhs, (0.0, T), s0, method="DOP853", rtol=1e-10, atol=1e-12)
    err = np.hypot(*(sol.y[:2, -1] - traj.flat(T).pos))
    # The slowest mode is exp(-k_p t); allow a factor 10 over the initial offset for the transient.
    assert err < 10 * np.hypot(0.5, 0.5) * np.exp(-p.k_p * T)
    assert err < 1e-5
