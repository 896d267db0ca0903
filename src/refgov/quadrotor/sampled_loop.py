"""The tilt loop sampled at ``inner_rate_hz``: what sampling adds to the continuous loop's bounds.

An autopilot evaluates its inner loop at the instants ``t_j = j h`` (``h = 1 / inner_rate_hz``,
``Ts / h`` whole) and holds the rotor commands in between. Against the continuous tilt loop of
:mod:`refgov.quadrotor.tilt_mismatch` (whose design model has ``t'' = u(z)``, the paper's torque
laws over the inertia), the sampled loop differs in four places. Each is bounded over the region
and enters the design model as a disturbance, so the robust sets of
:mod:`refgov.quadrotor.robust_tilt` cover the sampled loop:

1. **Rate channels.** The torques are held, so ``t''(t) = Phi(X(t), tau_j)`` with
   ``Phi(X(t_j), tau_j) = u(z(t_j))`` (the law is exact at its samples). Hence

       t''(t) - u(z(t)) = [Phi(X(t), tau_j) - Phi(X(t_j), tau_j)] + [u(z(t_j)) - u(z(t))],

   at most ``h (D + U)`` per component, with ``D`` the drift of ``t''`` under held torques
   (:func:`refgov.quadrotor.tilt_mismatch.held_torque_drift`) and ``U = sup |u'|`` along the
   disturbed design model, ``u' = K_v v' + K_t t' + K_r t''`` (the reference is held inside a
   sample), bounded by ``sum_j |K_j| sup |z_j'|`` (:func:`law_rate_bounds`). The design model
   holds the law itself from each sample (:func:`refgov.quadrotor.robust_model.held_split`,
   exact), so its reach carries only the drift bracket, a sawtooth of height ``h D``; the
   continuous model with the rate coordinates' disturbance ``delta = h (D + U)`` bounds the
   derivatives between the governor's instants (both models hold for the same trajectories).
2. **Yaw.** ``tau_3`` held: ``r' = -k_psi psi_j - k_r r_j + (p_j q_j - p q)(J_yy - J_xx) / J_zz``,
   the continuous loop's plus ``e_r``, ``|e_r| <= h (k_psi sup|psi'| + k_r sup|r'| + rate
   sup|Omega'_xy| |J_yy - J_xx| / J_zz)``, with ``psi' = r + u_1`` and ``|(pq)'| = |(q, p) .
   (p', q')|``.
3. **Altitude.** The collective ``c_j`` held: ``v_z' = c_j n_z(t) - g - (K (v - w))_z(t) = a_z +
   (K w)_z + e_z`` with ``e_z = c_j (n_z(t) - n_z(t_j)) + [(K v)_z + a_z](t_j) - [(K v)_z +
   a_z](t)``, so ``|e_z| <= h (c_max sin(tilt) rate + d_max (2 |Omega| |v| + |v'|) + k_z
   sup|v_z| + k_vz sup|v_z'|)`` (``|n_z'| <= sin(tilt) |(p, q)|``, ``|K'| <= 2 d_max |Omega|``).
4. **Velocity channels.** ``c_j n_h(t) = c_j n_z(t) t(t) = (g + (K v)_z + a_z + e_z)(t) t(t)``
   exactly, so the continuous residual with ``a_z`` widened by ``e_z``
   (``tilt_bounds(..., extra_inputs=(e_r, e_z))``).

The commanded rotor thrusts are the continuous law's at ``z(t_j)`` and are held: the thrust rows,
which the continuous bound keeps at every instant, keep them.

``e_r`` and ``e_z`` depend on the bounds they widen; :func:`sampled_loop_bounds` finds them by a
fixed point that stops once the bounds they imply are no larger than the ones assumed (the
first-exit argument of :mod:`refgov.quadrotor.robust`: while the assumed bounds hold, the implied
ones, which are smaller, do). ``delta`` depends on the tube's derivative bounds; the design's own
fixed point (:func:`refgov.quadrotor.robust_tilt.compute_tilt_design`) closes it the same way.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from refgov.base.errors import ConfigError
from refgov.quadrotor.control import wrench_polynomial
from refgov.quadrotor.mismatch import InnerLoopGains, vertical_wind_bound
from refgov.quadrotor.model import MONOMIALS
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.tilt_mismatch import TiltBounds, held_torque_drift, tilt_bounds

__all__ = ["SampledTerms", "inner_period", "law_rate_bounds", "sampled_loop_bounds"]

#: Rounds of the yaw/altitude fixed point.
ROUNDS = 12


@dataclasses.dataclass(frozen=True)
class SampledTerms:
    """What a sampled inner loop adds (module docstring).

    Attributes
    ----------
    period : float
        ``h``, s.
    yaw_input, vertical_input : float
        ``e_r`` (rad/s^2) and ``e_z`` (m/s^2).
    drift : (float, float)
        ``D`` per component of ``t''``, rad/s^3.
    """

    period: float
    yaw_input: float
    vertical_input: float
    drift: tuple[float, float]


def inner_period(params: QuadrotorParameters, inner_rate_hz: float) -> float:
    """``h = Ts / round(Ts * inner_rate_hz)``, s; a ConfigError unless ``Ts * rate`` is whole.

    Parameters
    ----------
    params : QuadrotorParameters
    inner_rate_hz : float
        The inner loop's rate, Hz.

    Returns
    -------
    float
    """
    n = params.Ts * float(inner_rate_hz)
    if abs(n - round(n)) > 1e-9 or round(n) < 1:
        raise ConfigError(f"'disturbance.inner_rate_hz' = {inner_rate_hz!r} must make Ts * rate a positive "
                          f"whole number (Ts = {params.Ts} s).")
    return params.Ts / round(n)


def _law_gains(params: QuadrotorParameters) -> tuple[np.ndarray, np.ndarray]:
    """``K`` of ``u_lon = K . z`` and ``u_lat`` (8,) over the design state (linear: A = B = 0)."""
    W = wrench_polynomial(params).coefficients
    out = []
    for row, inertia in ((W[2], params.J_yy), (W[1], params.J_xx)):
        K = np.zeros(8)
        for k, e in enumerate(MONOMIALS):
            if row[k] == 0.0:
                continue
            if e.sum() != 1:
                raise ConfigError("the sampled tilt loop's bound needs torque laws linear in the design "
                                  "state (A = B = 0)")
            K[int(np.flatnonzero(e)[0])] = row[k] / inertia
        out.append(K)
    return out[0], out[1]


def law_rate_bounds(params: QuadrotorParameters, rates: np.ndarray) -> tuple[float, float]:
    """``U``: bounds of ``|u_lon'|`` and ``|u_lat'|`` given ``|z_j'| <= rates_j`` (8,).

    The reference does not move inside a sample, so its column is left out.

    Parameters
    ----------
    params : QuadrotorParameters
    rates : ndarray, shape (8,)
        Bounds of ``|z_j'|`` in the design state ``[v_x, t_x, t_x', v_lon, v_y, -t_y, -t_y', v_lat]``.

    Returns
    -------
    (float, float)
        rad/s^3.
    """
    K_lon, K_lat = _law_gains(params)
    moving = np.ones(8)
    moving[[3, 7]] = 0.0
    r = np.asarray(rates, dtype=float) * moving
    # Elementwise products and NumPy's own sum (no BLAS): the same bits on every machine.
    return float(np.sum(np.abs(K_lon) * r)), float(np.sum(np.abs(K_lat) * r))


def sampled_loop_bounds(params: QuadrotorParameters, omega: float, wind: tuple[float, float],
                        speeds: tuple[float, float], gains: InnerLoopGains, widen: float,
                        period: float, accel: float, horizontal_accel: float) -> tuple[TiltBounds, SampledTerms]:
    """The tilt bounds of a loop sampled every ``period`` s, and the terms sampling adds.

    Parameters
    ----------
    params, omega, wind, speeds, gains, widen
        As for :func:`refgov.quadrotor.tilt_mismatch.tilt_bounds`.
    period : float
        ``h``, s.
    accel : float
        Assumed bound of ``|t_x''|``, ``|t_y''|``, rad/s^2.
    horizontal_accel : float
        Assumed bound of ``|v_h'|``, m/s^2.

    Returns
    -------
    TiltBounds, SampledTerms

    Raises
    ------
    ConfigError
        When the yaw/altitude fixed point does not settle.
    """
    p = params
    h = float(period)
    e_r = e_z = 0.0
    for _ in range(ROUNDS):
        fb = tilt_bounds(p, omega, wind, speeds, gains, widen, extra_inputs=(e_r, e_z))
        reg = fb.region
        kappa = max(1.0 / math.cos(reg.theta) - 1.0, 1.0 - math.cos(reg.phi))
        u1 = min(reg.coning, reg.rate * math.sin(reg.phi)) / math.cos(reg.theta) + kappa * reg.r
        omega_xy_dot = _body_accel_bound(p, fb, accel)
        need_r = h * (gains.k_psi * (reg.r + u1) + gains.k_r * fb.yaw_accel
                      + reg.rate * omega_xy_dot * abs(p.J_yy - p.J_xx) / p.J_zz)
        tilt = math.acos(math.cos(reg.theta) * math.cos(reg.phi))
        nz_min = math.cos(reg.theta) * math.cos(reg.phi)
        d_max = max(p.d_x, p.d_y)
        speed = math.sqrt(reg.vx ** 2 + reg.vy ** 2 + reg.vz ** 2)
        omega_norm = math.hypot(reg.rate, reg.r)
        vz_dot = reg.az + vertical_wind_bound(p, reg)  # |a_z + e_z + (K w)_z|: reg.az holds + e_z
        c_max = (p.g + d_max * speed + reg.az) / nz_min
        need_z = h * (c_max * math.sin(tilt) * reg.rate
                      + d_max * (2.0 * omega_norm * speed + math.hypot(horizontal_accel, vz_dot))
                      + gains.k_z * reg.vz + gains.k_vz * vz_dot)
        if need_r <= e_r and need_z <= e_z:
            drift = held_torque_drift(p, reg, accel, fb.yaw_accel)
            return fb, SampledTerms(h, e_r, e_z, drift)
        e_r, e_z = max(e_r, 1.05 * need_r), max(e_z, 1.05 * need_z)
    raise ConfigError(f"the sampled inner loop's yaw/altitude bounds did not settle at h = {h:g} s "
                      "(raise inner_rate_hz)")


def _body_accel_bound(params: QuadrotorParameters, fb: TiltBounds, accel: float) -> float:
    """``sup |(q', p')|_2`` (only ``e_r``'s gyroscopic term needs it; 0 when ``J_xx = J_yy``).

    ``(q', p') = G^-1 (n_z t'' + f)`` with ``t' = G (q, p) / n_z``: the map ``(p, q) -> t'`` has
    singular values ``1/n_z, 1/n_z^2``, so ``G``'s are ``1, 1/n_z`` and ``|G^-1| <= 1``. And ``f =
    2 n_z' t' - P R (Omega x (q, -p, 0))`` with ``|n_z'| <= sin(tilt) rate``, ``|t'| <= rate /
    n_z^2``, ``|P| = 1/n_z``: ``|f| <= 2 rate^2 sin(tilt) / n_z^2 + |Omega| rate / n_z``.
    """
    if params.J_yy == params.J_xx:
        return 0.0
    reg = fb.region
    nz_min = math.cos(reg.theta) * math.cos(reg.phi)
    sin_tilt = math.sqrt(1.0 - nz_min * nz_min)
    f_bound = 2.0 * reg.rate ** 2 * sin_tilt / nz_min ** 2 + math.hypot(reg.rate, reg.r) * reg.rate / nz_min
    return math.sqrt(2.0) * accel + f_bound
