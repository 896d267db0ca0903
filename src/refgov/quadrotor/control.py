"""Nominal controllers of the quadrotor (paper Sec. II.B).

The plant state is ``s = [x, y, v_x, theta, q, v_y, phi, p]`` (m, m/s, rad, rad/s) and the
reference ``v = [v_lon, v_lat]`` (m/s). Every function accepts stacked samples: ``s`` of shape
``(..., 8)`` and ``v`` of shape ``(..., 2)``.

- :func:`velocity_loop_gains`: ``u2 = -K_lon X_lon + k_lon v_lon`` (Eqs. 17, 19) and
  ``u1 = -K_lat X_lat + k_lat v_lat`` (Eqs. 28, 29).
- :func:`torque_commands`: the torques ``tau1, tau2`` undoing the decoupling (11), ``tau3`` from (10).
- :func:`collective_thrust`: ``c`` from Eq. (10).
- :func:`r2`, :func:`r1`, :func:`nominal_reference`: the tracking references (22), (30).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from refgov.quadrotor.parameters import QuadrotorParameters

if TYPE_CHECKING:
    from refgov.trajectories import FlatOutput

__all__ = [
    "velocity_loop_gains",
    "decoupling_terms",
    "torque_commands",
    "collective_thrust",
    "reference_state_gains",
    "reference_feedforward",
    "r2",
    "r1",
    "nominal_reference",
]

# Indices into the plant state s.
IX, IY, IVX, ITHETA, IQ, IVY, IPHI, IP = range(8)


def velocity_loop_gains(params: QuadrotorParameters) -> tuple[np.ndarray, float, np.ndarray, float]:
    """Gains of the two velocity loops.

    Returns
    -------
    K_lon : ndarray, shape (3,)
        ``u2 = -K_lon @ [v_x, theta, q] + k_lon * v_lon`` (Eqs. 17, 19).
    k_lon : float
        ``J_yy k1 / g``.
    K_lat : ndarray, shape (3,)
        ``u1 = -K_lat @ [v_y, phi, p] + k_lat * v_lat`` (Eqs. 28, 29).
    k_lat : float
        ``-J_xx k1 / g``.
    """
    p = params
    A, B = p.A, p.B
    k1, k2, k3 = p.k1, p.k2, p.k3

    def gains(d: float, g: float, J: float, a: float, b: float) -> tuple[np.ndarray, float]:
        # Eq. (17); the lateral loop, Eq. (28), is the same with g -> -g.
        K = -np.array(
            [
                a + J / g * (d**3 - k3 * d**2 + k2 * d - k1),
                J / g * (-(d**2) * g + k3 * d * g - k2 * g),
                b + J * (d - k3),
            ]
        )
        return K, J / g * k1

    K_lon, k_lon = gains(p.d_x, p.g, p.J_yy, A[1, 0], B[1, 1])
    K_lat, k_lat = gains(p.d_y, -p.g, p.J_xx, A[0, 1], B[0, 0])
    return K_lon, k_lon, K_lat, k_lat


def decoupling_terms(params: QuadrotorParameters, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The terms that Eq. (11) moves between ``tau`` and ``u``: ``tau_i = u_i + w_i``.

    Returns
    -------
    w1, w2 : ndarray, shape (...)
        ``w1 = a11 v_x + b12 q + a13 (theta v_x - phi v_y)``,
        ``w2 = a22 v_y + b21 p + a23 (theta v_x - phi v_y)``, N m.
    """
    s = np.asarray(s, dtype=float)
    A, B = params.A, params.B
    vx, th, q, vy, ph, pr = s[..., IVX], s[..., ITHETA], s[..., IQ], s[..., IVY], s[..., IPHI], s[..., IP]
    cross = th * vx - ph * vy
    w1 = A[0, 0] * vx + B[0, 1] * q + A[0, 2] * cross
    w2 = A[1, 1] * vy + B[1, 0] * pr + A[1, 2] * cross
    return w1, w2


