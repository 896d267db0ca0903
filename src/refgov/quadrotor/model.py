"""The simplified quadrotor model (Eqs. 2-9), its closed loops (20), (31) and the design model.

State conventions (docs/architecture.md):

- plant state ``s = [x, y, v_x, theta, q, v_y, phi, p]`` (m, m, m/s, rad, rad/s, m/s, rad, rad/s);
- reference ``v = [v_lon, v_lat]`` (m/s);
- design state ``z = [v_x, theta, q, v_lon, v_y, phi, p, v_lat]`` (``[X_lon, v_lon, X_lat, v_lat]``).

With the controllers of :mod:`refgov.quadrotor.control` the quadratic terms of Eqs. (8)-(9) cancel
through the decoupling (11), so the closed loop is linear: ``s' = F s + G v``.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from refgov.quadrotor.control import velocity_loop_gains
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = [
    "closed_loop_matrices",
    "simplified_model_rhs",
    "open_loop_axis_matrices",
    "discretise_closed_loop",
    "design_system",
    "plant_closed_loop",
    "augmented_generator",
    "design_state",
    "plant_state",
    "LON",
    "LAT",
    "Z_LON",
    "Z_LAT",
]

#: Indices of X_lon = [v_x, theta, q] and X_lat = [v_y, phi, p] in the plant state s.
LON: tuple[int, int, int] = (2, 3, 4)
LAT: tuple[int, int, int] = (5, 6, 7)
#: Indices of X_lon and X_lat in the design state z; the references are z[3] and z[7].
Z_LON: tuple[int, int, int] = (0, 1, 2)
Z_LAT: tuple[int, int, int] = (4, 5, 6)


def open_loop_axis_matrices(
    params: QuadrotorParameters,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The decoupled open-loop systems (12), (13) in the inputs ``u2``, ``u1`` of Eq. (11).

    Returns
    -------
    A_lon, b_lon, A_lat, b_lat : ndarray
        ``X_lon' = A_lon X_lon + b_lon u2`` and ``X_lat' = A_lat X_lat + b_lat u1``
        (shapes (3, 3) and (3,)).
    """
    p = params
    A, B = p.A, p.B
    A_lon = np.array([[-p.d_x, p.g, 0.0], [0.0, 0.0, 1.0], [-A[1, 0] / p.J_yy, 0.0, -B[1, 1] / p.J_yy]])
    b_lon = np.array([0.0, 0.0, 1.0 / p.J_yy])
    A_lat = np.array([[-p.d_y, -p.g, 0.0], [0.0, 0.0, 1.0], [-A[0, 1] / p.J_xx, 0.0, -B[0, 0] / p.J_xx]])
    b_lat = np.array([0.0, 0.0, 1.0 / p.J_xx])
    return A_lon, b_lon, A_lat, b_lat


