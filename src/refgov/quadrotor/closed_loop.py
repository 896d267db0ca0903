"""The pre-stabilised closed loop (Eqs. 20, 31, 35) and the governor's design model (Eqs. 36-38).

With the commanded torques of :func:`refgov.quadrotor.control.wrench_polynomial` in the rotational
equations (8)-(9), ``J q' = tau2 - (aerodynamic torque)``: the decoupling (11) cancels the
quadratic and cross-axis terms, so the closed loop is linear, ``s' = F s + G v``. The matrices
are computed here from the two polynomials (never typed a second time), and the cancellation is
checked: a controller whose decoupling did not cancel the aerodynamic coupling raises.
"""

from __future__ import annotations

import numpy as np

from refgov.base.errors import RefgovError
from refgov.quadrotor.control import wrench_polynomial
from refgov.quadrotor.model import (
    LAT,
    LON,
    MONOMIALS,
    Z_LAT,
    Z_LON,
    aerodynamic_torque_polynomial,
    term,
)
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.core.systems import zoh_discretise

__all__ = [
    "LAG_INDEX",
    "augmented_generator",
    "closed_loop_matrices",
    "lagged_closed_loop_matrices",
    "design_system",
    "discretise_closed_loop",
    "plant_closed_loop",
]

# Plant-state position of each design-state coordinate of X_lon, X_lat (z_j -> s_i).
_Z_TO_S = dict(zip(Z_LON + Z_LAT, LON + LAT))


def plant_closed_loop(params: QuadrotorParameters) -> tuple[np.ndarray, np.ndarray]:
    """Continuous closed loop of the full plant state: ``s' = F s + G v``.

    Eqs. (2)-(7) for the positions, velocities and angles; for the rates, Eqs. (8)-(9) with the
    commanded torques: ``J_yy q' = tau2(z) - (pitch aerodynamic torque)(z)`` and likewise for
    ``p``, whose difference is linear (Eqs. 20, 31 with the position integrators 37).

    Returns
    -------
    F : ndarray, shape (8, 8)
    G : ndarray, shape (8, 2)

    Raises
    ------
    RefgovError
        If the torques leave a constant, quadratic or cross-axis term in a rate equation (the
        decoupling of Eq. 11 does not cancel the aerodynamic coupling).
    """
    p = params
    F = np.zeros((8, 8))
    G = np.zeros((8, 2))
    F[0, LON[0]] = 1.0  # (2)
    F[1, LAT[0]] = 1.0  # (3)
    F[LON[0], LON[0]], F[LON[0], LON[1]] = -p.d_x, p.g  # (4)
    F[LAT[0], LAT[0]], F[LAT[0], LAT[1]] = -p.d_y, -p.g  # (5)
    F[LON[1], LON[2]] = 1.0  # (7)
    F[LAT[1], LAT[2]] = 1.0  # (6)
    W = wrench_polynomial(p).coefficients
    aero = aerodynamic_torque_polynomial(p).coefficients
    for wrench_row, aero_row, rate, inertia, own, reference in (
        (2, 1, LON[2], p.J_yy, Z_LON, 3),  # pitch, Eq. (9)
        (1, 0, LAT[2], p.J_xx, Z_LAT, 7),  # roll, Eq. (8)
    ):
        net = (W[wrench_row] - aero[aero_row]) * (1.0 / inertia)
        allowed = np.zeros(MONOMIALS.shape[0], dtype=bool)
        allowed[[term(j) for j in own + (reference,)]] = True
        if np.any(net[~allowed] != 0.0):
            raise RefgovError(
                "the commanded torques do not cancel the aerodynamic coupling (Eq. 11): the "
                f"closed loop of state {rate} keeps terms {np.flatnonzero(~allowed & (net != 0.0))}"
            )
        for j in own:
            F[rate, _Z_TO_S[j]] = net[term(j)]
        G[rate, 0 if reference == 3 else 1] = net[term(reference)]
    return F, G


