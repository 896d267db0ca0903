"""The 3-D design model: its closed loop, its envelope and its constraint rows (docs/design-3d.md).

The paper holds altitude (Eq. 10). This module adds the vertical channel and keeps the coupling
between climbing and the envelope, with the *virtual-acceleration* model: ``mu = c R e3``, the
thrust acceleration (collective ``c``, m/s^2, along the thrust axis ``R e3``).

**The model.** Translation, with the world-frame drag ``D = diag(d_x, d_y, 0)`` of the paper's
horizontal equations (4)-(5)::

    v' = mu - g e3 - D v,          mu = g [theta, -phi, 1 + w].

Here ``theta``, ``phi`` are the paper's chain coordinates read as the horizontal thrust
acceleration in units of g (``mu_x = g theta``, ``mu_y = -g phi``; on the planar design, where
``mu_z = g``, they are its small-angle pitch and roll), and ``w = a_z / g`` is the vertical one.
Each channel is the paper's velocity loop (Eqs. 16-20, 28-31, unchanged: the planar block of
the design model is :func:`refgov.quadrotor.closed_loop.design_system` itself), the vertical one
with ``d = 0``::

    v_z' = g w,  w'' = u_z = -(k1 / g) v_z - k2 w - k3 w' + (k1 / g) v_zr
    => v_z''' = -k3 v_z'' - k2 v_z' - k1 v_z + k1 v_zr        (Eq. 18 with d = 0)

so the vertical command is smooth (``w`` and ``w'`` are the autopilot's states: a jump of the
collective would tilt the thrust axis at once). The governed reference is ``[v_lon, v_lat,
v_zr]``, one kappa for the three; its nominal value is Eqs. (22), (30) on each axis
(:func:`nominal_reference_3d`), the vertical one with ``z_c`` and its derivatives.

Design state (12): ``z = [v_x, theta, q, v_lon, v_y, phi, p, v_lat, v_z, w, w', v_zr]``, the
planar design state followed by the vertical channel; references at ``(3, 7, 11)``. Plant state
(12): ``s = [x, y, v_x, theta, q, v_y, phi, p, z, v_z, w, w']``, the planar plant state then
altitude and the vertical channel.

**The envelope in this model**, with ``mu_z = g (1 + w)`` and the ZYX Euler angles of the thrust
axis at zero yaw (``R e3 = [cos(phi) sin(theta), -sin(phi), cos(phi) cos(theta)]``):

- the collective is ``c = |mu|`` (not ``g``: climbing, diving and tilting all change it);
- the pitch is ``tan(theta_true) = mu_x / mu_z`` exactly, the roll ``sin(phi_true) = -mu_y / |mu|``
  and the tilt ``cos(tilt) = mu_z / |mu|``: a tilt gives the horizontal acceleration
  ``(g + a_z) tan(tilt)``;
- the torques are the paper's commands (Eqs. 11, 19, 29, 10), linear in ``z``
  (:func:`rotor_thrusts_3d`), so rotor ``i`` carries ``T_i = w_i m |mu| + s_i(z)`` with
  ``[w_i, s_i]`` row ``i`` of ``M_eff^-1`` (Eq. 32) applied to ``[m c, tau1, tau2, tau3]``.

**The rows** (:func:`linear_constraint_rows_3d`, :func:`thrust_band_polynomials`) and why
they are sound: every ``z`` meeting them has every rotor thrust in the design band
``[T_lo, T_hi]`` and the angles within their limits.

1. Pitch: ``|theta| <= tan(theta_max) (1 + w)`` (two rows). With ``mu_z > 0`` this is
   ``|mu_x| / mu_z <= tan(theta_max)``, i.e. ``|theta_true| <= theta_max``: exact.
2. Roll: ``|phi| <= tan(phi_max) (1 + w)``. Then ``|tan(phi_true)| = |mu_y| / sqrt(mu_x^2 +
   mu_z^2) <= |mu_y| / mu_z <= tan(phi_max)``: sound (exact at zero pitch).
3. Tilt (``tilt_max`` given): the cone ``|(mu_x, mu_y)| <= tan(tilt_max) mu_z``, i.e.
   ``tan(tilt) <= tan(tilt_max)``, kept by the 16-gon inscribed in the disc of radius
   ``tan(tilt_max)`` in ``(theta, phi) / (1 + w)`` (:func:`refgov.quadrotor.thrust.tilt_polygon`):
   the polygon lies in the disc (convex hull of points of it), so the rows keep the cone.
   Multiplying by ``1 + w >= 0`` makes each side a linear row.
4. Thrust floor, one of two (``floor``, :data:`FLOORS`):

   - ``"linear"`` (default): ``w_i m mu_z + s_i(z) >= T_lo``. Since ``|mu| >= mu_z`` and
     ``w_i > 0``, ``T_i >= w_i m mu_z + s_i >= T_lo``: sound; it gives away ``w_i m (|mu| -
     mu_z)``, at most ``w_i m mu_z (sec(tilt) - 1)`` (10.3 % of the collective share at a
     25 deg tilt).
   - ``"exact"``: the quadratic ``(T_lo - s_i(z))^2 - (w_i m)^2 |mu|^2 <= 0``, i.e.
     ``w_i m |mu| >= |T_lo - s_i| >= T_lo - s_i``, which is ``T_i >= T_lo``: sound. It is exact
     when the yaw torque is 0 (``a31 = a32 = 0``, the default): opposite rotors then have
     ``s_j = -s_i`` in both layouts, and the quadratic's other half, ``T_j >= -T_lo``, follows
     from rotor ``j``'s own floor. With it goes the linear row ``k w_i m mu_z + s_i(z) >= T_lo``
     (``k`` = :func:`collective_spread`, ``|mu| <= k mu_z`` on rows 1-3), implied by ``T_i >=
     T_lo``, so that ``O_inf,Z1`` holds every state the quadratic admits. The price: ``O_inf,Z``
     takes longer (t* 132 against 98 with the defaults).
5. Thrust ceiling, in two parts: the linear row ``w_i m mu_z + s_i(z) <= T_hi`` (implied by
   ``T_i <= T_hi``, as ``|mu| >= mu_z``) and the quadratic ``(w_i m)^2 |mu|^2 - (T_hi -
   s_i(z))^2 <= 0``. The linear row gives ``T_hi - s_i >= w_i m mu_z >= 0``, and then the
   quadratic is ``w_i m |mu| <= T_hi - s_i``, i.e. ``T_i <= T_hi``. Exact: every ``z`` with
   ``T_i <= T_hi`` meets both.

Rows 1-3 imply ``1 + w >= 0`` (``mu_z >= 0``), used above. The angle rows and the linear
thrust rows are linear in ``z`` (``O_inf,Z1``), and each is a row of ``O_inf,Z`` too; the
quadratic rows are linear in the lift
``Z = [z, z^[2]]`` (Eq. 38), which evolves exactly as ``Z+ = Phi Z``: a real state ``z`` in
``O_inf,Z`` has ``lift(A_z^k z)`` meeting every row for all ``k``, so its whole future keeps the
envelope. The box rows of ``O_inf,Z`` (each lifted coordinate bounded over ``O_inf,Z1``'s
bounding box) are implied on real states: ``O_inf,Z1`` is the MOAS under a subset of the rows.

The sets themselves are :mod:`refgov.quadrotor.design_3d_sets` (``compute_design_3d``, and
``design_envelope_3d`` with the disk cache).

**What the model leaves out** (docs/design-3d.md): the torques are the paper's, i.e. the attitude
chain linearised at hover; the angular acceleration the thrust axis really needs when ``mu_z``
is far from ``g`` scales roughly as ``g / mu_z``, which the rows do not see (as the planar
design does not see ``tan(theta)`` against ``theta``). The drag is the paper's horizontal one,
in the world frame (the body-frame drag's vertical part, second order in tilt times speed, is
left out of ``|mu|``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.core.polynomials import Polynomial, polynomial_from_terms
from refgov.core.reproducible import matmul, solve
from refgov.core.systems import zoh_discretise
from refgov.quadrotor.closed_loop import design_system, plant_closed_loop
from refgov.quadrotor.control import reference_feedforward, reference_state_gains, wrench_polynomial
from refgov.quadrotor.model import CONSTANT, PHI_VY, THETA_VX
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import (
    design_angle_bounds,
    design_thrust_bounds,
    design_tilt_bound,
    envelope_excess,
    mixing_matrix,
    tilt_polygon,
)

__all__ = [
    "FLOORS",
    "PLANT_STATE_NAMES_3D",
    "REFERENCE_INDEX_3D",
    "STATE_NAMES_3D",
    "attitude_3d",
    "design_state_3d",
    "design_system_3d",
    "envelope_excess_3d",
    "linear_constraint_rows_3d",
    "nominal_reference_3d",
    "plant_closed_loop_3d",
    "plant_state_3d",
    "reference_state_gains_3d",
    "rotor_thrusts_3d",
    "collective_spread",
    "thrust_band_polynomials",
    "thrust_split",
    "vertical_loop_gains",
    "virtual_acceleration",
]

#: The design state's coordinates: the planar design state, then the vertical channel
#: (``w = a_z / g`` and its rate) and the governed vertical velocity reference.
STATE_NAMES_3D: tuple[str, ...] = (
    "v_x", "theta", "q", "v_lon", "v_y", "phi", "p", "v_lat", "v_z", "w", "w'", "v_zr",
)
#: Positions of the references ``v_lon, v_lat, v_zr`` in the design state.
REFERENCE_INDEX_3D: tuple[int, int, int] = (3, 7, 11)
#: The plant state: the planar one (``refgov.quadrotor.model``), then altitude and the vertical channel.
PLANT_STATE_NAMES_3D: tuple[str, ...] = (
    "x", "y", "v_x", "theta", "q", "v_y", "phi", "p", "z", "v_z", "w", "w'",
)
N3 = 12
#: The thrust floor's rows (row 4 of the module docstring): ``"linear"`` or ``"exact"``.
FLOORS: tuple[str, ...] = ("linear", "exact")
#: Design-state positions of the vertical channel ``[v_z, w, w']`` and plant-state positions.
Z_VERT: tuple[int, int, int] = (8, 9, 10)
S_VERT: tuple[int, int, int] = (9, 10, 11)
S_ALTITUDE = 8
_THETA, _PHI, _W = 1, 5, 9
# Plant-state -> design-state positions of the planar chains (the planar layout, model.py).
_S_TO_Z = {2: 0, 3: 1, 4: 2, 5: 4, 6: 5, 7: 6, 9: 8, 10: 9, 11: 10}


# --------------------------------------------------------------------------------------------
# The closed loop
# --------------------------------------------------------------------------------------------


def vertical_loop_gains(params: QuadrotorParameters) -> tuple[np.ndarray, float]:
    """The vertical velocity loop: ``w'' = -K_z @ [v_z, w, w'] + k_zr v_zr``, ``w = a_z / g``.

    The paper's loop (Eq. 17 with ``d = 0``, the chain ``v_z' = g w``) with its gains
    ``k1, k2, k3``: ``v_z''' = -k3 v_z'' - k2 v_z' - k1 v_z + k1 v_zr`` (Eq. 18).

    Parameters
    ----------
    params : QuadrotorParameters

    Returns
    -------
    K_z : ndarray, shape (3,)
        ``[k1 / g, k2, k3]``.
    k_zr : float
        ``k1 / g``.
    """
    g = params.g
    return np.array([params.k1 / g, params.k2, params.k3]), params.k1 / g


def plant_closed_loop_3d(params: QuadrotorParameters) -> tuple[np.ndarray, np.ndarray]:
    """Continuous closed loop of the 3-D plant state, ``s' = F s + G v``.

    The planar block is :func:`refgov.quadrotor.closed_loop.plant_closed_loop`; then
    ``z' = v_z``, ``v_z' = g w``, ``w' = w'`` and :func:`vertical_loop_gains`.

    Parameters
    ----------
    params : QuadrotorParameters

    Returns
    -------
    F : ndarray, shape (12, 12)
    G : ndarray, shape (12, 3)
        Over ``s`` (:data:`PLANT_STATE_NAMES_3D`) and ``v = [v_lon, v_lat, v_zr]``.
    """
    F2, G2 = plant_closed_loop(params)
    F = np.zeros((N3, N3))
    G = np.zeros((N3, 3))
    F[:8, :8], G[:8, :2] = F2, G2
    K_z, k_zr = vertical_loop_gains(params)
    iz, ivz, iw, iwd = S_ALTITUDE, *S_VERT
    F[iz, ivz] = 1.0
    F[ivz, iw] = params.g
    F[iw, iwd] = 1.0
    F[iwd, [ivz, iw, iwd]] = -K_z
    G[iwd, 2] = k_zr
    return F, G


def design_system_3d(params: QuadrotorParameters) -> np.ndarray:
    """The discrete 12-state design model ``z(k+1) = A_z z(k)``.

    The planar block is :func:`refgov.quadrotor.closed_loop.design_system` (the same bits); the
    vertical channel is discretised exactly over ``Ts`` with ``v_zr`` held (ZOH, Eq. 35), and the
    vertical reference decays like the others (Eq. 36).

    Parameters
    ----------
    params : QuadrotorParameters

    Returns
    -------
    ndarray, shape (12, 12)
    """
    F, G = plant_closed_loop_3d(params)
    vert = list(S_VERT)
    Ad, Bd = zoh_discretise(F[np.ix_(vert, vert)], G[vert, 2:], params.Ts)
    A = np.zeros((N3, N3))
    A[:8, :8] = design_system(params)
    idx = list(Z_VERT)
    A[np.ix_(idx, idx)] = Ad
    A[idx, 11] = Bd[:, 0]
    A[11, 11] = params.decay_factor
    return A


def design_state_3d(s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Plant state(s) ``s (..., 12)`` and reference(s) ``v (..., 3)`` to ``z (..., 12)``.

    Raises
    ------
    ConfigError
        If ``s`` does not end in 12 entries or ``v`` in 3 (a planar state or reference).
    """
    s = np.asarray(s, dtype=float)
    v = np.asarray(v, dtype=float)
    if s.shape[-1:] != (N3,) or v.shape[-1:] != (3,):
        raise ConfigError(f"the 3-D design takes plant states of 12 entries and references of 3 "
                          f"(v_lon, v_lat, v_zr), got shapes {s.shape} and {v.shape}")
    z = np.empty(np.broadcast_shapes(s.shape[:-1], v.shape[:-1]) + (N3,))
    for i, j in _S_TO_Z.items():
        z[..., j] = s[..., i]
    z[..., list(REFERENCE_INDEX_3D)] = v
    return z


def plant_state_3d(z: np.ndarray, position: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`design_state_3d`: ``z (..., 12)`` to ``(s (..., 12), v (..., 3))``.

    ``position`` (..., 3) is ``[x, y, z]`` (default 0: nothing in the envelope depends on it).
    """
    z = np.asarray(z, dtype=float)
    s = np.zeros(z.shape)
    if position is not None:
        s[..., [0, 1, S_ALTITUDE]] = position
    for i, j in _S_TO_Z.items():
        s[..., i] = z[..., j]
    return s, z[..., list(REFERENCE_INDEX_3D)].copy()


# --------------------------------------------------------------------------------------------
# The envelope in the model
# --------------------------------------------------------------------------------------------


def virtual_acceleration(params: QuadrotorParameters, z: np.ndarray) -> np.ndarray:
    """``mu = g [theta, -phi, 1 + w]`` at design state(s) ``z (..., 12)``, m/s^2."""
    z = np.asarray(z, dtype=float)
    g = params.g
    return np.stack([g * z[..., _THETA], -g * z[..., _PHI], g * (1.0 + z[..., _W])], axis=-1)


def thrust_split(params: QuadrotorParameters) -> tuple[np.ndarray, np.ndarray]:
    """Each rotor thrust as ``T_i = w_i m |mu| + s_i . z`` (Eq. 32 with the collective ``|mu|``).

    ``[w_i, ...]`` is row ``i`` of ``M_eff^-1``; ``s_i`` is that row applied to the paper's torque
    commands ``[tau1, tau2, tau3]`` (:func:`refgov.quadrotor.control.wrench_polynomial`, rows
    1-3), which must be linear in ``z``.

    Parameters
    ----------
    params : QuadrotorParameters

    Returns
    -------
    w : ndarray, shape (4,)
        The collective's share of each rotor (1/4 for both layouts).
    S : ndarray, shape (4, 12)
        N per unit of ``z``.

    Raises
    ------
    ConfigError
        If ``a13``, ``a23`` or ``a33`` is nonzero (the torques are then quadratic and the
        ceiling rows would be of degree 4).
    """
    C = wrench_polynomial(params).coefficients
    torque = C[1:4]
    if np.any(torque[:, [CONSTANT, THETA_VX, PHI_VY]] != 0.0):
        raise ConfigError("the 3-D design needs torques linear in the state: set a13 = a23 = a33 = 0 "
                          "(the aerodynamic matrix A's third column)")
    inverse = solve(mixing_matrix(params), np.eye(4))
    S = np.zeros((4, N3))
    S[:, :8] = matmul(inverse[:, 1:], torque[:, 1:9])
    return inverse[:, 0].copy(), S


def rotor_thrusts_3d(params: QuadrotorParameters, z: np.ndarray) -> np.ndarray:
    """The design model's rotor thrusts ``T_i = w_i m |mu| + s_i . z`` at ``z (..., 12)``, N."""
    z = np.asarray(z, dtype=float)
    w, S = thrust_split(params)
    collective = params.m * np.linalg.norm(virtual_acceleration(params, z), axis=-1)
    return collective[..., None] * w + z @ S.T


def attitude_3d(params: QuadrotorParameters, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The thrust axis's ZYX pitch and roll at zero yaw: ``tan(theta) = mu_x / mu_z``,
    ``sin(phi) = -mu_y / |mu|`` (rad), at ``z (..., 12)``."""
    mu = virtual_acceleration(params, z)
    norm = np.linalg.norm(mu, axis=-1)
    # No thrust (free fall, the floor of the band): no thrust axis; read it as level.
    ratio = np.divide(-mu[..., 1], norm, out=np.zeros(norm.shape), where=norm > 0.0)
    return np.arctan2(mu[..., 0], mu[..., 2]), np.arcsin(np.clip(ratio, -1.0, 1.0))


def envelope_excess_3d(params: QuadrotorParameters, z: np.ndarray) -> np.ndarray:
    """:func:`refgov.quadrotor.thrust.envelope_excess` of the design model's thrusts and angles
    at ``z (..., 12)`` (negative inside, the margin left; N or rad)."""
    theta, phi = attitude_3d(params, z)
    return envelope_excess(params, rotor_thrusts_3d(params, z), theta, phi)


def _floor(floor: str) -> str:
    if floor not in FLOORS:
        raise ConfigError(f"floor must be one of {', '.join(FLOORS)}, got {floor!r}")
    return floor


def linear_constraint_rows_3d(
    params: QuadrotorParameters, floor: str = "linear"
) -> tuple[np.ndarray, np.ndarray]:
    """The linear rows ``H z <= h`` of ``O_inf,Z1`` (rows 1-5 of the module docstring).

    In order: pitch (2), roll (2), the tilt polygon (16, with ``tilt_max``), then per rotor
    the floor's and the ceiling's linear parts. Angles and band come with the design
    margins (:func:`refgov.quadrotor.thrust.design_angle_bounds`, ``design_thrust_bounds``).

    Parameters
    ----------
    params : QuadrotorParameters
    floor : {"linear", "exact"}, default "linear"
        The floor's linear row: the floor itself, or its relaxation that goes with the exact
        quadratic floor (:func:`thrust_band_polynomials`).

    Returns
    -------
    H : ndarray, shape (r, 12)
    h : ndarray, shape (r,)

    Raises
    ------
    ConfigError
        An unknown ``floor``, or torques not linear in ``z`` (:func:`thrust_split`).
    """
    spread = collective_spread(params) if _floor(floor) == "exact" else 1.0
    rows: list[np.ndarray] = []
    rhs: list[float] = []

    def cone(normal_theta: float, normal_phi: float, radius: float) -> None:
        # normal . (theta, phi) <= radius (1 + w)
        row = np.zeros(N3)
        row[_THETA], row[_PHI], row[_W] = normal_theta, normal_phi, -radius
        rows.append(row)
        rhs.append(radius)

    theta_lim, phi_lim = design_angle_bounds(params)
    for sign in (1.0, -1.0):
        cone(sign, 0.0, math.tan(theta_lim))
    for sign in (1.0, -1.0):
        cone(0.0, sign, math.tan(phi_lim))
    tilt = design_tilt_bound(params)
    if tilt is not None:
        normals, offsets, _ = tilt_polygon(math.tan(tilt))
        for (a, b), offset in zip(normals, offsets):
            cone(float(a), float(b), float(offset))
    w, S = thrust_split(params)
    lo, hi = design_thrust_bounds(params)
    mg = params.m * params.g
    for i in range(4):
        collective = np.zeros(N3)
        collective[_W] = w[i] * mg
        linear = S[i] + collective  # w_i m mu_z + s_i(z) minus its constant w_i m g
        rows.append(-(S[i] + spread * collective))  # the floor: k w_i m mu_z + s_i >= lo
        rhs.append(spread * w[i] * mg - lo)
        rows.append(linear)
        rhs.append(hi - w[i] * mg)
    return np.array(rows), np.array(rhs)


def collective_spread(params: QuadrotorParameters) -> float:
    """``k`` with ``|mu| <= k mu_z`` on the angle rows: ``sqrt(1 + tan^2(theta_max) +
    tan^2(phi_max))`` (the corners of rows 1-2), or ``sec(tilt_max)`` (row 3) if smaller."""
    theta_lim, phi_lim = design_angle_bounds(params)
    k = math.sqrt(1.0 + math.tan(theta_lim) ** 2 + math.tan(phi_lim) ** 2)
    tilt = design_tilt_bound(params)
    return k if tilt is None else min(k, 1.0 / math.cos(tilt))


def thrust_band_polynomials(params: QuadrotorParameters, floor: str = "linear",
                            band: tuple[Any, Any] | None = None,
                            split: tuple[np.ndarray, np.ndarray] | None = None) -> Polynomial:
    """The quadratic parts of rows 5 and 4, each ``q(z) <= 0``: the ceilings
    ``(w_i m)^2 |mu|^2 - (T_hi - s_i(z))^2`` of the four rotors, then, with ``floor="exact"``,
    the floors ``(T_lo - s_i(z))^2 - (w_i m)^2 |mu|^2``.

    Parameters
    ----------
    params : QuadrotorParameters
    floor : {"linear", "exact"}, default "linear"
    band : (lower, upper), optional
        Per-rotor bounds ``T_lo``, ``T_hi`` (scalars or shape (4,), N) in place of the design band
        (:func:`refgov.quadrotor.thrust.design_thrust_bounds`), e.g. one tightened between samples
        (:mod:`refgov.quadrotor.robust_3d`).
    split : (w, S), optional
        The thrusts' split ``T_i = w_i m |mu| + S_i . z`` in place of :func:`thrust_split`'s
        (another torque share, :mod:`refgov.quadrotor.robust_rigid_3d`).

    Returns
    -------
    Polynomial
        Four (eight with the exact floor) outputs over ``z`` (N^2), of degree 2.

    Raises
    ------
    ConfigError
        An unknown ``floor``, or torques not linear in ``z`` (:func:`thrust_split`).
    """
    floors = range(4) if _floor(floor) == "exact" else range(0)
    w, S = thrust_split(params) if split is None else split
    lo, hi = (np.broadcast_to(np.asarray(b, dtype=float), (4,))
              for b in (design_thrust_bounds(params) if band is None else band))
    g = params.g

    def gap(i: int, bound: float, sign: float) -> dict[tuple[int, ...], float]:
        # sign ((w m)^2 |mu|^2 - (bound - s_i)^2), |mu|^2 = g^2 ((1 + w)^2 + theta^2 + phi^2)
        terms: dict[tuple[int, ...], float] = {}

        def add(exponent: dict[int, int], value: float) -> None:
            key = tuple(exponent.get(j, 0) for j in range(N3))
            terms[key] = terms.get(key, 0.0) + sign * value

        a = (w[i] * params.m * g) ** 2
        add({}, a - bound**2)
        add({_W: 1}, 2.0 * a)
        for j in (_W, _THETA, _PHI):
            add({j: 2}, a)
        nz = np.flatnonzero(S[i])
        for j in nz:
            add({int(j): 1}, 2.0 * bound * S[i, j])
            for k in nz:
                if k >= j:
                    add({int(j): 2} if j == k else {int(j): 1, int(k): 1},
                        -(S[i, j] * S[i, k]) * (1.0 if j == k else 2.0))
        return terms

    return polynomial_from_terms(N3, [gap(i, float(hi[i]), 1.0) for i in range(4)]
                                 + [gap(i, float(lo[i]), -1.0) for i in floors])


# --------------------------------------------------------------------------------------------
# The nominal reference (Eqs. 22, 30 on each axis)
# --------------------------------------------------------------------------------------------


def reference_state_gains_3d(params: QuadrotorParameters) -> np.ndarray:
    """The state part of ``[r2, r1, r3] = G s + feedforward`` over the 3-D plant state.

    Rows 1-2 are :func:`refgov.quadrotor.control.reference_state_gains`; the vertical row is the
    same construction with ``d = 0``: ``-k1 kp z - k2 kp v_z - k3 kp g w - kp g w'``, so that
    ``k1 v_zr = r3`` gives the altitude error ``(s + kp)(s^3 + k3 s^2 + k2 s + k1) e = 0``.

    Parameters
    ----------
    params : QuadrotorParameters

    Returns
    -------
    ndarray, shape (3, 12)
    """
    p = params
    G = np.zeros((3, N3))
    G[:2, :8] = reference_state_gains(p)
    G[2, S_ALTITUDE] = -p.k1 * p.k_p
    G[2, S_VERT[0]] = -p.k2 * p.k_p
    G[2, S_VERT[1]] = -p.k3 * p.k_p * p.g
    G[2, S_VERT[2]] = -p.k_p * p.g
    return G


def nominal_reference_3d(params: QuadrotorParameters, s: np.ndarray, flat: Any) -> np.ndarray:
    """Nominal reference ``[v_lon, v_lat, v_zr]_nom = [r2, r1, r3] / k1`` (Eqs. 22, 30), m/s.

    Parameters
    ----------
    params : QuadrotorParameters
    s : ndarray, shape (..., 12)
        Plant state.
    flat : FlatOutput
        ``[x_c, y_c, z_c]`` and their derivatives to the 4th, each of shape (..., 3).

    Returns
    -------
    ndarray, shape (..., 3)
    """
    s = np.asarray(s, dtype=float)
    return (s @ reference_state_gains_3d(params).T + reference_feedforward(params, flat)) / params.k1