def closed_loop_matrices(
    params: QuadrotorParameters,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pre-stabilised velocity loops, Eqs. (20) and (31).

    The controllers (19) and (29) applied to the decoupled systems (12) and (13).

    Returns
    -------
    A_lon : ndarray, shape (3, 3)
    B_lon : ndarray, shape (3, 1)
        ``X_lon' = A_lon X_lon + B_lon v_lon``, ``X_lon = [v_x, theta, q]``.
    A_lat : ndarray, shape (3, 3)
    B_lat : ndarray, shape (3, 1)
        ``X_lat' = A_lat X_lat + B_lat v_lat``, ``X_lat = [v_y, phi, p]``.
    """
    Aol_lon, b_lon, Aol_lat, b_lat = open_loop_axis_matrices(params)
    K_lon, k_lon, K_lat, k_lat = velocity_loop_gains(params)
    A_lon = Aol_lon - np.outer(b_lon, K_lon)
    A_lat = Aol_lat - np.outer(b_lat, K_lat)
    return A_lon, (b_lon * k_lon)[:, None], A_lat, (b_lat * k_lat)[:, None]


def simplified_model_rhs(params: QuadrotorParameters, s: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Open-loop simplified model, Eqs. (2)-(9), with general ``A`` and ``B``.

    Parameters
    ----------
    params : QuadrotorParameters
    s : ndarray, shape (..., 8)
        Plant state ``[x, y, v_x, theta, q, v_y, phi, p]``.
    tau : ndarray, shape (..., 2) or (..., 3)
        Body torques ``[tau1, tau2(, tau3)]``, N m; ``tau3`` does not enter (yaw held, Eq. 10).

    Returns
    -------
    ndarray, shape (..., 8)
        ``ds/dt``.
    """
    p = params
    s = np.asarray(s, dtype=float)
    tau = np.asarray(tau, dtype=float)
    A, B = p.A, p.B
    vx, th, q, vy, ph, pr = (s[..., i] for i in (2, 3, 4, 5, 6, 7))
    cross = th * vx - ph * vy
    out = np.empty(np.broadcast_shapes(s.shape, tau.shape[:-1] + (8,)))
    out[..., 0] = vx  # (2)
    out[..., 1] = vy  # (3)
    out[..., 2] = p.g * th - p.d_x * vx  # (4)
    out[..., 3] = q  # (7)
    out[..., 4] = (  # (9)
        tau[..., 1] - A[1, 0] * vx - A[1, 1] * vy - B[1, 0] * pr - A[1, 2] * cross - B[1, 1] * q
    ) / p.J_yy
    out[..., 5] = -p.g * ph - p.d_y * vy  # (5)
    out[..., 6] = pr  # (6)
    out[..., 7] = (  # (8)
        tau[..., 0] - A[0, 0] * vx - A[0, 1] * vy - A[0, 2] * cross - B[0, 0] * pr - B[0, 1] * q
    ) / p.J_xx
    return out


def plant_closed_loop(params: QuadrotorParameters) -> tuple[np.ndarray, np.ndarray]:
    """Continuous closed loop of the full plant state: ``s' = F s + G v``.

    Eqs. (20), (31) with the position integrators (2), (3), (37).

    Returns
    -------
    F : ndarray, shape (8, 8)
    G : ndarray, shape (8, 2)
    """
    A_lon, B_lon, A_lat, B_lat = closed_loop_matrices(params)
    F = np.zeros((8, 8))
    G = np.zeros((8, 2))
    F[0, LON[0]] = 1.0
    F[1, LAT[0]] = 1.0
    F[np.ix_(LON, LON)] = A_lon
    F[np.ix_(LAT, LAT)] = A_lat
    G[list(LON), 0] = B_lon[:, 0]
    G[list(LAT), 1] = B_lat[:, 0]
    return F, G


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
    out = []
    for A, B in (closed_loop_matrices(params)[:2], closed_loop_matrices(params)[2:]):
        M = np.zeros((4, 4))
        M[:3, :3] = A
        M[:3, 3:] = B
        E = expm(M * h)
        out += [E[:3, :3], E[:3, 3:]]
    return out[0], out[1], out[2], out[3]


def design_system(params: QuadrotorParameters) -> np.ndarray:
    """The discrete 8-state design model ``z(k+1) = A_z z(k)`` of the governor.

    ``z = [v_x, theta, q, v_lon, v_y, phi, p, v_lat]``: each closed loop discretised exactly over
    ``Ts`` with ``v`` held (ZOH), and the fallback reference ``v(k+1) = decay_factor * v(k)``
    (Eq. 36, see :attr:`QuadrotorParameters.decay_factor`).

    Returns
    -------
    ndarray, shape (8, 8)
    """
    Ad_lon, Bd_lon, Ad_lat, Bd_lat = discretise_closed_loop(params)
    Az = np.zeros((8, 8))
    for (i0, i1, i2), Ad, Bd, iv in ((Z_LON, Ad_lon, Bd_lon, 3), (Z_LAT, Ad_lat, Bd_lat, 7)):
        idx = [i0, i1, i2]
        Az[np.ix_(idx, idx)] = Ad
        Az[idx, iv] = Bd[:, 0]
        Az[iv, iv] = params.decay_factor
    return Az


def design_state(s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Map plant state(s) ``s (..., 8)`` and reference(s) ``v (..., 2)`` to ``z (..., 8)``."""
    s = np.asarray(s, dtype=float)
    v = np.asarray(v, dtype=float)
    shape = np.broadcast_shapes(s.shape[:-1], v.shape[:-1])
    z = np.empty(shape + (8,))
    z[..., list(Z_LON)] = s[..., list(LON)]
    z[..., 3] = v[..., 0]
    z[..., list(Z_LAT)] = s[..., list(LAT)]
    z[..., 7] = v[..., 1]
    return z


def plant_state(z: np.ndarray, xy: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`design_state`: ``z (..., 8)`` to ``(s (..., 8), v (..., 2))``.

    Parameters
    ----------
    z : ndarray, shape (..., 8)
    xy : ndarray, shape (..., 2), optional
        Position ``[x, y]``, m (default 0: thrusts and angles do not depend on position).
    """
    z = np.asarray(z, dtype=float)
    s = np.zeros(z.shape)
    if xy is not None:
        s[..., :2] = xy
    s[..., list(LON)] = z[..., list(Z_LON)]
    s[..., list(LAT)] = z[..., list(Z_LAT)]
    return s, z[..., [3, 7]].copy()