def closed_loop_matrices(
    params: QuadrotorParameters,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pre-stabilised velocity loops, Eqs. (20) and (31): blocks of :func:`plant_closed_loop`.

    Returns
    -------
    A_lon : ndarray, shape (3, 3)
    B_lon : ndarray, shape (3, 1)
        ``X_lon' = A_lon X_lon + B_lon v_lon``, ``X_lon = [v_x, theta, q]``.
    A_lat : ndarray, shape (3, 3)
    B_lat : ndarray, shape (3, 1)
        ``X_lat' = A_lat X_lat + B_lat v_lat``, ``X_lat = [v_y, phi, p]``.
    """
    F, G = plant_closed_loop(params)
    return (
        F[np.ix_(LON, LON)],
        G[list(LON), :1],
        F[np.ix_(LAT, LAT)],
        G[list(LAT), 1:],
    )


def augmented_generator(params: QuadrotorParameters) -> np.ndarray:
    """Generator of ``[s; v]`` with ``v`` held: ``[[F, G], [0, 0]]``, shape (10, 10).

    ``expm(augmented_generator(p) * t)`` maps ``[s(0); v]`` to ``[s(t); v]`` exactly.
    """
    F, G = plant_closed_loop(params)
    M = np.zeros((10, 10))
    M[:8, :8] = F
    M[:8, 8:] = G
    return M


def discretise_closed_loop(
    params: QuadrotorParameters, dt: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of (20) and (31) over ``dt`` (default ``Ts``).

    Returns
    -------
    Ad_lon, Bd_lon, Ad_lat, Bd_lat : ndarray
        Shapes (3, 3), (3, 1), (3, 3), (3, 1): ``X(k+1) = Ad X(k) + Bd v(k)``.
    """
    h = params.Ts if dt is None else float(dt)
    A_lon, B_lon, A_lat, B_lat = closed_loop_matrices(params)
    Ad_lon, Bd_lon = zoh_discretise(A_lon, B_lon, h)
    Ad_lat, Bd_lat = zoh_discretise(A_lat, B_lat, h)
    return Ad_lon, Bd_lon, Ad_lat, Bd_lat


#: Positions of the lag states ``a_lon``, ``a_lat`` in a lagged design state (after the paper's 8).
LAG_INDEX: tuple[int, int] = (8, 9)


def lagged_closed_loop_matrices(
    params: QuadrotorParameters, motor_lag: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The velocity loops (20), (31) with first-order motors: ``X = [v, theta, q, a]``.

    The angular acceleration is the lag state ``a`` (``q' = a``), which follows the torque law
    of Eqs. (19), (29) with the motors' time constant: ``a' = (u(X, v) - a) / tau_m``, ``u`` the
    law's ``q'`` row of :func:`closed_loop_matrices`. Identical first-order lags on the four
    rotors commute with the (constant, linear) mixer, so the collective and the three torques
    lag alike and one state per axis carries the pitch (roll) channel.

    Parameters
    ----------
    params : QuadrotorParameters
    motor_lag : float
        ``tau_m``, s (> 0).

    Returns
    -------
    A_lon, B_lon, A_lat, B_lat : ndarray
        Shapes (4, 4), (4, 1), (4, 4), (4, 1).
    """
    tau = float(motor_lag)
    if not (tau > 0.0 and np.isfinite(tau)):
        raise RefgovError(f"the motor lag must be a positive time constant, got {motor_lag!r}")
    A_lon, B_lon, A_lat, B_lat = closed_loop_matrices(params)
    out = []
    for A, B in ((A_lon, B_lon), (A_lat, B_lat)):
        A4 = np.zeros((4, 4))
        A4[:2, :3] = A[:2]
        A4[2, 3] = 1.0
        A4[3, :3] = A[2] / tau
        A4[3, 3] = -1.0 / tau
        B4 = np.zeros((4, 1))
        B4[3, 0] = B[2, 0] / tau
        out += [A4, B4]
    return out[0], out[1], out[2], out[3]


def design_system(params: QuadrotorParameters, motor_lag: float | None = None) -> np.ndarray:
    """The discrete 8-state design model ``z(k+1) = A_z z(k)`` of the governor.

    ``z = [v_x, theta, q, v_lon, v_y, phi, p, v_lat]``: each closed loop discretised exactly over
    ``Ts`` with ``v`` held (ZOH, Eq. 35), and the fallback reference
    ``v(k+1) = decay_factor * v(k)`` (Eq. 36, see :attr:`QuadrotorParameters.decay_factor`).
    With ``motor_lag`` (``tau_m``, s) the loops are :func:`lagged_closed_loop_matrices` and the
    state gains the lag states at :data:`LAG_INDEX`: ``z = [..., v_lat, a_lon, a_lat]`` (10).

    Returns
    -------
    ndarray, shape (8, 8), or (10, 10) with a motor lag
    """
    if motor_lag is None:
        Ad_lon, Bd_lon, Ad_lat, Bd_lat = discretise_closed_loop(params)
        axes = ((list(Z_LON), Ad_lon, Bd_lon, 3), (list(Z_LAT), Ad_lat, Bd_lat, 7))
        n = 8
    else:
        A_lon, B_lon, A_lat, B_lat = lagged_closed_loop_matrices(params, motor_lag)
        axes = ((list(Z_LON) + [LAG_INDEX[0]], *zoh_discretise(A_lon, B_lon, params.Ts), 3),
                (list(Z_LAT) + [LAG_INDEX[1]], *zoh_discretise(A_lat, B_lat, params.Ts), 7))
        n = 10
    Az = np.zeros((n, n))
    for idx, Ad, Bd, iv in axes:
        Az[np.ix_(idx, idx)] = Ad
        Az[idx, iv] = Bd[:, 0]
        Az[iv, iv] = params.decay_factor
    return Az
