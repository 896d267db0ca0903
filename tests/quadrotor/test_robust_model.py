"""The robust design's held model (refgov.quadrotor.robust_model) against the sampled loop written
out from the paper's loops: per axis the torque law computed at the inner samples and held, the
kinematics (and a motor lag's own decay) continuous, integrated hold by hold."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from refgov.quadrotor.closed_loop import LAG_INDEX, closed_loop_matrices, design_system
from refgov.quadrotor.model import Z_LAT, Z_LON
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust_model import intra_sample_map, sampled_design_system

PARAMS = QuadrotorParameters()
TAU_M = 0.005


def _axis_rhs(A: np.ndarray, B: np.ndarray, lag: float | None):  # noqa: ANN202
    """``X' = f(X, X_j, v)`` of one axis: Eqs. (20), (31) with the law's row (``q' = A[2] X + B[2] v``)
    evaluated at the hold's start; with a lag, ``q' = a`` and ``a' = (law(X_j) - a) / tau_m``."""
    def rhs(X: np.ndarray, Xj: np.ndarray, v: float) -> np.ndarray:
        law = A[2] @ Xj[:3] + B[2, 0] * v
        out = np.empty_like(X)
        out[:2] = A[:2] @ X[:3]
        if lag is None:
            out[2] = law
        else:
            out[2] = X[3]
            out[3] = (law - X[3]) / lag
        return out
    return rhs


def _simulate(z0: np.ndarray, tau: float, period: float, lag: float | None) -> np.ndarray:
    A_lon, B_lon, A_lat, B_lat = closed_loop_matrices(PARAMS)
    z = z0.copy()
    for idx, A, B, iv in ((Z_LON, A_lon, B_lon, 3), (Z_LAT, A_lat, B_lat, 7)):
        rows = list(idx) + ([] if lag is None else [LAG_INDEX[0] if iv == 3 else LAG_INDEX[1]])
        rhs = _axis_rhs(A, B, lag)
        X, t, v = z0[rows].copy(), 0.0, z0[iv]
        while t < tau - 1e-15:
            end, Xj = min(tau, t + period), X.copy()
            X = solve_ivp(lambda _s, Y: rhs(Y, Xj, v), (t, end), X, rtol=1e-12, atol=1e-13).y[:, -1]
            t = end
        z[rows] = X
    return z


@pytest.mark.parametrize("lag", [None, TAU_M])
@pytest.mark.parametrize("period, tau", [(1e-3, 0.01), (1e-3, 0.0037), (2.5e-4, 0.01)])
def test_the_held_map_is_the_sampled_loop_written_out(lag: float | None, period: float, tau: float) -> None:
    rng = np.random.default_rng(13)
    n = 8 if lag is None else 10
    M = intra_sample_map(PARAMS, tau, lag, period)
    for _ in range(3):
        z0 = rng.standard_normal(n) * np.r_[1.0, 0.2, 1.0, 1.0, 1.0, 0.2, 1.0, 1.0, [20.0] * (n - 8)]
        np.testing.assert_allclose(M @ z0, _simulate(z0, tau, period, lag), rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("lag", [None, TAU_M])
def test_the_held_design_system_has_the_fallback_and_tends_to_the_continuous_one(lag: float | None) -> None:
    A = sampled_design_system(PARAMS, lag, 1e-3)
    cont = design_system(PARAMS, lag)
    for iv in (3, 7):
        assert A[iv, iv] == PARAMS.decay_factor and np.count_nonzero(A[iv]) == 1
    # 1 kHz holds differ from the continuous loop by far more than rounding, 1 MHz ones do not.
    assert np.max(np.abs(A - cont)) > 1e-4
    np.testing.assert_allclose(sampled_design_system(PARAMS, lag, 1e-6), cont, rtol=1e-3, atol=1e-5)
