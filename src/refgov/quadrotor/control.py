"""Nominal controllers of the quadrotor (paper Sec. II-B), written once as polynomials.

The plant state is ``s = [x, y, v_x, theta, q, v_y, phi, p]`` (m, m/s, rad, rad/s) and the
reference ``v = [v_lon, v_lat]`` (m/s). Every function accepts stacked samples: ``s`` of shape
``(..., 8)`` and ``v`` of shape ``(..., 2)``.

- :func:`velocity_loop_gains`: ``u2 = -K_lon X_lon + k_lon v_lon`` (Eqs. 17, 19) and
  ``u1 = -K_lat X_lat + k_lat v_lat`` (Eqs. 28, 29).
- :func:`wrench_polynomial`: the commanded ``[m c, tau1, tau2, tau3]`` as polynomials over the
  design state -- ``c`` from Eq. (10), the torques from Eqs. (11), (19), (29) and (10). This is the
  only place these equations are written: the torque commands, the rotor-thrust constraints of
  Eq. (34), the closed loop of the design model and the inner loop of the nonlinear plants all
  evaluate it.
- :func:`torque_commands`, :func:`collective_thrust`: the polynomial evaluated at ``(s, v)``.
- :func:`r2`, :func:`r1`, :func:`nominal_reference`: the tracking references (22), (30).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from refgov.core.polynomials import Polynomial
from refgov.quadrotor.model import (
    CONSTANT,
    MONOMIALS,
    PHI_VY,
    THETA_VX,
    Z_LAT,
    Z_LON,
    aerodynamic_torque_polynomial,
    design_state,
    term,
)
from refgov.quadrotor.parameters import QuadrotorParameters

if TYPE_CHECKING:
    from refgov.quadrotor.flat_output import FlatOutput

__all__ = [
    "velocity_loop_gains",
    "wrench_polynomial",
    "own_axis_damping",
    "torque_commands",
    "collective_thrust",
    "wind_collective_term",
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


def own_axis_damping(params: QuadrotorParameters) -> np.ndarray:
    """The aerodynamic terms that stay in each axis's loop: ``a12 v_y + b11 p`` (roll) and
    ``a21 v_x + b22 q`` (pitch), as coefficient rows over :data:`MONOMIALS` (shape (2, 11)).

    The decoupling (11) cancels every other aerodynamic term of Eqs. (8)-(9); these two are the
    ``a`` and ``b`` that enter the gains of Eqs. (17) and (28).
    """
    A, B = params.A, params.B
    own = np.zeros((2, MONOMIALS.shape[0]))
    own[0, term(Z_LAT[0])] = A[0, 1]
    own[0, term(Z_LAT[2])] = B[0, 0]
    own[1, term(Z_LON[0])] = A[1, 0]
    own[1, term(Z_LON[2])] = B[1, 1]
    return own


def wrench_polynomial(params: QuadrotorParameters) -> Polynomial:
    """The commanded wrench ``[m c, tau1, tau2, tau3]`` as polynomials over the design state.

    - ``m c = m g - m d_x theta v_x + m d_y phi v_y`` (Eq. 10, altitude held);
    - ``tau1 = u1 + a11 v_x + b12 q + a13 (theta v_x - phi v_y)``, ``u1`` from Eq. (29), and
      ``tau2 = u2 + a22 v_y + b21 p + a23 (theta v_x - phi v_y)``, ``u2`` from Eq. (19): the
      decoupling (11), i.e. ``u + aerodynamic torque - own-axis terms``;
    - ``tau3 = a31 v_x + a32 v_y + a33 (theta v_x - phi v_y)`` (Eq. 10, yaw held).

    Returns
    -------
    Polynomial
        Four outputs over :data:`MONOMIALS` (N, N m), with ``z = [v_x, theta, q, v_lon, v_y,
        phi, p, v_lat]``.
    """
    p = params
    K_lon, k_lon, K_lat, k_lat = velocity_loop_gains(p)
    aero = aerodynamic_torque_polynomial(p).coefficients
    decoupling = aero[:2] - own_axis_damping(p)  # Eq. (11): what tau adds to u
    C = np.zeros((4, MONOMIALS.shape[0]))
    C[0, CONSTANT] = p.m * p.g
    C[0, THETA_VX] = -p.m * p.d_x
    C[0, PHI_VY] = p.m * p.d_y
    C[1, [term(i) for i in Z_LAT]] = -K_lat  # u1, Eq. (29)
    C[1, term(7)] = k_lat
    C[2, [term(i) for i in Z_LON]] = -K_lon  # u2, Eq. (19)
    C[2, term(3)] = k_lon
    C[1:3] += decoupling
    C[3] = aero[2]
    return Polynomial(C, MONOMIALS)


def torque_commands(
    params: QuadrotorParameters, s: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body torques commanded by the nominal controllers, :func:`wrench_polynomial` at ``(s, v)``.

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
        Roll, pitch and yaw torques, N m.
    """
    W = wrench_polynomial(params)(design_state(s, v))
    return W[..., 1], W[..., 2], W[..., 3]


def collective_thrust(params: QuadrotorParameters, s: np.ndarray, wind: np.ndarray | None = None) -> np.ndarray:
    """Mass-normalised collective thrust holding the altitude, Eq. (10), m/s^2.

    ``c = g - d_x theta v_x + d_y phi v_y`` (:func:`wrench_polynomial`'s first output over m);
    in a wind ``(w_x, w_y)`` (..., 2) the drag of Eq. (10) acts on the air-relative velocity, and
    :func:`wind_collective_term` is added.
    """
    s = np.asarray(s, dtype=float)
    W = wrench_polynomial(params)(design_state(s, np.zeros(s.shape[:-1] + (2,))))
    c = W[..., 0] / params.m
    return c if wind is None else c + wind_collective_term(params, s, wind) / params.m


def wind_collective_term(params: QuadrotorParameters, s: np.ndarray, wind: np.ndarray) -> np.ndarray:
    """What a wind adds to ``m c`` when the altitude is held, N: ``m (d_x theta w_x - d_y phi w_y)``.

    Eq. (10) with the air-relative velocity, ``c = g - d_x theta (v_x - w_x) + d_y phi (v_y -
    w_y)``, minus its still-air value. Shapes: ``s`` (..., 8), ``wind`` (..., 2).
    """
    s = np.asarray(s, dtype=float)
    w = np.asarray(wind, dtype=float)
    p = params
    return p.m * (p.d_x * s[..., ITHETA] * w[..., 0] - p.d_y * s[..., IPHI] * w[..., 1])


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
