"""What the design model leaves out of the full rigid body, bounded over the flight envelope.

The robust design (:mod:`refgov.quadrotor.robust`) treats the difference between the nonlinear
plant (:class:`refgov.flight.plants.nonlinear.NonlinearPlant`, its default inner loop) and the design
model as a bounded disturbance: on each channel of the design state's dynamics, and on the
commanded rotor thrusts. This module derives those bounds over a region of the state
(:class:`MismatchRegion`); they hold for every state in the region, at every instant. They are
computed, not fitted: interval arithmetic (:mod:`refgov.core.intervals`) over a fine partition of the
attitude, with every other variable entering affinely and bounded exactly. The region itself is
kept by the robust sets (pitch, roll and body rates within their limits, the coning rate
``|q phi|`` within a limit), the yaw and altitude states are bounded from their own loops
(input-to-state bounds with exact L1 norms), and the wind is within its bound.

**The rigid body against the design model** (``A = B = 0``, ZYX Euler angles, body rates fed
back as the paper's ``p, q``, tilt-compensated thrust ``c = (g + (K v)_z + a_z) / R_33`` with
``K = R D R^T``, ``a_z`` the altitude loop's command, yaw loop ``tau_3 = J_zz (-k_psi psi - k_r
r)``, continuous inner loop). With ``n = R e_3``, ``t_x = n_x / n_z = cos(psi) tan(theta) +
sin(psi) tan(phi) / cos(theta)`` and ``t_y = n_y / n_z = sin(psi) tan(theta) - cos(psi)
tan(phi) / cos(theta)``, the true derivatives minus the design model's (whose channels already
hold the wind ``d_x w_x``, ``d_y w_y``) are

- ``v_x'``: ``g (t_x - theta) + a_z t_x + v.(t_x K_z - K_x + d_x e_x) + w.(K_x - d_x e_x)``;
- ``v_y'``: ``g (t_y + phi) + a_z t_y + v.(t_y K_z - K_y + d_y e_y) + w.(K_y - d_y e_y)``;
- ``theta'``: ``q (cos phi - 1) - r sin phi``; ``phi'``: ``(q sin phi + r cos phi) tan theta``;
- ``q'``: ``r p (J_zz - J_xx) / J_yy``; ``p'``: ``-q r (J_zz - J_yy) / J_xx``;

and the commanded collective exceeds Eq. (10)'s by ``Delta c = g (1/R_33 - 1) + a_z / R_33 +
v.(K_z / R_33 + (d_x theta, -d_y phi, 0))``, the yaw torque by ``tau_3``, so rotor ``i``'s thrust
by ``M^-1[i,0] m Delta c + M^-1[i,3] tau_3``. (With ``psi = 0`` and no wind the velocity terms
cancel exactly, except ``d_x v_z tan(theta)``: the bounds see them only through ``psi``, ``v_z``
and the partition's width.)
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np
import scipy.linalg

from refgov.base.errors import ConfigError
from refgov.core.intervals import Interval, subdivide
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import mixing_matrix

__all__ = [
    "InnerLoopGains",
    "MismatchRegion",
    "l1_norms",
    "mismatch_bounds",
    "residual_bounds",
    "yaw_altitude_bounds",
]

#: Pieces of each attitude angle's range in the partition (the enclosure's excess shrinks like
#: 1 / pieces; 24^3 cells of a few microseconds each).
ANGLE_PIECES = 24


@dataclasses.dataclass(frozen=True)
class InnerLoopGains:
    """The nonlinear plant's own loops the bounds are derived for (its defaults).

    Attributes
    ----------
    k_z, k_vz : float
        Altitude loop, 1/s^2 and 1/s.
    k_psi, k_r : float
        Yaw loop, 1/s^2 and 1/s.
    """

    k_z: float = 9.0
    k_vz: float = 6.0
    k_psi: float = 16.0
    k_r: float = 8.0


@dataclasses.dataclass(frozen=True)
class MismatchRegion:
    """The states the bounds hold for (all magnitudes, SI units, rad).

    Attributes
    ----------
    theta, phi : float
        ``|theta|``, ``|phi|`` at most this.
    rate : float
        ``|q|, |p|``.
    coning : float
        ``|q sin(phi)|`` (the robust sets keep ``|q phi|``, which bounds it).
    vx, vy : float
        Horizontal speeds.
    wind : (float, float)
        ``|w_x|``, ``|w_y|``.
    psi, r : float
        Yaw and yaw rate (from :func:`yaw_altitude_bounds`).
    vz, az : float
        Vertical speed and the altitude loop's command (from :func:`yaw_altitude_bounds`).
    """

    theta: float
    phi: float
    rate: float
    coning: float
    vx: float
    vy: float
    wind: tuple[float, float]
    psi: float = 0.0
    r: float = 0.0
    vz: float = 0.0
    az: float = 0.0


# ---------------------------------------------------------------------------- L1 norms
def l1_norms(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """``int_0^inf |(C e^(A t) B)_ij| dt`` for a Hurwitz ``A``, with an upward safety factor.

    Each impulse response is split at its sign changes (located on a grid of 1e-2 of the
    slowest time constant and refined by Brent's method); on each lobe it keeps one sign, so the
    lobe's L1 norm is the magnitude of its integral, computed exactly by one exponential of the
    augmented matrix ``[[A, B], [0, 0]]``. Past a horizon ``T`` the Lyapunov decay
    ``||e^(A t) x||_P <= e^(-t / (2 lambda_max(P))) ||x||_P`` (``A^T P + P A = -I``) bounds the
    rest, which is added. The sum is inflated by ``1 + 1e-6`` against rounding and a sign change
    the grid could miss (two within 1e-2 of the slowest time constant). The tests compare it
    with the closed forms of a double pole.

    Returns
    -------
    ndarray, shape (outputs, inputs)
    """
    import scipy.integrate
    import scipy.optimize

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    C = np.asarray(C, dtype=float).reshape(-1, A.shape[0])
    eig, V = np.linalg.eig(A)
    if np.max(eig.real) >= 0.0:
        raise ConfigError("l1_norms needs a Hurwitz matrix")
    P = scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(A.shape[0]))
    w = np.linalg.eigvalsh(P)
    rate = 1.0 / (2.0 * float(w.max()))
    cond = math.sqrt(float(w.max()) / float(w.min()))
    T = math.log(cond * 1e12) / rate
    slow = 1.0 / float(np.min(np.abs(eig.real)))
    grid = np.arange(0.0, T + 1e-2 * slow, 1e-2 * slow)
    states = _expm_series(A, grid)  # e^(A t_k)
    out = np.zeros((C.shape[0], B.shape[1]))
    for i in range(C.shape[0]):
        for j in range(B.shape[1]):
            def h(t: float, i: int = i, j: int = j) -> float:
                return float(C[i] @ scipy.linalg.expm(A * t) @ B[:, j])

            values = np.einsum("k,tkl,l->t", C[i], states, B[:, j])
            floor = 1e-13 * max(float(np.max(np.abs(values))), 1e-300)
            signs = np.sign(values)
            nonzero = np.flatnonzero(signs != 0.0)
            cuts, slack = [0.0], 0.0
            for a_i, b_i in zip(nonzero[:-1], nonzero[1:]):
                if signs[a_i] == signs[b_i]:
                    continue
                a, b = float(grid[a_i]), float(grid[b_i])
                if b_i - a_i > 1:
                    cuts.append(float(grid[(a_i + b_i) // 2]))  # the response is 0 on the grid between
                elif h(a) * h(b) < 0.0:
                    cuts.append(scipy.optimize.brentq(h, a, b, xtol=1e-14))
                else:
                    # A sign change of round-off: cut in the middle; the sum of the two lobes'
                    # |integrals| then falls short by at most 2 (b - a) max|h| on [a, b].
                    cuts.append(0.5 * (a + b))
                    slack += 2.0 * (b - a) * max(abs(values[a_i]), abs(values[b_i]), floor)
            cuts.append(float(grid[-1]))
            # Each lobe keeps one sign: the magnitude of its exact integral is its L1 norm.
            total = 0.0
            for a, b in zip(cuts[:-1], cuts[1:]):
                total += abs(_lobe_integral(A, C[i], B[:, j], a, b))
            tail = np.linalg.norm(C[i]) * np.linalg.norm(B[:, j]) * cond * math.exp(-rate * grid[-1]) / rate
            out[i, j] = total * (1.0 + 1e-6) + slack + tail
    return out


def _lobe_integral(A: np.ndarray, c: np.ndarray, b: np.ndarray, a0: float, a1: float) -> float:
    """``int_a0^a1 c e^(A t) b dt`` exactly, with one exponential of an augmented matrix:
    ``expm([[A, b], [0, 0]] t)`` holds ``int_0^t e^(A s) b ds`` in its last column."""
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n] = b
    def integral(t: float) -> float:
        return float(c @ scipy.linalg.expm(M * t)[:n, n])
    return integral(a1) - integral(a0)


def _expm_series(A: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """``e^(A t)`` on a uniform grid, shape (len(grid), n, n): one exponential, then products
    (by doubling: the first ``2^k`` powers times the ``2^k``-th give the next ``2^k``)."""
    n = A.shape[0]
    step = scipy.linalg.expm(A * (grid[1] - grid[0])) if grid.size > 1 else np.eye(n)
    out = np.empty((grid.size, n, n))
    out[0] = np.eye(n)
    filled, power = 1, step
    while filled < grid.size:
        take = min(filled, grid.size - filled)
        out[filled:filled + take] = out[:take] @ power
        filled += take
        power = power @ power if filled < grid.size else power
    return out


@functools.lru_cache(maxsize=16)
def _loop_gains(gains: InnerLoopGains) -> tuple[np.ndarray, np.ndarray]:
    """The yaw and altitude loops' L1 gains (cached: they depend on the gains only).

    Returns ``g_yaw`` (rows ``psi, r``; columns the inputs into ``psi'`` and ``r'``) and
    ``g_vert`` (rows ``v_z, a_z``; column the input into ``v_z'``)."""
    yaw = np.array([[0.0, 1.0], [-gains.k_psi, -gains.k_r]])
    g_yaw = l1_norms(yaw, np.eye(2), np.eye(2))
    vert = np.array([[0.0, 1.0], [-gains.k_z, -gains.k_vz]])  # state (z - z_ref, v_z)
    out = np.array([[0.0, 1.0], [-gains.k_z, -gains.k_vz]])  # v_z and a_z = -k_z z - k_vz v_z
    g_vert = l1_norms(vert, np.array([[0.0], [1.0]]), out)
    g_yaw.setflags(write=False)
    g_vert.setflags(write=False)
    return g_yaw, g_vert


def vertical_wind_bound(params: QuadrotorParameters, region: MismatchRegion) -> float:
    """A bound of ``|(K w)_z|``, the wind's vertical drag, for every yaw.

    ``(K w)_z = d_x b1_z (b1 . w) + d_y b2_z (b2 . w)`` with ``|b1_z| = |sin theta|``, ``|b2_z| =
    |cos theta sin phi|`` and ``|b . w| <= |w|`` for unit ``b``."""
    speed = math.hypot(*region.wind)
    return speed * (params.d_x * math.sin(region.theta) + params.d_y * math.sin(region.phi))


def yaw_altitude_bounds(
    params: QuadrotorParameters, gains: InnerLoopGains, region: MismatchRegion,
    extra_inputs: tuple[float, float] = (0.0, 0.0),
) -> MismatchRegion:
    """The region with ``psi``, ``r``, ``v_z`` and ``a_z`` bounded from their loops.

    ``extra_inputs = (e_r, e_z)``: bounds of further inputs into ``r'`` and ``v_z'`` (a sampled
    inner loop's, :mod:`refgov.quadrotor.sampled_loop`), added to ``u_2`` and ``u_z``.

    **Yaw.** ``psi' = (q sin(phi) + r cos(phi)) / cos(theta) = r + u_1`` and ``r' = -k_psi psi -
    k_r r + u_2`` with ``u_1 = q sin(phi)/cos(theta) + r (cos(phi)/cos(theta) - 1)``, ``|u_1| <=
    coning / cos(theta_max) + kappa |r|``, ``kappa = max(1/cos(theta_max) - 1, 1 - cos(phi_max))``,
    and ``u_2 = -p q (J_yy - J_xx) / J_zz``. The plant starts with ``psi = r = 0``; while the
    region holds (``|q sin phi| <= coning``, ``|p|, |q| <= rate``) the loop's L1 gains ``g``
    give ``sup |r| <= g_r1 sup |u_1| + g_r2 sup |u_2|``, so ``|r| <= (g_r1 coning /
    cos(theta_max) + g_r2 u_2) / (1 - g_r1 kappa)`` (small gain: ``g_r1 kappa < 1``) and
    ``|psi|`` likewise. (These bounds are consequences of the others, not assumptions: they hold
    on every interval on which the angle, rate and coning bounds held.)

    **Altitude.** ``v_z' = a_z + (K w)_z`` (the altitude loop cancels everything but the wind's
    vertical drag, which it does not know), ``a_z = -k_z (z - z_ref) - k_vz v_z``: from rest at
    ``z_ref``, ``|v_z| <= g_v u_z`` and ``|a_z| <= g_a u_z`` with ``u_z`` from
    :func:`vertical_wind_bound`.

    Raises
    ------
    ConfigError
        If the small-gain condition fails (the angle limits are too large for the yaw loop).
    """
    p = params
    g_yaw, g_vert = _loop_gains(gains)
    kappa = max(1.0 / math.cos(region.theta) - 1.0, 1.0 - math.cos(region.phi))
    u2 = region.rate ** 2 * abs(p.J_yy - p.J_xx) / p.J_zz + float(extra_inputs[0])
    if g_yaw[1, 0] * kappa >= 1.0:
        raise ConfigError("the yaw loop's small-gain condition fails for these angle limits")
    u1_const = min(region.coning, region.rate * math.sin(region.phi)) / math.cos(region.theta)
    r = (g_yaw[1, 0] * u1_const + g_yaw[1, 1] * u2) / (1.0 - g_yaw[1, 0] * kappa)
    u1 = u1_const + kappa * r
    psi = g_yaw[0, 0] * u1 + g_yaw[0, 1] * u2
    u_z = vertical_wind_bound(p, region) + float(extra_inputs[1])
    vz = float(g_vert[0, 0]) * u_z
    az = float(g_vert[1, 0]) * u_z
    return dataclasses.replace(region, psi=float(psi), r=float(r), vz=vz, az=az)


# ---------------------------------------------------------------------------- interval residuals
def _cells(region: MismatchRegion, pieces: int) -> tuple[Interval, Interval, Interval]:
    """The attitude partition: (theta, phi, psi) cells as intervals of shape (pieces^3,)."""
    th = subdivide(-region.theta, region.theta, pieces)
    ph = subdivide(-region.phi, region.phi, pieces)
    ps = subdivide(-region.psi, region.psi, max(2, pieces // 3)) if region.psi > 0 else Interval.point([0.0])
    T, F, P = np.meshgrid(np.arange(th.lo.size), np.arange(ph.lo.size), np.arange(ps.lo.size),
                          indexing="ij")
    pick = lambda iv, idx: Interval(iv.lo[idx.ravel()], iv.hi[idx.ravel()])  # noqa: E731
    return pick(th, T), pick(ph, F), pick(ps, P)


def _tan_minus_identity(x: Interval) -> Interval:
    """``tan x - x``, increasing on (-pi/2, pi/2): the ends are exact (rounded outward)."""
    lo = np.nextafter(np.nextafter(np.tan(x.lo) - x.lo, -np.inf), -np.inf)
    hi = np.nextafter(np.nextafter(np.tan(x.hi) - x.hi, np.inf), np.inf)
    return Interval(lo, hi)


def _sec_minus_one(x: Interval) -> Interval:
    """``1 / cos x - 1``, even and increasing in ``|x|``: exact ends (rounded outward)."""
    a = x.abs()
    lo = np.nextafter(np.nextafter(1.0 / np.cos(a.lo) - 1.0, -np.inf), -np.inf)
    hi = np.nextafter(np.nextafter(1.0 / np.cos(a.hi) - 1.0, np.inf), np.inf)
    return Interval(np.maximum(lo, 0.0), hi)


def residual_bounds(params: QuadrotorParameters, region: MismatchRegion,
                    pieces: int = ANGLE_PIECES) -> dict[str, Any]:
    """Rigorous bounds of the channels' and the thrusts' differences over ``region``.

    See the module docstring for the expressions. For each attitude cell the velocity, wind and
    ``a_z`` terms are affine, so their largest magnitude is ``sum_j |coefficient_j| bound_j``
    with the coefficients' interval magnitudes; the attitude terms are enclosed by interval
    arithmetic, the two that cancel to first order (``tan x - x`` and ``1/cos x - 1``) by their
    monotone ends. The largest over the cells is returned.

    Returns
    -------
    dict
        ``vx``, ``vy`` (m/s^2), ``theta``, ``phi`` (rad/s), ``q``, ``p`` (rad/s^2): bounds of the
        channels' magnitudes; ``collective`` ``(lo, hi)`` of ``Delta c`` (m/s^2); ``Minv``:
        ``M_eff^-1`` (for the rotors' shares, :func:`mismatch_bounds`).
    """
    p = params
    if np.any(p.A != 0.0) or np.any(p.B != 0.0):
        raise ConfigError("model_mismatch = 'nonlinear' is derived for A = B = 0 (the paper's runs)")
    th, ph, ps = _cells(region, pieces)
    st, ct, sf, cf, sp, cp = th.sin(), th.cos(), ph.sin(), ph.cos(), ps.sin(), ps.cos()
    tt, tf = th.tan(), ph.tan()
    one = Interval.point(1.0)
    # Body axes in the world (columns of R = Rz(psi) Ry(theta) Rx(phi)).
    b1 = (cp * ct, sp * ct, -st)
    b2 = (cp * st * sf - sp * cf, sp * st * sf + cp * cf, ct * sf)
    r33 = ct * cf

    def K(a: int, b: int) -> Interval:  # K = R D R^T = d_x b1 b1^T + d_y b2 b2^T
        return p.d_x * (b1[a] * b1[b]) + p.d_y * (b2[a] * b2[b])

    sec_t = one / ct
    tf_sec = tf * sec_t  # tan(phi) / cos(theta)
    # t_x - theta = (tan theta - theta) + tan theta (cos psi - 1) + sin psi tan phi / cos theta
    tx = cp * tt + sp * tf_sec
    tx_minus = _tan_minus_identity(th) + tt * (cp - 1.0) + sp * tf_sec
    # t_y + phi = -(tan phi - phi) - tan phi (1/cos theta - 1) - tan phi/cos theta (cos psi - 1)
    #             + sin psi tan theta
    ty = sp * tt - cp * tf_sec
    ty_plus = -_tan_minus_identity(ph) - tf * _sec_minus_one(th) - tf_sec * (cp - 1.0) + sp * tt
    V = np.array([region.vx, region.vy, region.vz])
    Wd = np.array([region.wind[0], region.wind[1], 0.0])

    def affine(coefs: list[Interval], bound: np.ndarray) -> np.ndarray:
        return sum(c.magnitude() * b for c, b in zip(coefs, bound))  # type: ignore[return-value]

    Kz = [K(2, j) for j in range(3)]
    Kx = [K(0, j) for j in range(3)]
    Ky = [K(1, j) for j in range(3)]
    e = lambda i, j: 1.0 if i == j else 0.0  # noqa: E731
    vx_res = ((p.g * tx_minus).magnitude() + tx.magnitude() * region.az
              + affine([tx * Kz[j] - Kx[j] + p.d_x * e(0, j) for j in range(3)], V)
              + affine([Kx[j] - p.d_x * e(0, j) for j in range(3)], Wd))
    vy_res = ((p.g * ty_plus).magnitude() + ty.magnitude() * region.az
              + affine([ty * Kz[j] - Ky[j] + p.d_y * e(1, j) for j in range(3)], V)
              + affine([Ky[j] - p.d_y * e(1, j) for j in range(3)], Wd))
    # Delta c = g (1/R33 - 1) + a_z / R33 + v.(K_z / R33 + (d_x theta, -d_y phi, 0))
    inv33 = one / r33
    base = p.g * (inv33 - 1.0)
    extra = (inv33.magnitude() * region.az
             + affine([Kz[0] * inv33 + p.d_x * th, Kz[1] * inv33 - p.d_y * ph, Kz[2] * inv33], V))
    c_lo = float(np.min(base.lo - extra))
    c_hi = float(np.max(base.hi + extra))
    # Angle and rate channels (closed forms; coning bounds q sin(phi)).
    Phi, Theta = region.phi, region.theta
    qcone = min(region.rate * math.sin(Phi), region.coning)
    th_res = min(region.rate * (1.0 - math.cos(Phi)), region.coning * math.tan(Phi / 2.0)) + region.r * math.sin(Phi)
    ph_res = (qcone + region.r) * math.tan(Theta)
    q_res = region.r * region.rate * abs(p.J_zz - p.J_xx) / p.J_yy
    p_res = region.rate * region.r * abs(p.J_zz - p.J_yy) / p.J_xx
    Minv = np.linalg.inv(mixing_matrix(p))
    return {
        "vx": float(np.max(vx_res)), "vy": float(np.max(vy_res)),
        "theta": float(th_res), "phi": float(ph_res), "q": float(q_res), "p": float(p_res),
        "collective": (c_lo, c_hi), "Minv": Minv,
    }


# ---------------------------------------------------------------------------- the bounds
def channel_rate_bounds(params: QuadrotorParameters, region: MismatchRegion, gains: InnerLoopGains,
                        rates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the time derivatives of the angle and rate channels (the margins between
    samples need them), given bounds ``rates`` (8,) of ``|z_j'|`` in the design state.

    Differentiating the module docstring's expressions, with ``|r'| <= k_psi psi + k_r r +
    rate^2 |J_yy - J_xx| / J_zz`` (the yaw loop), ``|q'|, |p'|``, ``|theta'|``, ``|phi'|`` from
    ``rates``, and the coning bound ``c = min(rate sin(phi_max), coning)`` on ``|q sin(phi)|``:

    - ``theta``: ``|q'| (1 - cos phi_max) + c |phi'| + |r'| sin phi_max + r |phi'|``;
    - ``phi``: ``(|q'| sin phi_max + rate |phi'| + |r'| + r sin phi_max |phi'|) tan theta_max +
      (c + r) |theta'| / cos^2 theta_max``;
    - ``q``: ``(|r'| rate + r |p'|) |J_zz - J_xx| / J_yy``; ``p`` likewise.

    Returns
    -------
    lon_rate, lat_rate : ndarray, shape (3,)
        Entries 1 (angle channel) and 2 (rate channel); entry 0 is 0 (the velocity channel may
        jump, the margins treat it as rough).
    """
    p = params
    Phi, Theta, w, r = region.phi, region.theta, region.rate, region.r
    r_dot = gains.k_psi * region.psi + gains.k_r * r + w * w * abs(p.J_yy - p.J_xx) / p.J_zz
    cone = min(w * math.sin(Phi), region.coning)
    qd, th_d, pd, ph_d = rates[2], rates[1], rates[6], rates[5]
    theta = qd * (1.0 - math.cos(Phi)) + cone * ph_d + r_dot * math.sin(Phi) + r * ph_d
    phi = ((qd * math.sin(Phi) + w * ph_d + r_dot + r * math.sin(Phi) * ph_d) * math.tan(Theta)
           + (cone + r) * th_d / math.cos(Theta) ** 2)
    q = (r_dot * w + r * pd) * abs(p.J_zz - p.J_xx) / p.J_yy
    pr = (r_dot * w + r * qd) * abs(p.J_zz - p.J_yy) / p.J_xx
    return np.array([0.0, theta, q]), np.array([0.0, phi, pr])


def mismatch_bounds(params: QuadrotorParameters, region: MismatchRegion,
                    gains: InnerLoopGains | None = None) -> Any:
    """The mismatch part of :class:`refgov.quadrotor.robust.DisturbanceBounds` over ``region``.

    ``region`` is the set the robust design keeps the state in (between samples too): its
    angle, rate, coning and speed limits and the wind bound; its ``psi``, ``r``, ``v_z`` and
    ``a_z`` are recomputed here from their loops (:func:`yaw_altitude_bounds`). The channels'
    derivative bounds are left at 0: they depend on the states' rates, which the robust design
    computes and then completes with :func:`channel_rate_bounds`.

    Returns
    -------
    DisturbanceBounds
        With ``sources["mismatch"]`` holding the region (with its yaw and altitude bounds), the
        channel bounds, the collective's range and the yaw torque's bound.
    """
    from refgov.quadrotor.robust import DisturbanceBounds

    gains = gains or InnerLoopGains()
    region = yaw_altitude_bounds(params, gains, region)
    res = residual_bounds(params, region)
    Minv = res["Minv"]
    tau3 = params.J_zz * (gains.k_psi * region.psi + gains.k_r * region.r)
    c_lo, c_hi = res["collective"]
    m = params.m
    up = max(max(Minv[i, 0] * m * c_hi, Minv[i, 0] * m * c_lo) + abs(Minv[i, 3]) * tau3 for i in range(4))
    down = max(max(-Minv[i, 0] * m * c_lo, -Minv[i, 0] * m * c_hi) + abs(Minv[i, 3]) * tau3 for i in range(4))
    return DisturbanceBounds(
        lon=np.array([res["vx"], res["theta"], res["q"]]),
        lat=np.array([res["vy"], res["phi"], res["p"]]),
        eta_up=float(max(up, 0.0)), eta_down=float(max(down, 0.0)),
        sources={"mismatch": {"region": dataclasses.asdict(region), "channels": {
            k: res[k] for k in ("vx", "vy", "theta", "phi", "q", "p")},
            "collective_mps2": [c_lo, c_hi], "tau3_Nm": tau3}},
    )