def torque_commands(
    params: QuadrotorParameters, s: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body torques commanded by the nominal controllers.

    Parameters
    ----------
    params : QuadrotorParameters
    s : ndarray, shape (..., 8)
        Plant state.
    v : ndarray, shape (..., 2)
        Applied reference ``[v_lon, v_lat]``, m/s.

    Returns
    -------
    tau1, tau2, tau3 : ndarray, shape (...)
        Roll, pitch and yaw torques, N m: ``u1`` from (29), ``u2`` from (19), mapped back by (11);
        ``tau3`` holds the yaw at 0, Eq. (10).
    """
    s = np.asarray(s, dtype=float)
    v = np.asarray(v, dtype=float)
    K_lon, k_lon, K_lat, k_lat = velocity_loop_gains(params)
    u2 = -(s[..., [IVX, ITHETA, IQ]] @ K_lon) + k_lon * v[..., 0]  # Eq. (19)
    u1 = -(s[..., [IVY, IPHI, IP]] @ K_lat) + k_lat * v[..., 1]  # Eq. (29)
    w1, w2 = decoupling_terms(params, s)  # Eq. (11)
    A = params.A
    vx, th, vy, ph = s[..., IVX], s[..., ITHETA], s[..., IVY], s[..., IPHI]
    tau3 = A[2, 0] * vx + A[2, 1] * vy + A[2, 2] * (th * vx - ph * vy)  # Eq. (10)
    return u1 + w1, u2 + w2, tau3


def collective_thrust(params: QuadrotorParameters, s: np.ndarray) -> np.ndarray:
    """Mass-normalised collective thrust holding the altitude, Eq. (10), m/s^2.

    ``c = g - d_x theta v_x + d_y phi v_y``.
    """
    s = np.asarray(s, dtype=float)
    return params.g - params.d_x * s[..., ITHETA] * s[..., IVX] + params.d_y * s[..., IPHI] * s[..., IVY]


def reference_state_gains(params: QuadrotorParameters) -> np.ndarray:
    """The state part of ``[r2, r1]`` (Eqs. 22, 30): ``[r2, r1] = G s + feedforward``.

    Returns
    -------
    ndarray, shape (2, 8)
    """
    p = params
    k1, k2, k3, kp = p.k1, p.k2, p.k3, p.k_p
    G = np.zeros((2, 8))
    for row, (ipos, ivel, iang, irate, d, g) in enumerate(
        ((IX, IVX, ITHETA, IQ, p.d_x, p.g), (IY, IVY, IPHI, IP, p.d_y, -p.g))
    ):
        G[row, ipos] = -k1 * kp
        G[row, ivel] = -k2 * kp + k3 * kp * d - kp * d**2
        G[row, iang] = -k3 * kp * g + kp * g * d
        G[row, irate] = -kp * g
    return G


def reference_feedforward(params: QuadrotorParameters, flat: FlatOutput) -> np.ndarray:
    """The trajectory part of ``[r2, r1]`` (Eqs. 22, 30).

    Parameters
    ----------
    params : QuadrotorParameters
    flat : FlatOutput
        ``x_c, y_c`` and their derivatives up to the 4th, each of shape (..., 2).

    Returns
    -------
    ndarray, shape (..., 2)
        ``k1 kp c + (k1 + k2 kp) c' + (k2 + kp k3) c'' + (kp + k3) c''' + c''''`` for c = x_c, y_c.
    """
    k1, k2, k3, kp = params.k1, params.k2, params.k3, params.k_p
    return (
        k1 * kp * np.asarray(flat.pos)
        + (k1 + k2 * kp) * np.asarray(flat.d1)
        + (k2 + kp * k3) * np.asarray(flat.d2)
        + (kp + k3) * np.asarray(flat.d3)
        + np.asarray(flat.d4)
    )


def r2(params: QuadrotorParameters, s: np.ndarray, flat: FlatOutput) -> np.ndarray:
    """Longitudinal tracking reference ``r2``, Eq. (22), m/s^4 scale (``k1 v_lon = r2``).

    Parameters
    ----------
    params : QuadrotorParameters
    s : ndarray, shape (..., 8)
    flat : FlatOutput
        Trajectory sample(s) broadcastable with ``s[..., 0]``.

    Returns
    -------
    ndarray, shape (...)
    """
    s = np.asarray(s, dtype=float)
    return s @ reference_state_gains(params)[0] + reference_feedforward(params, flat)[..., 0]


def r1(params: QuadrotorParameters, s: np.ndarray, flat: FlatOutput) -> np.ndarray:
    """Lateral tracking reference ``r1``, Eq. (30) (``k1 v_lat = r1``). Shapes as :func:`r2`."""
    s = np.asarray(s, dtype=float)
    return s @ reference_state_gains(params)[1] + reference_feedforward(params, flat)[..., 1]


def nominal_reference(params: QuadrotorParameters, s: np.ndarray, flat: FlatOutput) -> np.ndarray:
    """Nominal (ungoverned) reference ``[v_lon_nom, v_lat_nom] = [r2, r1] / k1``, m/s.

    Returns
    -------
    ndarray, shape (..., 2)
    """
    s = np.asarray(s, dtype=float)
    return (s @ reference_state_gains(params).T + reference_feedforward(params, flat)) / params.k1
