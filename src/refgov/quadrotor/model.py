"""The simplified quadrotor model of the paper (Sec. II-A, Eqs. 2-9), open loop.

State conventions (docs/architecture.md):

- plant state ``s = [x, y, v_x, theta, q, v_y, phi, p]`` (m, m, m/s, rad, rad/s, m/s, rad, rad/s);
- reference ``v = [v_lon, v_lat]`` (m/s);
- design state ``z = [v_x, theta, q, v_lon, v_y, phi, p, v_lat]`` (``[X_lon, v_lon, X_lat, v_lat]``).

Every quadratic expression of the model and its controllers is a polynomial over the design state
in one fixed set of monomials, :data:`MONOMIALS`: the constant, the eight coordinates, and the two
products ``theta v_x`` and ``phi v_y`` (Eq. 34). This module writes the aerodynamic torques of
Eqs. (8)-(10) once, as :func:`aerodynamic_torque_polynomial`; :mod:`refgov.quadrotor.control`
writes the commanded wrench once; :mod:`refgov.quadrotor.closed_loop` combines the two into the
linear closed loop the sets are computed for.
"""

from __future__ import annotations

import numpy as np

from refgov.core.polynomials import Polynomial
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = [
    "LON",
    "LAT",
    "Z_LON",
    "Z_LAT",
    "MONOMIALS",
    "aerodynamic_torque_polynomial",
    "design_state",
    "wind_input_matrix",
    "plant_state",
    "simplified_model_rhs",
]

#: Indices of X_lon = [v_x, theta, q] and X_lat = [v_y, phi, p] in the plant state s.
LON: tuple[int, int, int] = (2, 3, 4)
LAT: tuple[int, int, int] = (5, 6, 7)
#: Indices of X_lon and X_lat in the design state z; the references are z[3] and z[7].
Z_LON: tuple[int, int, int] = (0, 1, 2)
Z_LAT: tuple[int, int, int] = (4, 5, 6)

#: Exponents (11, 8) over z of the monomials every polynomial of the model uses, in this order:
#: the constant, z_0 .. z_7, then ``theta v_x = z_0 z_1`` and ``phi v_y = z_4 z_5``.
MONOMIALS = np.zeros((11, 8), dtype=np.int64)
for _i in range(8):
    MONOMIALS[1 + _i, _i] = 1
MONOMIALS[9, [0, 1]] = 1
MONOMIALS[10, [4, 5]] = 1
MONOMIALS.flags.writeable = False

#: Positions in :data:`MONOMIALS`: the constant, a coordinate ``z_j`` at ``1 + j``, the products.
CONSTANT, THETA_VX, PHI_VY = 0, 9, 10


def term(j: int) -> int:
    """Position of the linear monomial ``z_j`` in :data:`MONOMIALS`."""
    return 1 + j


# Design-state positions used below (docs/architecture.md).
_VX, _THETA, _Q, _VY, _PHI, _P = 0, 1, 2, 4, 5, 6


def aerodynamic_torque_polynomial(params: QuadrotorParameters) -> Polynomial:
    """The aerodynamic torques of the simplified model as polynomials over ``z``.

    Rotor drag and blade flapping on the rotation (matrices ``A = [a_ij]``, ``B = [b_ij]``),
    with the small-angle body velocity ``[v_x, v_y, theta v_x - phi v_y]``:

    - roll, Eq. (8): ``a11 v_x + a12 v_y + a13 (theta v_x - phi v_y) + b11 p + b12 q``;
    - pitch, Eq. (9): ``a21 v_x + a22 v_y + a23 (theta v_x - phi v_y) + b21 p + b22 q``;
    - yaw, Eq. (10): ``a31 v_x + a32 v_y + a33 (theta v_x - phi v_y)``.

    Returns
    -------
    Polynomial
        Three outputs (roll, pitch, yaw), N m, over :data:`MONOMIALS`.
    """
    A, B = params.A, params.B
    C = np.zeros((3, MONOMIALS.shape[0]))
    for axis in range(3):
        C[axis, term(_VX)] = A[axis, 0]
        C[axis, term(_VY)] = A[axis, 1]
        C[axis, THETA_VX] = A[axis, 2]
        C[axis, PHI_VY] = -A[axis, 2]
    for axis in range(2):  # the paper's yaw equation (10) has no damping terms
        C[axis, term(_P)] = B[axis, 0]
        C[axis, term(_Q)] = B[axis, 1]
    return Polynomial(C, MONOMIALS)


def wind_input_matrix(params: QuadrotorParameters) -> np.ndarray:
    """Where a horizontal wind ``w = (w_x, w_y)`` enters the plant state's equations, shape (8, 2).

    The rotor drag of Eqs. (4)-(5) acts on the air-relative velocity: ``v_x' = g theta - d_x
    (v_x - w_x)`` and ``v_y' = -g phi - d_y (v_y - w_y)``, so on the linear model wind is the
    additive input ``E w`` with ``E[v_x, w_x] = d_x`` and ``E[v_y, w_y] = d_y``.
    """
    E = np.zeros((8, 2))
    E[LON[0], 0] = params.d_x
    E[LAT[0], 1] = params.d_y
    return E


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
    aero = aerodynamic_torque_polynomial(p)(design_state(s, np.zeros(s.shape[:-1] + (2,))))
    vx, th, q, vy, ph, pr = (s[..., i] for i in (2, 3, 4, 5, 6, 7))
    out = np.empty(np.broadcast_shapes(s.shape, tau.shape[:-1] + (8,)))
    out[..., 0] = vx  # (2)
    out[..., 1] = vy  # (3)
    out[..., 2] = p.g * th - p.d_x * vx  # (4)
    out[..., 3] = q  # (7)
    out[..., 4] = (tau[..., 1] - aero[..., 1]) / p.J_yy  # (9)
    out[..., 5] = -p.g * ph - p.d_y * vy  # (5)
    out[..., 6] = pr  # (6)
    out[..., 7] = (tau[..., 0] - aero[..., 0]) / p.J_xx  # (8)
    return out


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
