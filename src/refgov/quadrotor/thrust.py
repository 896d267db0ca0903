"""Rotor thrusts and the flight envelope as constraints (paper Sec. II.C, Eqs. 10, 32-34).

The envelope is ``0 <= T_i <= T_max`` for the four rotors, ``|theta| <= theta_max``,
``|phi| <= phi_max`` (the pitch/roll box) and, when ``tilt_max`` is given, the tilt of the thrust
axis ``acos(cos(theta) cos(phi)) <= tilt_max`` (kept by :func:`tilt_constraint_rows`). The rotor thrusts are quadratic in the design state
``z = [v_x, theta, q, v_lon, v_y, phi, p, v_lat]`` (terms ``theta v_x`` and ``phi v_y``);
:func:`rotor_thrust_polynomials` gives them as polynomials over ``z`` for the lifted set design,
:func:`angle_constraint_rows` and :func:`torque_constraint_rows` the linear rows of the first set
``O_inf,Z1`` (docs/design.md section 3).
"""

from __future__ import annotations

import math

import numpy as np

from refgov.quadrotor.control import wind_collective_term, wrench_polynomial
from refgov.quadrotor.model import PHI_VY, THETA_VX, design_state
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.core.reproducible import solve

__all__ = [
    "rotor_positions",
    "mixing_matrix",
    "mixer_inverse_magnitudes",
    "wrench",
    "rotor_thrusts",
    "rotor_thrust_polynomials",
    "rotor_thrust_terms",
    "angle_constraint_rows",
    "tilt_constraint_rows",
    "tilt_polygon",
    "tilt_polygon_rows",
    "TILT_POLYGON_SIDES",
    "design_thrust_bounds",
    "design_angle_bounds",
    "design_tilt_bound",
    "torque_bounds",
    "torque_constraint_rows",
    "envelope_excess",
    "envelope_violation",
    "tilt_angle",
]

def rotor_positions(params: QuadrotorParameters) -> np.ndarray:
    """Positions of the rotors in the body frame (x forward, y left, z up), m.

    ``"plus"`` (Eq. 33, rotors on the body axes): rotor 1 at ``(0, l)``, 2 at ``(l, 0)``,
    3 at ``(0, -l)``, 4 at ``(-l, 0)``. ``"x"``: the same rotors turned by -45 deg about z, so rotor
    1 at ``(l, l)/sqrt(2)``, 2 at ``(l, -l)/sqrt(2)``, 3 at ``(-l, -l)/sqrt(2)``, 4 at
    ``(-l, l)/sqrt(2)``. In both, rotors 1 and 3 spin one way and 2 and 4 the other (yaw torque
    ``+rho T`` for 1, 3 and ``-rho T`` for 2, 4).

    Returns
    -------
    ndarray, shape (4, 2)
    """
    l = params.l
    if params.layout == "plus":
        return np.array([[0.0, l], [l, 0.0], [0.0, -l], [-l, 0.0]])
    h = l / math.sqrt(2.0)
    return np.array([[h, h], [h, -h], [-h, -h], [-h, h]])


def mixing_matrix(params: QuadrotorParameters) -> np.ndarray:
    """Control-effectiveness matrix ``M_eff``: ``[m c, tau1, tau2, tau3] = M_eff T``, Eq. (32).

    For ``layout="plus"`` it is Eq. (33). Rows: collective thrust, roll torque ``sum y_i T_i``,
    pitch torque ``-sum x_i T_i`` and yaw torque ``rho (T1 - T2 + T3 - T4)``, with the rotor
    positions of :func:`rotor_positions`.

    Returns
    -------
    ndarray, shape (4, 4)
    """
    pos = rotor_positions(params)
    M = np.empty((4, 4))
    M[0] = 1.0
    M[1] = pos[:, 1]
    M[2] = -pos[:, 0]
    M[3] = params.rho * np.array([1.0, -1.0, 1.0, -1.0])
    return M


