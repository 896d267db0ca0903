"""First-order motors inside the tilt design: the lag states, the leads, and what is left, bounded.

A vehicle with a motor time constant ``tau_m`` lags every rotor's thrust, ``T' = (T_c - T) /
tau_m`` (:class:`refgov.flight.plants.nonlinear.NonlinearPlant`). The mixer is constant and
linear, so the applied collective and torques ``W = M T`` lag the commanded ones ``W_c = M T_c``
alike. With ``tau_m`` the tilt loop (:class:`refgov.quadrotor.tilt_loop.TiltLaw`) takes the
applied torques (a flight controller has them from its rotor speeds), and the tilt design
(:mod:`refgov.quadrotor.robust_tilt`) carries two lag states:

- **pitch and roll: lag states, exact.** ``a = (t_x'', -t_y'')`` is what the applied torques
  give (:func:`refgov.quadrotor.tilt_loop.tilt_acceleration`). ``t''`` is affine in the torques,
  so ``a' = (t''(tau_c) - a) / tau_m + rho``, ``rho`` the lag states' rate with the torques held
  (:func:`refgov.quadrotor.tilt_loop.held_torque_jerk`: attitude and rates only, no wind). The
  law asks for ``t''(tau_c) = u - tau_m rho``, ``u`` the torque laws of Eqs. (19), (29), so
  ``a' = (u - a) / tau_m`` exactly: the design model of
  :func:`refgov.quadrotor.closed_loop.lagged_closed_loop_matrices` with no residual. The price
  is in the commanded thrusts: torques that differ from the law's by ``J (q', p')``-changes of at
  most ``tau_m |rho|`` (``|G^-1| n_z <= 1``), ``rho`` enclosed by
  :func:`refgov.quadrotor.tilt_mismatch.held_torque_drift`;
- **yaw torque: led, exact.** The law commands ``tau_3c = tau_3d + tau_m tau_3d'``, the yaw
  law's rate computed from the state and the applied torques, so ``e = tau_3a - tau_3d`` obeys
  ``e' = -e / tau_m`` from ``e(0) = 0``: the yaw loop is the lag-free one. The lead's share of
  the commanded yaw torque is bounded below (:attr:`LagErrors.yaw_lead`);
- **collective: a bounded error.** Its lead would need ``v'``, which the wind moves. A command
  ``x_c`` that is absolutely continuous (the collective does not depend on the governed
  reference, which jumps at the samples) and a lag started at it give ``e = x_a - x_c`` with
  ``e' = -e / tau_m - x_c'``, so ``|e| <= tau_m sup |x_c'|``. The error enters ``v_z'`` as ``e_c
  n_z`` (the altitude loop's input, ``extra_inputs[1]`` of
  :func:`refgov.quadrotor.mismatch.yaw_altitude_bounds`) and the horizontal accelerations as
  ``e_c n_z t`` (the velocity residuals' ``t a_z`` term, with the altitude command's bound
  widened by ``e_c``, as :func:`refgov.quadrotor.tilt_mismatch.tilt_bounds` does with
  ``extra_inputs[1]``).

**The commands' rates.** ``c_c = (g + D_z + a_z) / n_z`` with ``D_z = (R D R^T v)_z``, ``a_z =
-k_z (z - z_r) - k_vz v_z``, so ``c_c' = (D_z' + a_z') / n_z - c_c n_z' / n_z``, with ``|n_z'| =
|(R (q, -p, 0))_z| <= s |(p, q)|`` (``s`` the sine of the region's largest tilt, ``n_z >= n`` its
cosine), ``|D_z| <= d s |v|``, ``|D_z'| <= d ((1 + s) |Omega| |v| + s |v'|)`` (``d = max(d_x,
d_y)``, ``R' = R [Omega]x``), ``|a_z'| <= k_z |v_z| + k_vz |v_z'|`` and ``|v_z'| <= |a_z| + |(K
w)_z| + e_c``. The last term puts ``e_c`` on both sides: ``e_c <= tau_m (X + (k_vz + d s) e_c /
n)`` is solved for ``e_c`` (it needs ``tau_m (k_vz + d s) < n``). The yaw law ``tau_3d / J_zz =
-k_psi psi - k_r r + p q (J_yy - J_xx) / J_zz`` moves at most ``k_psi |psi'| + k_r |r'| + 2 |(p,
q)| |Omega'|_h |J_yy - J_xx| / J_zz`` with ``|psi'| <= (|q sin phi| + |r|) / cos theta``.

Everything here is a sup over the region the design keeps (its assumptions are checked by the
design's fixed point, like the speeds), so the bounds are derived, not fitted;
``tests/quadrotor/test_motor_lag_design.py`` checks them against the lagged rigid body.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from refgov.base.errors import ConfigError
from refgov.quadrotor.mismatch import InnerLoopGains, MismatchRegion, vertical_wind_bound
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import mixer_inverse_magnitudes, mixing_matrix
from refgov.quadrotor.tilt_mismatch import held_jerk_rate, held_torque_drift

__all__ = ["LagErrors", "RotorSpeedTerms", "SampledLagTerms", "command_gap", "heading_accel_bound", "lag_errors",
           "rotor_speed_terms", "sampled_lag_terms"]

#: Rounds of the sampled lag terms' fixed points.
ROUNDS = 12


@dataclasses.dataclass(frozen=True)
class LagErrors:
    """The collective's lag error and the yaw lead over a region (:func:`lag_errors`).

    Attributes
    ----------
    collective : float
        ``sup |c_a - c_c|``, m/s^2 (applied minus commanded collective over the mass).
    yaw_lead : float
        ``sup |tau_m tau_3d'| / J_zz``: the yaw lead's share of the commanded yaw torque, rad/s^2.
    heading_rate : float
        ``sup |psi'|``, rad/s.
    gyro_rate : float
        The gyroscopic part ``sup |((p q)' (J_yy - J_xx))| / J_zz`` of the yaw law's rate, rad/s^3.
    body_accel : float
        The bound of ``|(q', p')|_2`` the yaw bounds were computed with, rad/s^2.
    """

    collective: float
    yaw_lead: float
    heading_rate: float = 0.0
    gyro_rate: float = 0.0
    body_accel: float = 0.0


def lag_errors(params: QuadrotorParameters, region: MismatchRegion, gains: InnerLoopGains,
               tau_m: float, horizontal_rates: tuple[float, float], yaw_accel: float,
               body_accel: float, hold: float = 0.0) -> LagErrors:
    """Bound the collective's lag error and the yaw lead (module docstring).

    With a sampled loop (``hold = h``, its commands held between its samples) the collective's
    bound is ``(tau_m + h) sup |c_c'|``: the applied collective follows the held ``c_j``, so ``e
    = c_a - c_c`` has ``e' = -e / tau_m + (c_j - c_c) / tau_m - c_c'`` with ``|c_j - c_c| <= h
    sup |c_c'|``, and ``e(0) = 0``.

    Parameters
    ----------
    params : QuadrotorParameters
    region : MismatchRegion
        With ``psi``, ``r``, ``v_z``, ``a_z`` from their loops.
    gains : InnerLoopGains
        The altitude and yaw gains of the loop.
    tau_m : float
        Motor time constant, s.
    horizontal_rates : (float, float)
        Bounds of ``|v_x'|``, ``|v_y'|``, m/s^2.
    yaw_accel : float
        Bound of ``|r'|``, rad/s^2.
    body_accel : float
        Bound of ``|(q', p')|_2``, rad/s^2.
    hold : float
        The inner loop's period when it is sampled, s (0: continuous).

    Returns
    -------
    LagErrors

    Raises
    ------
    ConfigError
        If the collective's lag is too slow for the altitude loop (``tau_m (k_vz + d s) >= n``).
    """
    p = params
    n = math.cos(region.theta) * math.cos(region.phi)  # n_z = cos theta cos phi
    s = math.sqrt(max(0.0, 1.0 - n * n))
    d = max(p.d_x, p.d_y)
    pq = region.rate * math.sqrt(2.0)  # |(p, q)|_2 within the box |p|, |q| <= rate
    omega = math.hypot(pq, region.r)
    speed = math.sqrt(region.vx ** 2 + region.vy ** 2 + region.vz ** 2)
    vz_rate = region.az + vertical_wind_bound(p, region)  # without e_c
    accel = math.sqrt(horizontal_rates[0] ** 2 + horizontal_rates[1] ** 2 + vz_rate ** 2)
    c_max = (p.g + d * s * speed + region.az) / n
    known = (d * ((1.0 + s) * omega * speed + s * accel) + gains.k_z * region.vz
             + gains.k_vz * vz_rate) / n + c_max * s * pq / n
    lagged = tau_m + float(hold)
    gain = lagged * (gains.k_vz + d * s) / n
    if gain >= 1.0:
        raise ConfigError(f"the motor lag tau_m = {tau_m:g} s is too slow for the altitude loop's bound "
                          f"((tau_m + h) (k_vz + d sin) / n_z = {gain:.3g} >= 1)")
    e_c = lagged * known / (1.0 - gain)
    psi_rate = (min(region.coning, region.rate * math.sin(region.phi)) + region.r) / math.cos(region.theta)
    gyro_rate = 2.0 * pq * body_accel * abs(p.J_yy - p.J_xx) / p.J_zz
    yaw_cmd_rate = gains.k_psi * psi_rate + gains.k_r * yaw_accel + gyro_rate
    return LagErrors(collective=float(e_c), yaw_lead=float(tau_m * yaw_cmd_rate), heading_rate=float(psi_rate),
                     gyro_rate=float(gyro_rate), body_accel=float(body_accel))


def heading_accel_bound(region: MismatchRegion, body_accel: float, yaw_accel: float) -> float:
    """A bound of ``|psi''|`` over the region, ``psi' = (q sin phi + r cos phi) / cos theta``.

    ``psi'' = [(q' s_phi + q c_phi phi' + r' c_phi - r s_phi phi') c_theta + (q s_phi + r c_phi)
    s_theta theta'] / c_theta^2``, term by term with ``|phi'| <= |p| + (|q| s_phi + |r|) t_theta``,
    ``|theta'| <= |q| + |r| s_phi``, ``|q'| <= body_accel`` and ``|r'| <= yaw_accel``.

    Parameters
    ----------
    region : MismatchRegion
    body_accel : float
        Bound of ``|(q', p')|_2``, rad/s^2.
    yaw_accel : float
        Bound of ``|r'|``, rad/s^2.

    Returns
    -------
    float
        rad/s^2.
    """
    sf, ct, st = math.sin(region.phi), math.cos(region.theta), math.sin(region.theta)
    q, r = region.rate, region.r
    phi_rate = region.rate + (q * sf + r) * st / ct
    theta_rate = q + r * sf
    return float(((body_accel * sf + q * phi_rate + yaw_accel + r * sf * phi_rate)
                  + (q * sf + r) * st * theta_rate / ct) / ct)


@dataclasses.dataclass(frozen=True)
class SampledLagTerms:
    """What a sampled loop adds to the lagged design (:func:`sampled_lag_terms`).

    Attributes
    ----------
    lag_channel : (float, float)
        Sup of the lag channels' disturbance (lon, lat), rad/s^3: 0 at the loop's samples,
        at most linear in between (a sawtooth), against the continuous law ``u(z(t))``.
    held_channel : (float, float)
        The same against the law held from the last sample, ``u(z_j)`` (the design model of a
        sampled loop, :mod:`refgov.core.sets.held`): the law's own motion ``U / tau_m`` left
        out, rad/s^3.
    yaw_error : float
        Sup of the yaw torque's error over ``J_zz``, rad/s^2.
    gap : (float, float)
        Sup of ``|u(z) - a|`` per axis, rad/s^2.
    drift : (float, float)
        ``D_c``: the drift of ``t''`` with the commanded torques held, rad/s^3.
    lag_rate : float
        Sup of ``|a'|``, rad/s^3.
    """

    lag_channel: tuple[float, float]
    held_channel: tuple[float, float]
    yaw_error: float
    gap: tuple[float, float]
    drift: tuple[float, float]
    lag_rate: float


def sampled_lag_terms(params: QuadrotorParameters, region: MismatchRegion, law_rates: tuple[float, float],
                      spread: tuple[float, float], tau_m: float, period: float, accel: float,
                      lag_rate: float, rho: tuple[float, float], errors: LagErrors,
                      gains: InnerLoopGains, yaw_accel: float, yaw_error: float) -> SampledLagTerms:
    """A sampled loop with motor lag: the lag channels' disturbance and the yaw torque's error.

    At its samples ``t_j`` (period ``h``) the law asks for ``Phi(x_j, tau_c) = u(z_j) - tau_m
    rho(x_j)`` (``Phi`` the ``t''`` that torques give, affine in them) and holds ``tau_c``. With
    the torques' lag, ``a = Phi(x, tau_a)`` obeys ``a' = rho(x) + (Phi(x, tau_c) - a) / tau_m``
    (module docstring), so between samples

        a' = (u(z) - a) / tau_m + eps,
        eps = [u(z_j) - u(z) + Phi(x, tau_c) - Phi(x_j, tau_c)] / tau_m + [rho(x) - rho(x_j)],

    with ``eps = 0`` at ``t_j`` and ``|eps'| <= (U + D_c) / tau_m + sup |rho'|``, so ``|eps| <= (t
    - t_j)`` times that: ``U`` the torque laws' rate
    (:func:`refgov.quadrotor.sampled_loop.law_rate_bounds`), ``D_c`` the drift of ``t''`` with
    the commanded torques held (:func:`refgov.quadrotor.tilt_mismatch.held_torque_drift`),
    ``rho'`` by :func:`refgov.quadrotor.tilt_mismatch.held_jerk_rate`. The arguments they need:
    ``e = u - a`` has ``e' = -e / tau_m + u' - eps`` and the design's rows keep ``|e| <= spread``
    at the governor's samples (the reference, which moves ``u``, is held between them), so ``|u
    - a| <= max(spread, tau_m (U + eps))`` and ``|a'| <= that / tau_m + eps``; ``|Phi(x_j,
    tau_c)| <= |a| + |u - a| + tau_m |rho|``, and ``h D_c`` more while the command is held.
    ``eps`` is assumed and grown until what it implies is within it. A design model that holds
    the law itself from the sample (:mod:`refgov.core.sets.held`) has ``a' = (u(z_j) - a) /
    tau_m + eps_h``, ``eps_h`` the same without the law's bracket: ``|eps_h| <= (t - t_j) (D_c /
    tau_m + sup |rho'|)`` (``held_channel``).

    The yaw torque is led at the samples, ``tau_3c = tau_3d(x_j) + tau_m tau_3d'(x_j)``, so ``e =
    tau_3a - tau_3d`` obeys ``e' = -e / tau_m + [tau_3d(x_j) - tau_3d(x)] / tau_m + [tau_3d'(x_j)
    - tau_3d'(x)]``. The brackets vanish at the sample and grow by at most ``s`` times ``sup
    |tau_3d'| / tau_m + sup |tau_3d''|`` for the law's part ``J_zz (-k_psi psi - k_r r)`` (``|psi''|``
    by :func:`heading_accel_bound`, ``|r''|`` below); the gyroscopic part ``p q (J_yy - J_xx)``
    keeps ``2 sup`` of its rate. So ``|e| <= h (sup |tau_3d'| + tau_m sup |tau_3d''|) + 2 tau_m sup
    |gyro'|``; ``e / J_zz`` enters ``r'``, and ``|r''| <= k_psi sup |psi'| + k_r sup |r'| + 2 sup |e|
    / (tau_m J_zz)`` (``|e'| <= 2 sup |e| / tau_m`` from the same equation).

    Parameters
    ----------
    params : QuadrotorParameters
    region : MismatchRegion
        With ``psi``, ``r`` from the yaw loop.
    law_rates : (float, float)
        ``U`` per axis, rad/s^3.
    spread : (float, float)
        The rows' bound of ``|a - u(z)|`` per axis, rad/s^2.
    tau_m, period : float
        Motor time constant and the loop's period ``h``, s.
    accel : float
        Bound of each component of ``t''``, rad/s^2.
    lag_rate : float
        The tube's bound of ``|a'|``, rad/s^3.
    rho : (float, float)
        Bounds of the held-torque jerk, rad/s^3.
    errors : LagErrors
        The yaw lead and heading rate (:func:`lag_errors`).
    gains : InnerLoopGains
    yaw_accel : float
        Bound of ``|r'|``, rad/s^2.
    yaw_error : float
        The assumed bound of the yaw torque's error over ``J_zz`` (it enters ``r''``), rad/s^2.

    Returns
    -------
    SampledLagTerms

    Raises
    ------
    ConfigError
        When the bounds do not settle (the loop's period is too long for the lag).
    """
    U, h = law_rates, float(period)
    eps = (0.0, 0.0)
    for _ in range(ROUNDS):
        gap = tuple(max(spread[k], tau_m * (U[k] + eps[k])) for k in range(2))
        rate = min(lag_rate, max(gap[k] / tau_m + eps[k] for k in range(2)))
        base = accel + max(gap) + tau_m * max(rho)
        commanded = 1.1 * base + 1.0
        for _ in range(ROUNDS):
            drift = held_torque_drift(params, region, commanded, yaw_accel)
            if base + h * max(drift) <= commanded:
                break
            commanded = 1.1 * (base + h * max(drift))
        else:
            raise ConfigError(f"the sampled, lagged tilt loop's commanded t'' found no bound at h = {h:g} s "
                              "(raise inner_rate_hz)")
        yaw_jerk = gains.k_psi * errors.heading_rate + gains.k_r * yaw_accel + 2.0 * yaw_error / tau_m
        rho_rate = held_jerk_rate(params, region, accel, rate, yaw_accel, yaw_jerk)
        need = tuple(h * (U[k] + drift[k]) / tau_m + h * rho_rate[k] for k in range(2))
        if need[0] <= eps[0] and need[1] <= eps[1]:
            break
        eps = (max(eps[0], 1.05 * need[0]), max(eps[1], 1.05 * need[1]))
    else:
        raise ConfigError(f"the sampled, lagged tilt loop's lag-channel bound did not settle at h = {h:g} s "
                          "(raise inner_rate_hz)")
    # The yaw torque's error: e' = -e / tau_m + driver, the driver 0 at the sample and at most
    # s (Y / tau_m + Y2) after it for the law's part (Y = sup |tau_3d'|, Y2 = sup |tau_3d''|)
    # and 2 sup |gyro'| for the gyroscopic part's lead (docstring).
    law_second = gains.k_psi * heading_accel_bound(region, errors.body_accel, yaw_accel) + gains.k_r * yaw_jerk
    yaw = h * (errors.yaw_lead / tau_m + tau_m * law_second) + 2.0 * tau_m * errors.gyro_rate
    # Against the held law u(z_j) the bracket u(z_j) - u(z) is the design model's own (exact).
    held = tuple(h * drift[k] / tau_m + h * rho_rate[k] for k in range(2))
    return SampledLagTerms(lag_channel=(float(need[0]), float(need[1])),
                           held_channel=(float(held[0]), float(held[1])),
                           yaw_error=float(yaw),
                           gap=(float(gap[0]), float(gap[1])), drift=(float(drift[0]), float(drift[1])),
                           lag_rate=float(rate))


def command_gap(params: QuadrotorParameters, tau_m: float, gap: tuple[float, float], rho: tuple[float, float],
                errors: LagErrors, yaw_error: float, collective_error: float) -> np.ndarray:
    """Per rotor, the bound of ``|T* - T_j|`` at the loop's samples: the thrust-lag command minus
    the applied thrust (:func:`rotor_speed_terms`' docstring), N.

    Parameters
    ----------
    params : QuadrotorParameters
    tau_m : float
        Motor time constant, s.
    gap : (float, float)
        Bounds of ``|u - a|`` per axis at the samples, rad/s^2.
    rho : (float, float)
        Bounds of the held-torque jerk, rad/s^3.
    errors : LagErrors
        The yaw lead.
    yaw_error : float
        Bound of the yaw torque's lag error over ``J_zz``, rad/s^2.
    collective_error : float
        Bound of ``|c_c - c_a|``, m/s^2.

    Returns
    -------
    ndarray, shape (4,)
    """
    p = params
    share = mixer_inverse_magnitudes(p)
    tilt = math.sqrt(2.0) * (max(gap) + tau_m * max(rho))
    return (share[:, 0] * p.m * collective_error + share[:, 1] * p.J_xx * tilt
            + share[:, 2] * p.J_yy * tilt + share[:, 3] * p.J_zz * (errors.yaw_lead + yaw_error))


@dataclasses.dataclass(frozen=True)
class RotorSpeedTerms:
    """What lagged rotor *speeds*, led by the speed law of :func:`rotor_speed_terms`, add to the
    thrust lag the design carries.

    Attributes
    ----------
    thrust_gap : ndarray, shape (4,)
        Per rotor, the bound of ``|T* - T|`` at the loop's samples (the thrust-lag command minus
        the applied thrust), N.
    command_excess : ndarray, shape (4,)
        Per rotor, how far the speed command's thrust ``k omega_c^2`` may exceed ``T*``, N.
    thrust_rate : ndarray, shape (4,)
        Per rotor, the peak of the residual ``r_i >= 0`` of ``T_i'`` over a hold (it rises from
        0 at each sample, at most linearly), N/s.
    lag_channel : float
        Peak it adds to each lag channel's disturbance (a sawtooth), rad/s^3.
    collective : float
        Bound it adds to the collective's lag error, m/s^2.
    yaw_error : float
        Bound it adds to the yaw torque's error over ``J_zz``, rad/s^2.
    """

    thrust_gap: np.ndarray
    command_excess: np.ndarray
    thrust_rate: np.ndarray
    lag_channel: float
    collective: float
    yaw_error: float


def rotor_speed_terms(params: QuadrotorParameters, region: MismatchRegion, tau_m: float, period: float,
                      floor: float, gap: tuple[float, float], rho: tuple[float, float],
                      errors: LagErrors, yaw_error: float, collective_error: float) -> RotorSpeedTerms:
    """Bound what lagged rotor *speeds* (RotorPy's motors) add to the thrust lag, with a speed lead.

    RotorPy lags each rotor's speed, ``omega' = (omega_c - omega) / tau_m``, with thrust ``T = k
    omega^2``. At its samples the loop computes the thrust-lag command ``T*`` (the tilt law with
    its leads, as for lagged thrusts) and commands the speed where the thrust curve's tangent at
    the measured speed ``omega_j`` reaches it, ``omega_c = (omega_j^2 + T* / k) / (2 omega_j)``,
    held until the next sample. With ``Delta = omega_c - omega_j = (T* - T_j) / (2 k omega_j)``
    the held speed moves as ``omega - omega_j = Delta (1 - e^(-s / tau_m))`` (``s`` the time
    since the sample), so exactly

        T' - (T* - T) / tau_m = k Delta^2 (1 - e^(-2 s / tau_m)) / tau_m  in [0, s (T* - T_j)^2 / (2 F tau_m^2)],

    0 at the sample and at most linear in ``s`` (a sawtooth), when ``T_j >= F``. The command's
    own thrust is ``k omega_c^2 = T* + k Delta^2 <= T* + (T* - T_j)^2 / (4 F)``: the upper thrust
    rows keep that margin. The design's lower rows keep ``T* >= F``; then ``omega_c >= sqrt(T* /
    k)`` (the tangent lies above the concave ``sqrt``) and the speed, between ``omega_j`` and
    ``omega_c``, stays at least ``sqrt(F / k)``: every thrust is at least ``F``.

    ``|T* - T_j|`` per rotor is ``|M^-1 (W* - W_a)|`` at the sample: the collective's share ``m
    |c_c - c_a|`` (its lag error); the pitch and roll torques' ``J |G^-1| n_z |Phi(x_j, tau_c) -
    a_j|``, ``|Phi(x_j, tau_c) - a_j| = |u - tau_m rho - a| <= |u - a| + tau_m |rho|`` and
    ``|G^-1| n_z <= 1`` (2-norm: ``sqrt 2`` times a per-axis bound); the yaw torque's ``J_zz
    (yaw_lead + e)`` (the lead plus the lag error).

    The residual moves the applied wrench by ``M r``: the lag states ``t'' = (G (q', p') - f) /
    n_z`` by at most ``|J^-1 (M r)_(1, 2)|_2 / n_z^2`` (``|G| <= 1 / n_z``), a sawtooth like
    ``r``; the collective by ``sum r / m`` and the yaw torque by ``(M r)_3``, whose errors (``e' =
    -e / tau_m + ...``) gain ``tau_m`` times those at their peak. Each row of ``M r`` is bounded
    using the one sign of ``r`` (its positive and its negative coefficients apart).

    Parameters
    ----------
    params : QuadrotorParameters
    region : MismatchRegion
        The design's region (its tilt bounds ``n_z``).
    tau_m, period : float
        Motor time constant and the inner loop's period ``h``, s.
    floor : float
        ``F``, the lowest thrust-lag command the design keeps, N (``> 0``).
    gap : (float, float)
        Bounds of ``|u - a|`` per axis at the samples, rad/s^2.
    rho : (float, float)
        Bounds of the held-torque jerk, rad/s^3.
    errors : LagErrors
        The yaw lead.
    yaw_error : float
        Bound of the yaw torque's lag error over ``J_zz``, rad/s^2.
    collective_error : float
        Bound of ``|c_c - c_a|``, m/s^2.

    Returns
    -------
    RotorSpeedTerms
    """
    p = params
    h = float(period)
    M = mixing_matrix(p)
    thrust_gap = command_gap(p, tau_m, gap, rho, errors, yaw_error, collective_error)
    square = thrust_gap * thrust_gap / float(floor)
    rate = h * square / (2.0 * tau_m * tau_m)

    def one_signed(row: np.ndarray) -> float:
        return float(max(np.sum(np.where(row > 0.0, row, 0.0) * rate), np.sum(np.where(row < 0.0, -row, 0.0) * rate)))

    nz = math.cos(region.theta) * math.cos(region.phi)
    lag_channel = math.hypot(one_signed(M[1]) / p.J_xx, one_signed(M[2]) / p.J_yy) / (nz * nz)
    return RotorSpeedTerms(thrust_gap=thrust_gap, command_excess=square / 4.0, thrust_rate=rate,
                           lag_channel=float(lag_channel), collective=float(tau_m * one_signed(M[0]) / p.m),
                           yaw_error=float(tau_m * one_signed(M[3]) / p.J_zz))
