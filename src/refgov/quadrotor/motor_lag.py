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

from refgov.base.errors import ConfigError
from refgov.quadrotor.mismatch import InnerLoopGains, MismatchRegion, vertical_wind_bound
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = ["LagErrors", "lag_errors"]


@dataclasses.dataclass(frozen=True)
class LagErrors:
    """The collective's lag error and the yaw lead over a region (:func:`lag_errors`).

    Attributes
    ----------
    collective : float
        ``sup |c_a - c_c|``, m/s^2 (applied minus commanded collective over the mass).
    yaw_lead : float
        ``sup |tau_m tau_3d'| / J_zz``: the yaw lead's share of the commanded yaw torque, rad/s^2.
    """

    collective: float
    yaw_lead: float


def lag_errors(params: QuadrotorParameters, region: MismatchRegion, gains: InnerLoopGains,
               tau_m: float, horizontal_rates: tuple[float, float], yaw_accel: float,
               body_accel: float) -> LagErrors:
    """Bound the collective's lag error and the yaw lead (module docstring).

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
    gain = tau_m * (gains.k_vz + d * s) / n
    if gain >= 1.0:
        raise ConfigError(f"the motor lag tau_m = {tau_m:g} s is too slow for the altitude loop's bound "
                          f"(tau_m (k_vz + d sin) / n_z = {gain:.3g} >= 1)")
    e_c = tau_m * known / (1.0 - gain)
    psi_rate = (min(region.coning, region.rate * math.sin(region.phi)) + region.r) / math.cos(region.theta)
    yaw_cmd_rate = (gains.k_psi * psi_rate + gains.k_r * yaw_accel
                    + 2.0 * pq * body_accel * abs(p.J_yy - p.J_xx) / p.J_zz)
    return LagErrors(collective=float(e_c), yaw_lead=float(tau_m * yaw_cmd_rate))