def mixer_inverse_magnitudes(params: QuadrotorParameters) -> np.ndarray:
    """``|M_eff^-1|`` elementwise, (4, 4): each rotor's share of a change of the collective and of
    each torque. Solved column by column without BLAS (the same bits on every machine)."""
    M = mixing_matrix(params)
    return np.abs(np.column_stack([solve(M, np.eye(4)[:, k]) for k in range(4)]))


def wrench(params: QuadrotorParameters, s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``[m c, tau1, tau2, tau3]`` commanded at state(s) ``s (..., 8)`` with reference ``v (..., 2)``.

    :func:`refgov.quadrotor.control.wrench_polynomial` evaluated at the design state: ``c`` from
    Eq. (10), torques from Eqs. (11), (19), (29), (10). Units N, N m.

    Returns
    -------
    ndarray, shape (..., 4)
    """
    return wrench_polynomial(params)(design_state(s, v))


def rotor_thrusts(
    params: QuadrotorParameters, s: np.ndarray, v: np.ndarray, wind: np.ndarray | None = None
) -> np.ndarray:
    """Rotor thrusts ``T = M_eff^{-1} [m c, tau1, tau2, tau3]``, Eqs. (32)-(34), N.

    Parameters
    ----------
    params : QuadrotorParameters
    s : ndarray, shape (..., 8)
        Plant state.
    v : ndarray, shape (..., 2)
        Reference applied from this state on.
    wind : ndarray, shape (..., 2), optional
        Horizontal wind ``(w_x, w_y)``, m/s: the altitude-holding thrust of Eq. (10) then acts
        on the air-relative velocity (:func:`refgov.quadrotor.control.wind_collective_term`).

    Returns
    -------
    ndarray, shape (..., 4)
    """
    W = wrench(params, s, v)
    if wind is not None:
        W = W.copy()
        W[..., 0] += wind_collective_term(params, s, wind)
    # One factorisation for every point (W as the right-hand sides): a stacked solve would
    # factorise M_eff again for each of the N points (2 ms for a 20 s flight's dense output).
    flat = W.reshape(-1, 4)
    return np.linalg.solve(mixing_matrix(params), flat.T).T.reshape(W.shape)


def rotor_thrust_polynomials(params: QuadrotorParameters) -> tuple[np.ndarray, np.ndarray]:
    """Each rotor thrust ``T_i`` as a polynomial over ``z``, from Eq. (34) with general ``A``, ``B``.

    ``T_i(z) = sum_k coefficients[i, k] * prod_j z_j ** exponents[k, j]``, with
    ``z = [v_x, theta, q, v_lon, v_y, phi, p, v_lat]``. The monomials are, in order: the constant
    (a zero exponent row; ``m g / 4`` in each ``T_i`` for the '+' layout), ``z_0 .. z_7``, then
    ``theta v_x`` (``z_0 z_1``) and ``phi v_y`` (``z_4 z_5``). Coefficients may be zero.

    Returns
    -------
    coefficients : ndarray, shape (4, 11)
        N per unit monomial.
    exponents : ndarray of int, shape (11, 8)
    """
    W = wrench_polynomial(params)
    # The set design's rows: solved in a fixed order of operations (refgov.core.reproducible), the
    # same bits on every machine.
    return solve(mixing_matrix(params), W.coefficients), np.array(W.exponents)


def rotor_thrust_terms(
    params: QuadrotorParameters,
) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int, np.ndarray]]]:
    """:func:`rotor_thrust_polynomials` split by degree.

    Returns
    -------
    constant : ndarray, shape (4,)
        N.
    linear : ndarray, shape (4, 8)
        The coefficients of ``z_0 .. z_7``.
    products : list of (int, int, ndarray (4,))
        The degree-2 monomials ``z_i z_j`` (``i <= j``) with their coefficients, in the order of
        the exponents (``theta v_x`` and ``phi v_y``).
    """
    coefficients, exponents = rotor_thrust_polynomials(params)
    E = np.asarray(exponents)
    degree = E.sum(axis=1)
    linear = np.zeros((4, 8))
    products: list[tuple[int, int, np.ndarray]] = []
    for k in range(E.shape[0]):
        idx = np.flatnonzero(E[k])
        if degree[k] == 1:
            linear[:, idx[0]] += coefficients[:, k]
        elif degree[k] == 2:
            i, j = (idx[0], idx[0]) if idx.size == 1 else (idx[0], idx[1])
            products.append((int(i), int(j), coefficients[:, k]))
    return coefficients[:, degree == 0].sum(axis=1), linear, products


def design_thrust_bounds(params: QuadrotorParameters) -> tuple[float, float]:
    """Rotor-thrust band the sets are designed for, ``[thrust_margin, T_max - thrust_margin]``, N.

    The true envelope is ``[0, T_max]``; a positive ``params.thrust_margin`` tightens it on both
    ends so the governor keeps a reserve against model mismatch (violations are still reported
    against the true envelope, :func:`envelope_violation`).
    """
    return params.thrust_margin, params.T_max - params.thrust_margin


def design_angle_bounds(params: QuadrotorParameters) -> tuple[float, float]:
    """Pitch and roll limits the sets are designed for, ``theta_max - margin``, ``phi_max - margin``, rad."""
    margin = math.radians(params.angle_margin_deg)
    return params.theta_max - margin, params.phi_max - margin


def angle_constraint_rows(params: QuadrotorParameters) -> tuple[np.ndarray, np.ndarray]:
    """Pitch and roll limits as rows ``H z <= h`` over the design state ``z``.

    Rows: ``theta <= theta_max``, ``-theta <= theta_max``, ``phi <= phi_max``, ``-phi <= phi_max``,
    with the limits tightened by ``params.angle_margin_deg`` (:func:`design_angle_bounds`).

    Returns
    -------
    H : ndarray, shape (4, 8)
    h : ndarray, shape (4,), rad
    """
    H = np.zeros((4, 8))
    H[0, 1], H[1, 1], H[2, 5], H[3, 5] = 1.0, -1.0, 1.0, -1.0
    theta_lim, phi_lim = design_angle_bounds(params)
    h = np.array([theta_lim, theta_lim, phi_lim, phi_lim])
    return H, h


#: Sides of the polygon that keeps the tilt (:func:`tilt_constraint_rows`), chosen by its
#: conservatism ``1 - cos(pi / N)`` (the share of the radius given away between the vertices):
#: 1.9 % for 16 sides, 0.48 deg at a 25 deg limit, below the 1 deg steps an angle margin is
#: usually set in; 8 sides would give 7.6 % (1.9 deg), 32 sides 0.5 %. The price is rows: with
#: a 25 deg tilt limit on the default vehicle, O_inf,Z has 2127, 2775 and 4063 rows for 8, 16
#: and 32 sides (1479 without a tilt limit). A multiple of 4, so that the vertices lie on the
#: axes and pure pitch or pure roll reaches the full limit.
TILT_POLYGON_SIDES: int = 16


def design_tilt_bound(params: QuadrotorParameters) -> float | None:
    """The tilt limit the sets are designed for, ``tilt_max - angle_margin``, rad (None: no limit)."""
    if params.tilt_max is None:
        return None
    return params.tilt_max - math.radians(params.angle_margin_deg)


def tilt_polygon(radius: float, sides: int = TILT_POLYGON_SIDES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The regular polygon inscribed in the disc ``theta^2 + phi^2 <= radius^2``, vertices on the axes.

    Vertex ``k`` is ``radius (cos(2 pi k / N), sin(2 pi k / N))``; side ``k`` joins vertices ``k``
    and ``k + 1``, its outward unit normal is ``(cos a_k, sin a_k)``, ``a_k = (2 k + 1) pi / N``,
    and its distance from the centre ``radius cos(pi / N)``. For even ``N`` the sides and
    vertices ``k + N / 2`` are written as the exact negatives of ``k`` (``a + pi``'s cosine and
    sine, to the last bit), so the polygon's rows are symmetric about the origin bit for bit.

    Returns
    -------
    normals : ndarray, shape (N, 2)
        ``(cos a_k, sin a_k)``: the polygon is ``normals @ (theta, phi) <= offsets``.
    offsets : ndarray, shape (N,)
        ``radius cos(pi / N)``, rad.
    vertices : ndarray, shape (N, 2)
        The corners, on the circle of ``radius``.
    """
    k = np.arange(sides)
    a = (2 * k + 1) * math.pi / sides
    b = 2 * k * math.pi / sides
    normals = np.column_stack([np.cos(a), np.sin(a)])
    vertices = radius * np.column_stack([np.cos(b), np.sin(b)])
    if sides % 2 == 0:  # the far half as the exact negatives: symmetric about the origin bit for bit
        half = sides // 2
        normals[half:], vertices[half:] = -normals[:half], -vertices[:half]
    return normals, np.full(sides, radius * math.cos(math.pi / sides)), vertices


def tilt_constraint_rows(params: QuadrotorParameters) -> tuple[np.ndarray, np.ndarray]:
    """The tilt limit as rows ``H z <= h`` over ``z``: a polygon inscribed in a disc (sound).

    The true tilt set ``acos(cos(theta) cos(phi)) <= t`` (``t`` = :func:`design_tilt_bound`) is
    not a polyhedron; these rows keep a polygon inside it, in three steps.

    1. The disc lies inside the true set: ``cos(theta) cos(phi) >= cos(r)``, ``r = sqrt(theta^2
       + phi^2)``, whenever ``r < pi / 2``. Let ``g(x) = ln cos(sqrt(x))`` on ``[0, (pi/2)^2)``.
       Its derivative is ``g'(x) = -tan(u) / (2 u)`` with ``u = sqrt(x)``, and ``tan(u) / u``
       increases on ``(0, pi/2)``: its derivative is ``(2 u - sin(2 u)) / (2 u^2 cos^2 u) > 0``.
       So ``g'`` decreases, ``g`` is concave, and a concave ``g`` with ``g(0) = 0`` is
       subadditive: ``g(theta^2 + phi^2) <= g(theta^2) + g(phi^2)``, which is
       ``ln cos(r) <= ln cos(theta) + ln cos(phi)``. On the disc ``r <= t < pi/2`` then
       ``cos(theta) cos(phi) >= cos(r) >= cos(t) > 0``, so the tilt is at most ``t`` (equality
       on the axes, ``theta = 0`` or ``phi = 0``: the disc touches the true set there).
    2. A polygon inscribed in the disc (:func:`tilt_polygon`) lies inside it: it is the convex
       hull of its vertices, points of the convex disc.
    3. So every ``z`` meeting the rows has a tilt of at most ``t``.

    The conservatism: the polygon's inradius is ``t cos(pi / N)``, a share ``1 - cos(pi / N)``
    of the radius given away between the vertices (:data:`TILT_POLYGON_SIDES` says why N = 16);
    the disc itself gives away almost nothing (at 25 deg, on the diagonal the true set reaches
    17.82 deg of pitch and roll each, the disc 17.68 deg).

    Returns
    -------
    H : ndarray, shape (N, 8) or (0, 8) without a tilt limit
    h : ndarray, shape (N,) or (0,), rad
    """
    t = design_tilt_bound(params)
    if t is None:
        return np.zeros((0, 8)), np.zeros(0)
    return tilt_polygon_rows(t)


def tilt_polygon_rows(radius: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`tilt_polygon` of ``radius`` as rows ``H z <= h`` over ``(z_1, z_5)``.

    Parameters
    ----------
    radius : float
        The disc's radius (rad for pitch and roll; the tangent of the tilt for the tilt loop's
        coordinates, :mod:`refgov.quadrotor.robust_tilt`).

    Returns
    -------
    H : ndarray, shape (N, 8)
    h : ndarray, shape (N,)
    """
    normals, offsets, _ = tilt_polygon(radius)
    H = np.zeros((normals.shape[0], 8))
    H[:, 1], H[:, 5] = normals[:, 0], normals[:, 1]
    return H, offsets


def torque_bounds(params: QuadrotorParameters) -> tuple[float, float]:
    """Largest ``|tau1|`` and ``|tau2|`` that thrusts in the design band can produce, N m.

    The band is :func:`design_thrust_bounds` (``[0, T_max]`` without margin): ``l T_max`` each for
    the '+' layout, ``sqrt(2) l T_max`` for the 'x' layout (the row of ``M_eff`` times
    ``hi`` over its positive entries plus ``lo`` over its negative ones; the rows are
    antisymmetric, so the bound is the same for ``-tau``).
    """
    M = mixing_matrix(params)
    lo, hi = design_thrust_bounds(params)
    return tuple(  # type: ignore[return-value]
        float(hi * np.clip(M[i], 0.0, None).sum() + lo * np.clip(M[i], None, 0.0).sum()) for i in (1, 2)
    )


def torque_constraint_rows(params: QuadrotorParameters) -> tuple[np.ndarray, np.ndarray]:
    """The torque limits ``|tau1| <= b1``, ``|tau2| <= b2`` (:func:`torque_bounds`) as rows over ``z``.

    They are implied by ``T_i in [0, T_max]`` and are linear in ``z`` when ``a13 = a23 = 0``
    (Eq. 34). If ``a13 != 0`` (``a23 != 0``), ``tau1`` (``tau2``) has the quadratic term
    ``a13 (theta v_x - phi v_y)`` and its two rows are left out: the set ``O_inf,Z1`` built from
    the remaining rows is then larger (still a sound outer bound of the admissible states, with
    looser box bounds). Rows are in the order ``+tau1, -tau1, +tau2, -tau2`` (present ones only).

    Returns
    -------
    H : ndarray, shape (r, 8)
    h : ndarray, shape (r,), N m
    """
    C = wrench_polynomial(params).coefficients
    bounds = torque_bounds(params)
    rows, rhs = [], []
    for axis, bound in zip((1, 2), bounds):
        if C[axis, THETA_VX] != 0.0 or C[axis, PHI_VY] != 0.0:
            continue
        lin = C[axis, 1:9]
        # The wrench polynomials of tau1, tau2 have no constant term.
        rows += [lin, -lin]
        rhs += [bound, bound]
    return np.array(rows).reshape(-1, 8), np.array(rhs)


def envelope_excess(
    params: QuadrotorParameters, thrusts: np.ndarray, theta: np.ndarray, phi: np.ndarray
) -> np.ndarray:
    """Largest excess over the flight envelope per sample: negative inside, the margin left.

    Parameters
    ----------
    params : QuadrotorParameters
    thrusts : ndarray, shape (..., 4)
        Rotor thrusts, N.
    theta, phi : ndarray, shape (...)
        Pitch and roll, rad.

    Returns
    -------
    ndarray, shape (...)
        ``max(-T_i, T_i - T_max, |theta| - theta_max, |phi| - phi_max)`` and, with a tilt limit,
        ``acos(cos(theta) cos(phi)) - tilt_max``, in the unit of each constraint (N for thrusts,
        rad for angles). The envelope is the true one, without the design margins.
    """
    T = np.asarray(thrusts, dtype=float)
    theta = np.asarray(theta, dtype=float)
    phi = np.asarray(phi, dtype=float)
    parts = [
        np.max(-T, axis=-1),
        np.max(T - params.T_max, axis=-1),
        np.abs(theta) - params.theta_max,
        np.abs(phi) - params.phi_max,
    ]
    if params.tilt_max is not None:
        parts.append(tilt_angle(theta, phi) - params.tilt_max)
    return np.max(np.stack(np.broadcast_arrays(*parts), axis=-1), axis=-1)


def tilt_angle(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """The tilt of the thrust axis from the vertical, ``acos(cos(theta) cos(phi))``, rad (ZYX Euler angles)."""
    return np.arccos(np.clip(np.cos(theta) * np.cos(phi), -1.0, 1.0))


def envelope_violation(
    params: QuadrotorParameters, thrusts: np.ndarray, theta: np.ndarray, phi: np.ndarray
) -> np.ndarray:
    """Largest violation of the flight envelope per sample, ``max(envelope_excess, 0)``.

    Shapes and units as :func:`envelope_excess`; 0 inside the envelope.
    """
    return np.maximum(envelope_excess(params, thrusts, theta, phi), 0.0)
