"""Yaw loop with Euler-rate damping: the yaw the kinematics let through, bounded.

Today's loop (refgov.flight.plants.nonlinear, mismatch.yaw_altitude_bounds) is
    tau_3 = J_zz (-k_psi psi - k_r r)                        (r: body yaw rate)
With psi' = r + u_1, u_1 = q sin(phi)/cos(theta) + r (cos(phi)/cos(theta) - 1) (ZYX Euler
kinematics, exact), the transfer u_1 -> psi is (s + k_r)/(s^2 + k_r s + k_psi): DC gain
k_r/k_psi = 0.5 with the defaults. A steady coning input u_1 (pitching while rolled) leaves a
steady yaw offset: the loop drives r -> -u_1 and needs psi = k_r u_1 / k_psi to do so.

The variant damps the EULER yaw rate, which the autopilot computes from its attitude and rates:
    tau_3 = J_zz (-k_psi psi - k_r psi') - (J_xx - J_yy) p q,   psi' = (q sin phi + r cos phi)/cos theta
Then J_zz r' = tau_3 + (J_xx - J_yy) p q gives r' = -k_psi psi - k_r psi' EXACTLY, and
psi'' = r' + u_1' gives psi'' + k_r psi' + k_psi psi = u_1', i.e.

    xi = (psi, r):  psi' = r + u_1,  r' = -k_psi psi - k_r r - k_r u_1   (A, B = [1, -k_r]),

u_1 -> psi is s/(s^2 + k_r s + k_psi): DC gain 0, L1 norm 2 e^-1 / (k_r/2)... (double pole
k_r/2 when k_r^2 = 4 k_psi). The outputs psi, r, psi' (= r + u_1: feedthrough 1) and
r' (= -k_psi psi - k_r r - k_r u_1: feedthrough -k_r) have exact L1 gains (l1_norms, plus the
feedthrough's magnitude). From rest (psi = r = 0), on every interval on which the region held:

    sup|r| <= g_r sup|u_1|,  sup|u_1| <= c0 + kappa sup|r|,  c0 = coning / cos(theta_max),
    kappa = max(1/cos(theta_max) - 1, 1 - cos(phi_max))   (|cos phi / cos theta - 1| <= kappa)

so sup|u_1| <= c0 / (1 - g_r kappa) (small gain, g_r kappa < 1), and psi, psi', r, r' follow.
The yaw torque is |tau_3| <= J_zz sup|r'| (the gyroscopic term cancels; 0 when J_xx = J_yy).

Run: PYTHONPATH=src python research/issue-23/yaw_euler_damping.py
"""
from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from refgov.base.errors import ConfigError
from refgov.quadrotor.mismatch import InnerLoopGains, MismatchRegion, _loop_gains, l1_norms, vertical_wind_bound
from refgov.quadrotor.parameters import QuadrotorParameters


@functools.lru_cache(maxsize=16)
def euler_damping_gains(k_psi: float, k_r: float) -> dict[str, float]:
    """L1 gains from u_1 to psi, r, psi', r' (feedthrough included)."""
    A = np.array([[0.0, 1.0], [-k_psi, -k_r]])
    B = np.array([[1.0], [-k_r]])
    C = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [-k_psi, -k_r]])
    D = np.array([0.0, 0.0, 1.0, -k_r])
    g = l1_norms(A, B, C)[:, 0] + np.abs(D)
    return dict(psi=float(g[0]), r=float(g[1]), psi_dot=float(g[2]), r_dot=float(g[3]))


@dataclasses.dataclass(frozen=True)
class YawBounds:
    psi: float
    r: float
    psi_dot: float
    r_dot: float
    u1: float
    tau3: float


def yaw_bounds_euler_damping(params: QuadrotorParameters, gains: InnerLoopGains, theta: float,
                             phi: float, coning: float) -> YawBounds:
    g = euler_damping_gains(gains.k_psi, gains.k_r)
    kappa = max(1.0 / math.cos(theta) - 1.0, 1.0 - math.cos(phi))
    if g["r"] * kappa >= 1.0:
        raise ConfigError("small-gain condition fails")
    c0 = coning / math.cos(theta)
    u1 = c0 / (1.0 - g["r"] * kappa)
    r_dot = g["r_dot"] * u1
    return YawBounds(psi=g["psi"] * u1, r=g["r"] * u1, psi_dot=g["psi_dot"] * u1, r_dot=r_dot, u1=u1,
                     tau3=params.J_zz * r_dot)


def yaw_bounds_today(params, gains, theta, phi, rate, coning):
    """The library's (body-rate damping) for comparison: psi, r and |tau_3| = J_zz(k_psi psi + k_r r)."""
    g_yaw, _ = _loop_gains(gains)
    kappa = max(1.0 / math.cos(theta) - 1.0, 1.0 - math.cos(phi))
    u2 = rate ** 2 * abs(params.J_yy - params.J_xx) / params.J_zz
    u1c = min(coning, rate * math.sin(phi)) / math.cos(theta)
    r = (g_yaw[1, 0] * u1c + g_yaw[1, 1] * u2) / (1.0 - g_yaw[1, 0] * kappa)
    u1 = u1c + kappa * r
    psi = g_yaw[0, 0] * u1 + g_yaw[0, 1] * u2
    return psi, r, params.J_zz * (gains.k_psi * psi + gains.k_r * r)


def region_euler_damping(params, gains, region: MismatchRegion) -> MismatchRegion:
    """yaw_altitude_bounds for the Euler-damped yaw loop (altitude part unchanged)."""
    yb = yaw_bounds_euler_damping(params, gains, region.theta, region.phi,
                                  min(region.coning, region.rate * math.sin(region.phi)))
    _, g_vert = _loop_gains(gains)
    u_z = vertical_wind_bound(params, region)
    return dataclasses.replace(region, psi=yb.psi, r=yb.r, vz=float(g_vert[0, 0]) * u_z,
                               az=float(g_vert[1, 0]) * u_z)


if __name__ == "__main__":
    p = QuadrotorParameters()
    share = 1.0 / (4.0 * p.rho) if hasattr(p, "rho") else float("nan")
    from refgov.quadrotor.thrust import mixing_matrix
    share = float(np.max(np.abs(np.linalg.inv(mixing_matrix(p))[:, 3])))
    print("M^-1[:,3] max =", share, "N per N m")
    for kp, kr in ((16, 8), (36, 12), (64, 16), (4, 4)):
        gains = InnerLoopGains(k_psi=kp, k_r=kr)
        print(f"gains k_psi={kp} k_r={kr}:", {k: round(v, 4) for k, v in euler_damping_gains(kp, kr).items()})
        for rate in (90, 120, 220):
            w = math.radians(rate)
            co = w * math.sin(p.phi_max)
            yb = yaw_bounds_euler_damping(p, gains, p.theta_max, p.phi_max, co)
            psi0, r0, t0 = yaw_bounds_today(p, gains, p.theta_max, p.phi_max, w, co)
            print(f"  {rate:3d} deg/s  today: psi {psi0:.3f} r {r0:.3f} tau3 {t0:.4f} ({t0 * share:.2f} N/rotor)"
                  f" | euler-damped: psi {yb.psi:.3f} r {yb.r:.3f} psi' {yb.psi_dot:.3f} r' {yb.r_dot:.2f}"
                  f" tau3 {yb.tau3:.4f} ({yb.tau3 * share:.2f} N/rotor)")
